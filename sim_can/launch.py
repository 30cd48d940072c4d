"""Start a server in a child process (for tests, benchmarks and the firmware harness)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
_BANNER = re.compile(r"^sim_can: bus (\S+) at ([\d.]+):(\d+),")


class ServerProcess:
    """`python -m sim_can serve --port 0 ...` with its port read from the banner."""

    def __init__(self, *extra: str, timeout: float = 10.0) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sim_can", "serve", "--port", "0", *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=REPO,
        )
        line = self.proc.stdout.readline()
        m = _BANNER.match(line)
        if not m:
            self.proc.kill()
            err = self.proc.stderr.read()
            raise RuntimeError(f"sim_can server did not start: {line!r} {err!r}")
        self.bus, self.host, self.port = m.group(1), m.group(2), int(m.group(3))
        self.pid = self.proc.pid

    def stop(self, timeout: float = 10.0) -> tuple[int, str, str]:
        """SIGTERM, wait; returns (exit code, remaining stdout, stderr)."""
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        return self.proc.returncode, out, err

    def python_can_kwargs(self) -> dict:
        return {
            "interface": "socketcand",
            "channel": self.bus,
            "host": self.host,
            "port": self.port,
        }

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def firmware_binary() -> Path | None:
    """The built turbot-fw: $TURBOT_FW, else $TURBOT_BUILD_DIR or build/ + firmware/turbot-fw."""
    env = os.environ.get("TURBOT_FW")
    build = Path(os.environ.get("TURBOT_BUILD_DIR", REPO / "build"))
    path = Path(env) if env else build / "firmware" / "turbot-fw"
    return path if path.is_file() and os.access(path, os.X_OK) else None


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, from /proc (Linux)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks
