"""Host side of the TURBot actuation unit: kinematics, supervision and CLI."""

# The project's one version (MAJOR.MINOR.PATCH): the package metadata reads it
# (host/pyproject.toml) and the firmware reports it as parameter
# firmware_version (major*10000 + minor*100 + patch, turbot.profile).
__version__ = "0.1.0"
