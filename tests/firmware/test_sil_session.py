"""A restarted host (new HOST_HEARTBEAT session id) starts its counters afresh."""

from __future__ import annotations

import pytest
from turbot.supervisor import Refused, Supervisor

from tests.sil_rig import Rig


def test_new_session_resyncs_every_command_stream() -> None:
    rig = Rig(seed=5, session_id=1)
    for _ in range(40):  # the old host got its PARAM_REQUEST counter to 40
        assert rig.sup.param("READ", 1) == pytest.approx(50.0)
    rig.sup.close()
    # Same session, counter back at 0: an old frame, refused. An E2E refusal
    # is answered by COMMAND_RESULT (command_id = PARAM_REQUEST's).
    same = Supervisor(rig.bus, session_id=1).start()
    mark = rig.mark()
    with pytest.raises(Refused) as refused:
        same.param("READ", 1)
    assert refused.value.name == "STALE_COUNTER"
    assert not rig.received("PARAM_RESPONSE", mark)
    # (Its first heartbeat repeats the old host's counter 0 too: DUPLICATE_COUNTER.)
    answers = [r["result"] for r in rig.results(mark) if r["command_id"] == 9]
    assert answers == [rig.code("STALE_COUNTER")]
    same.close()
    # The restarted host announces its new session; its fresh counters are good.
    fresh = Supervisor(rig.bus, session_id=2).start()
    assert fresh.param("READ", 1) == pytest.approx(50.0)
    fresh.close()
    rig.bus.shutdown()
