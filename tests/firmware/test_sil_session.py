"""A restarted host (new HOST_HEARTBEAT session id) starts its counters afresh."""

from __future__ import annotations

import pytest
from turbot import sil

try:
    sil.load_library()
except sil.SilLibraryMissingError as exc:  # the lead's CI builds it first
    pytest.skip(f"SIL library not built: {exc}", allow_module_level=True)


def test_new_session_resyncs_every_command_stream() -> None:
    u = sil.SilUnit(seed=5)
    u.heartbeat()
    for _ in range(40):  # the old host got its node-control counter to 40
        u.send("PARAM_REQUEST", op=1, param_id=1, value=0.0)
        u.step(1)
    u.recv()
    # Same session, counter back at 0: an old frame, refused.
    u.counters.clear()
    u.send("PARAM_REQUEST", op=1, param_id=1, value=0.0)
    u.step(2)
    # An E2E refusal is answered by COMMAND_RESULT (command_id = PARAM_REQUEST's).
    assert not u.recv("PARAM_RESPONSE")
    (refusal,) = u.results()
    assert (refusal["command_id"], refusal["result"]) == (9, u.code("STALE_COUNTER"))
    # The restarted host announces its new session; its fresh counters are good.
    u.host_session = (u.host_session + 1) & 0xFFFF
    u.counters.clear()
    u.heartbeat()
    u.step(1)
    u.send("PARAM_REQUEST", op=1, param_id=1, value=0.0)
    u.step(2)
    (resp,) = [f.signals for f in u.recv("PARAM_RESPONSE")]
    assert resp["result"] == 0 and resp["value"] == pytest.approx(50.0)
