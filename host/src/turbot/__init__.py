"""Host side of the TURBot actuation unit: kinematics, supervision and CLI."""

__version__ = "0.1.0"
