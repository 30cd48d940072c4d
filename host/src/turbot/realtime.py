"""Real-time scheduling for the host's commanding processes.

A commanding host streams setpoints that feed the unit's 50 ms watchdog; on
a loaded machine (builds, other sessions) a SCHED_OTHER process can wait tens
of milliseconds for a CPU, which the unit rightly treats as a silent host.
Like turbot-fw (SCHED_FIFO 50), the host asks for SCHED_FIFO, at a lower
priority so the unit's loop always comes first. Asked for in the main thread
before the supervisor starts its threads, so they inherit it. The host never
spins: every loop sleeps to an absolute deadline or blocks on the bus.
"""

from __future__ import annotations

import os

DEFAULT_PRIORITY = 20


def request_fifo(priority: int = DEFAULT_PRIORITY) -> bool:
    """SCHED_FIFO at ``priority`` for this process; False where not permitted."""
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError):
        return False
    return True
