"""sim_can: a user-space CAN bus for machines without SocketCAN.

A bus server (`python -m sim_can serve`) that nodes join over TCP, speaking
socketcand's protocol, so python-can reaches it with its stock `socketcand`
interface. Frames go out in arbitration order at their real stuffed bit time
on a 1 Mbit/s bus; faults can be injected; bus load is measured.
"""

from .bitstream import frame_bits, worst_case_bits
from .bus import Bus, Faults
from .control import Client, Received, SimCanError, server_reachable
from .server import DEFAULT_PORT, Server

__all__ = [
    "DEFAULT_PORT",
    "Bus",
    "Client",
    "Faults",
    "Received",
    "Server",
    "SimCanError",
    "frame_bits",
    "python_can_config",
    "server_reachable",
    "worst_case_bits",
]


def python_can_config(port: int = DEFAULT_PORT, host: str = "127.0.0.1", bus: str = "simcan0"):
    """Keyword arguments for can.Bus(**...) that reach a sim_can server."""
    return {"interface": "socketcand", "channel": bus, "host": host, "port": port}
