"""Actuation calibration of the unit (seed 5.2.1 and 8.6.2): kappa grid and backlash.

- :mod:`~turbot.calibration.tracker`: what measures the true bend (SIL truth,
  a UDP tracker stream, test doubles) and the checks every reading passes.
- The unit is a :class:`~turbot.supervisor.Supervisor` on any python-can bus (a
  live unit, or the lockstep SIL bus :mod:`turbot.sil_bus`, whose plant truth is
  the tracker); :mod:`turbot.operations` has what the procedures ask of it.
- :mod:`~turbot.calibration.grid`, :mod:`~turbot.calibration.jointmap`,
  :mod:`~turbot.calibration.compensator`: the firmware's kappa spline, joint
  map and backlash compensation, replicated for planning and pre-warping.
- :mod:`~turbot.calibration.motion`: reaching a configuration the same way
  every time (the slack taken up) within the drives' limits.
- :mod:`~turbot.calibration.kappa` (Algorithm 2), :mod:`~turbot.calibration.backlash`
  (Eq. 5.10 / 8.64 identification), :mod:`~turbot.calibration.evaluate` (bending
  error over the workspace), :mod:`~turbot.calibration.plots` (Figs. 5.4 / 5.5).
- :mod:`~turbot.calibration.session`: the procedures end to end (backup first,
  write only on success), used by ``turbot calibrate`` and ``turbot bench calibration``.
"""
