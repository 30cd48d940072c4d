"""The committed firmware test vectors equal what the generator produces now."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np

VECTORS = Path(__file__).resolve().parents[1] / "vectors"


def _generator():
    spec = importlib.util.spec_from_file_location("gen_joint_map", VECTORS / "gen_joint_map.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_json_equals_generator_output():
    gen = _generator()
    committed = (VECTORS / "joint_map.json").read_text()
    assert committed == gen.dumps(gen.build()), "regenerate: python tests/vectors/gen_joint_map.py"
    # Exact double values survive the text round trip.
    assert json.loads(committed) == gen.build()


def test_vectors_cover_the_required_cases_and_match_eq_4_1_independently():
    doc = json.loads((VECTORS / "joint_map.json").read_text())
    r = doc["r_mm"]
    assert r == 1.725 and doc["lengths_mm"] == [18.0, 20.0, 15.0]
    cases = doc["cases"]
    assert 35 <= len(cases) <= 45
    psi = np.array([c["psi"] for c in cases])
    q = np.array([c["q_mm"] for c in cases])
    assert psi.shape[1] == 7 and q.shape[1] == 10
    # Coverage: straight, max bend, all delta quadrants, coupling, q_ins != 0.
    assert np.any(np.all(psi[:, 0:6:2] == math.pi / 2, axis=1))
    assert np.any(psi[:, 0:6:2] == 0.0) and np.any(psi[:, 0:6:2] == math.pi)
    quadrants = {
        int(np.floor(np.remainder(d, 2 * math.pi) / (math.pi / 2))) for d in psi[:, 1:6:2].ravel()
    }
    assert quadrants == {0, 1, 2, 3}
    assert np.any((psi[:, 2] != math.pi / 2) & (psi[:, 4] != math.pi / 2))
    assert np.any(psi[:, 6] != 0.0)
    # Independent vectorised evaluation of Eq. 4.1 (not via the package).
    k = np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    own = [r * np.cos(psi[:, [2 * i + 1]] + k) * (psi[:, [2 * i]] - math.pi / 2) for i in range(3)]
    ref = np.hstack([own[0], own[1], own[1] + own[2], psi[:, [6]]])
    assert np.allclose(q, ref, atol=1e-12)
