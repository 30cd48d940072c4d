"""The kinematics benchmark exposes exactly the agreed keys."""

from __future__ import annotations

import math

from turbot.bench import kinematics as bench


def test_run_returns_the_four_keys_as_positive_medians():
    result = bench.run(n=40)
    assert set(result) == {
        "kin.forward_us_median",
        "kin.jacobian_us_median",
        "kin.step_us_median",
        "kin.occlusion_step_us_median",
    }
    assert all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in result.values())
