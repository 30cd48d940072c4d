"""Host side of the TURBot actuation unit: kinematics, supervision and CLI."""

# The project's one version (MAJOR.MINOR.PATCH) lives in protocol/VERSION: the
# firmware reports it as parameter firmware_version (turbot_protocol.table),
# and this package's metadata reads the same file (host/VERSION links to it).
from turbot_protocol import __version__

__all__ = ["__version__"]
