"""Kinematics micro-benchmarks: ``run() -> dict[str, float]`` (medians, microseconds).

Keys: ``kin.forward_us_median``, ``kin.jacobian_us_median``, ``kin.step_us_median`` (one
:meth:`~turbot.control.ResolvedRateController.step`: pose, Jacobian, desired twist, sheath
case, reduced 5-DoF weighted solve, speed scaling, Euler step and sheath guard) and
``kin.occlusion_step_us_median`` (the same step with the minimal-occlusion resolver of
chapter 7: ten psp forces and point Jacobians, Eq. 7.14 projection, endoscope roll).

Each call is timed on its own with ``time.perf_counter_ns`` and the median is reported
(robust to scheduler noise); configurations cycle through a fixed pseudo-random set that
includes all four sheath cases, so cached branches do not flatter the result.

How the step stays under the 100 us goal: the chain of Eq. 5.1-5.4 and the Jacobian of
Eq. 5.6-5.8 are evaluated on Python floats with ``math`` and closed-form 3x3 rotations,
computing each segment's trigonometry once for the pose and the Jacobian
(:mod:`turbot.kinematics._core`); numpy is used only where it wins - one (6, 7) array, two
3x3-by-3x7 products for the task reduction, and ``numpy.linalg.solve`` on the 5x5 (3x3)
normal matrix of Eq. 5.27 with a preallocated ``eps I`` - never an explicit inverse.  The
joint-limit weights, the actuator-speed scaling and the integration stay scalar.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable

import numpy as np

from ..control.occlusion import MinimalOcclusionResolver
from ..control.resolved_rates import ResolvedRateController
from ..kinematics.forward import forward
from ..kinematics.jacobian import jacobian

KEYS = (
    "kin.forward_us_median",
    "kin.jacobian_us_median",
    "kin.step_us_median",
    "kin.occlusion_step_us_median",
)


def _configs(n: int, seed: int = 6) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        psi = np.empty(7)
        psi[0:6:2] = rng.uniform(0.3, math.pi - 0.3, 3)
        psi[1:6:2] = rng.uniform(-math.pi, math.pi, 3)
        psi[6] = (10.0, -9.0, -28.0, -45.0)[k % 4]  # sheath cases I..IV
        # constrained segments are straight, as the controller keeps them
        n_c = (0, 1, 2, 3)[k % 4]
        psi[0 : 2 * n_c : 2] = 0.5 * math.pi
        out.append(psi)
    return out


def _median_us(fn: Callable[[int], object], n: int, warmup: int = 50) -> float:
    for k in range(warmup):
        fn(k)
    samples = []
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        fn(k)
        samples.append(clock() - t0)
    return statistics.median(samples) / 1000.0


def run(n: int = 3000) -> dict[str, float]:
    """Median call times in microseconds for the four benchmark keys."""
    cfgs = _configs(64)
    targets = [forward(c + 0.02) for c in cfgs]
    m = len(cfgs)
    ctrl = ResolvedRateController()
    occ = ResolvedRateController(occlusion=MinimalOcclusionResolver())
    dt = 1.0 / 500.0

    def fwd(k: int) -> object:
        return forward(cfgs[k % m])

    def jac(k: int) -> object:
        return jacobian(cfgs[k % m])

    def step(k: int) -> object:
        i = k % m
        return ctrl.step(cfgs[i], targets[i][0], targets[i][1], dt)

    def occ_step(k: int) -> object:
        i = 4 * (k % (m // 4))  # case I configurations: where the resolver is active
        return occ.step(cfgs[i], targets[i][0], targets[i][1], dt)

    return {
        "kin.forward_us_median": _median_us(fwd, n),
        "kin.jacobian_us_median": _median_us(jac, n),
        "kin.step_us_median": _median_us(step, n),
        "kin.occlusion_step_us_median": _median_us(occ_step, max(1, n // 3)),
    }


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:32s} {value:8.1f}")
