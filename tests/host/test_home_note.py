"""`turbot home`'s closing line on the backbones' play, from the unit's
backlash_mode parameters (read by id, as the CLI does)."""

from __future__ import annotations

from turbot.cli.home_cmd import straightness_note
from turbot.profile import param_by_name


class Modes:
    """Answers READs of backlash_mode[j] from a per-joint table."""

    def __init__(self, modes: dict[int, float]) -> None:
        self.ids = {param_by_name(f"backlash_mode[{j}]").id: m for j, m in modes.items()}
        self.reads: list[int] = []

    def param(self, op: str, param_id: int) -> float:
        assert op == "READ"
        self.reads.append(param_id)
        return self.ids[param_id]


def test_all_compensated_says_straight() -> None:
    sup = Modes({j: 1.0 for j in range(9)})
    assert straightness_note(sup, list(range(9))).startswith("backlash compensation on")
    assert len(sup.reads) == 9


def test_uncompensated_joints_are_named() -> None:
    sup = Modes({0: 1.0, 1: 0.0, 2: 2.0, 6: 0.0})
    note = straightness_note(sup, [0, 1, 2, 6])
    assert "compensation off on q12, q31:" in note and "home again" in note
