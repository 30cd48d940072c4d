"""The simulated unit: the sim bus server and the `turbot-fw` process.

Used by `turbot sim` (until Ctrl-C) and `turbot demo`, and by the end-to-end
tests. The bus server is sim_can's (its launcher is reused as it is); the
firmware is the real `turbot-fw` built from firmware/, with the plant model
behind its HAL.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from turbot._paths import repo_root
from turbot.exitcodes import ExitCode, UserError


def firmware_binary() -> Path:
    """The built turbot-fw (override with TURBOT_FW)."""
    env = os.environ.get("TURBOT_FW")
    candidates = [Path(env)] if env else []
    build = Path(os.environ.get("TURBOT_BUILD_DIR", repo_root() / "build"))
    candidates.append(build / "firmware" / "turbot-fw")
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise UserError(
        f"turbot-fw is not built (looked for {', '.join(map(str, candidates))}); "
        "run ./dev.sh demo, or cmake -S . -B build -G Ninja && cmake --build build",
        ExitCode.FILE_ERROR,
    )


def _sim_can():
    """sim_can's launcher (the sim-can distribution, a dependency of turbot)."""
    import sim_can.launch

    return sim_can.launch


class SimulatedUnit:
    """Sim bus + firmware process; a context manager that cleans up both."""

    def __init__(
        self,
        node_id: int = 1,
        seed: int = 1,
        params_file: str | None = None,
        server_args: tuple[str, ...] = (),
        firmware_args: tuple[str, ...] = (),
        quiet: bool = True,
    ) -> None:
        self.node_id = node_id
        self.seed = seed
        self.params_file = params_file
        self.server_args = server_args
        self.firmware_args = firmware_args
        self.quiet = quiet
        self.server: Any = None
        self.firmware: subprocess.Popen[str] | None = None
        self.firmware_log: list[str] = []
        self._temp_params: str | None = None

    def start(self) -> SimulatedUnit:
        binary = firmware_binary()
        launch = _sim_can()
        # FIFO per node, as a SocketCAN host's queue (pfifo) sends: under load
        # the single-threaded server can take many queued groups from the host
        # at once, and a priority order would interleave them (every SEG1
        # before any INS) beyond what a real Linux host ever puts on the bus.
        # The unit still tolerates short priority interleaves (4 group slots).
        self.server = launch.ServerProcess("--quiet", "--tx-order", "fifo", *self.server_args)
        cmd = [
            str(binary),
            "--bus",
            f"sim:{self.server.host}:{self.server.port}",
            "--node-id",
            str(self.node_id),
            "--seed",
            str(self.seed),
            *self.firmware_args,
        ]
        if self.params_file is None:
            # A parameter store of its own, so `turbot config save` works.
            fd, self._temp_params = tempfile.mkstemp(prefix="turbot-params-", suffix=".bin")
            os.close(fd)
            os.unlink(self._temp_params)
        cmd += ["--params", self.params_file or self._temp_params]
        self.firmware = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        time.sleep(0.05)
        if self.firmware.poll() is not None:
            out = self.firmware.stdout.read() if self.firmware.stdout else ""
            self.stop()
            raise UserError(f"turbot-fw exited at start: {out.strip()}", ExitCode.FAILED)
        return self

    def bus_kwargs(self) -> dict[str, Any]:
        return self.server.python_can_kwargs()

    def cli_options(self) -> str:
        k = self.bus_kwargs()
        return (
            f"-i {k['interface']} -c {k['channel']} --bus-arg host={k['host']} "
            f"--bus-arg port={k['port']}"
        )

    def env_exports(self) -> str:
        k = self.bus_kwargs()
        return (
            f"export CAN_INTERFACE={k['interface']} CAN_CHANNEL={k['channel']} "
            f'CAN_CONFIG=\'{{"host": "{k["host"]}", "port": {k["port"]}}}\''
        )

    def alive(self) -> bool:
        return self.firmware is not None and self.firmware.poll() is None

    def stop(self) -> int | None:
        """SIGTERM the firmware (motors off, clean exit), then the bus server."""
        code = None
        if self.firmware is not None:
            if self.firmware.poll() is None:
                self.firmware.send_signal(signal.SIGTERM)
            try:
                out, _ = self.firmware.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                self.firmware.kill()
                out, _ = self.firmware.communicate()
            self.firmware_log = (out or "").splitlines()
            code = self.firmware.returncode
            self.firmware = None
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self._temp_params is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._temp_params)
            self._temp_params = None
        return code

    def __enter__(self) -> SimulatedUnit:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
