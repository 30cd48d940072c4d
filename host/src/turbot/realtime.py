"""Real-time scheduling for the host's commanding processes.

A commanding host streams setpoints that feed the unit's 50 ms watchdog; on
a loaded machine (builds, other processes) a SCHED_OTHER process can wait tens
of milliseconds for a CPU, which the unit rightly treats as a silent host.
Like turbot-fw (SCHED_FIFO 50), the host asks for SCHED_FIFO, at a lower
priority so the unit's loop always comes first. Asked for in the main thread
before the supervisor starts its threads, so they inherit it. The host never
spins: every loop sleeps to an absolute deadline or blocks on the bus.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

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


@contextlib.contextmanager
def fifo_while(priority: int = DEFAULT_PRIORITY) -> Iterator[bool]:
    """SCHED_FIFO for this thread (and the threads it starts) inside the block.

    For an in-process host (tests, notebooks) that streams from its main
    thread: the policy is restored afterwards. Yields whether it was granted.
    """
    before = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    param = os.sched_getparam(0) if before is not None else None
    granted = request_fifo(priority)
    try:
        yield granted
    finally:
        if granted and before is not None and param is not None:
            os.sched_setscheduler(0, before, param)
