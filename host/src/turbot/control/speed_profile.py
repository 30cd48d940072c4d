"""Error-to-speed profile of the resolved-rates loop (seed Eq. 5.21/5.22)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SpeedProfile:
    """Eq. 5.21/5.22: speed as a function of the error.

    ``v_max`` above ``lam * eps``; linear from ``v_min`` (at ``eps``) to ``v_max`` between;
    zero within the convergence radius ``eps``.  The seed's footnote asks for
    ``k v_min dt < eps`` (k > 1) so that the last step cannot overshoot the radius.
    """

    eps: float
    lam: float
    v_max: float
    v_min: float

    def __post_init__(self) -> None:
        if not self.eps > 0.0:
            raise ValueError("eps must be > 0")
        if not self.lam > 1.0:
            raise ValueError("lam must be > 1 (Eq. 5.21)")
        if not 0.0 <= self.v_min <= self.v_max:
            raise ValueError("need 0 <= v_min <= v_max")

    def speed(self, err: float) -> float:
        if err <= self.eps:
            return 0.0
        if err > self.lam * self.eps:
            return self.v_max
        return (self.v_max - self.v_min) * (err - self.eps) / (self.eps * (self.lam - 1.0)) + (
            self.v_min
        )
