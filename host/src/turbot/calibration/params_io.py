"""Reading, writing, backing up and restoring the calibration's unit parameters.

Every write is checked against the parameter table first (range, finiteness)
and verified by the value the unit answers. Two unit behaviours shape this:

- kappa knots are refused while ENABLED (the map must not change under a
  motion): they are written in READY;
- a new backlash lambda is applied at once, as a step of the joint's command;
  a step of a few tenths of a mm makes the drive trip OVERSPEED, so lambda is
  changed in ramps of RAMP_STEP_MM at a pace the drive follows easily, and
  the mode is switched only while lambda is 0 (no step either).

Backups are JSON objects ``{"parameter name": value}`` (the format of
``turbot config dump``), written *before* the first write.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from turbot import operations as ops
from turbot.calibration.compensator import MODE_OFF, PARAM_FAMILIES, BacklashParams
from turbot.calibration.grid import KappaGrid, layout
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import param_by_name
from turbot.supervisor import Supervisor

RAMP_STEP_MM = 0.02  # a 20 um step is over within 3 ms on any drive
RAMP_PACE_S = 0.012  # -> about 1.7 mm/s, a third of the slowest drive's max speed


def kappa_names(segment: int) -> list[str]:
    return [f"kappa[{segment}][{k}]" for k in range(layout().count)]


def backlash_names(joint: int) -> list[str]:
    return [f"{family}[{joint}]" for family in PARAM_FAMILIES]


def read_grid(sup: Supervisor, segment: int) -> KappaGrid:
    return KappaGrid(np.array([ops.read_param(sup, n) for n in kappa_names(segment)]))


def read_backlash(sup: Supervisor, joint: int) -> BacklashParams:
    return BacklashParams.from_values([ops.read_param(sup, n) for n in backlash_names(joint)])


def check_values(values: Mapping[str, float], where: str = "") -> None:
    """Every name known and every value in range, before anything is written."""
    for name, value in values.items():
        try:
            param_by_name(name).check(float(value))
        except (KeyError, ValueError) as exc:
            raise UserError(f"{where}{exc.args[0]}", ExitCode.USAGE) from None


def write_checked(sup: Supervisor, name: str, value: float) -> None:
    got = ops.write_param(sup, name, float(value))
    if not math.isclose(got, float(value), rel_tol=1e-6, abs_tol=1e-7):
        raise UserError(f"{name}: wrote {value:.7g}, the unit holds {got:.7g}", ExitCode.FAILED)


def write_kappa(sup: Supervisor, segment: int, values_mm: np.ndarray) -> None:
    ops.ensure_ready(sup)
    for name, v in zip(kappa_names(segment), np.asarray(values_mm).reshape(-1), strict=True):
        write_checked(sup, name, float(v))


def _ramp(sup: Supervisor, name: str, start: float, end: float) -> None:
    n = max(1, math.ceil(abs(end - start) / RAMP_STEP_MM))
    for k in range(1, n + 1):
        write_checked(sup, name, start + (end - start) * k / n)
        ops.wait(sup, RAMP_PACE_S)


def write_backlash(sup: Supervisor, joint: int, new: BacklashParams) -> None:
    """Change one joint's compensation without a step of its command (see module doc).

    In READY: the unit holds by itself while the ramps are paced.
    """
    ops.ensure_ready(sup)
    old = read_backlash(sup, joint)
    names = dict(zip(PARAM_FAMILIES, backlash_names(joint), strict=True))
    check_values(dict(zip(names.values(), new.values(), strict=True)))
    if old.mode != MODE_OFF:
        _ramp(sup, names["backlash_lambda_pos_mm"], old.lambda_pos_mm, 0.0)
        _ramp(sup, names["backlash_lambda_neg_mm"], old.lambda_neg_mm, 0.0)
    else:
        write_checked(sup, names["backlash_lambda_pos_mm"], 0.0)
        write_checked(sup, names["backlash_lambda_neg_mm"], 0.0)
    for fam in ("backlash_a1_per_mm", "backlash_a2_per_mm", "backlash_a3_per_mm"):
        write_checked(sup, names[fam], getattr(new, fam.removeprefix("backlash_")))
    write_checked(sup, names["backlash_a4_per_mm"], new.a4_per_mm)
    write_checked(sup, names["backlash_mode"], float(new.mode))
    if new.mode != MODE_OFF:
        _ramp(sup, names["backlash_lambda_pos_mm"], 0.0, new.lambda_pos_mm)
        _ramp(sup, names["backlash_lambda_neg_mm"], 0.0, new.lambda_neg_mm)
    else:
        write_checked(sup, names["backlash_lambda_pos_mm"], new.lambda_pos_mm)
        write_checked(sup, names["backlash_lambda_neg_mm"], new.lambda_neg_mm)


def read_values(sup: Supervisor, names: Iterable[str]) -> dict[str, float]:
    return {n: ops.read_param(sup, n) for n in names}


def save_backup(path: str | Path, values: Mapping[str, float]) -> None:
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(dict(values), indent=1) + "\n")
    except OSError as exc:
        raise UserError(f"cannot write {path}: {exc.strerror}", ExitCode.FILE_ERROR) from None


def load_backup(path: str | Path) -> dict[str, float]:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise UserError(f"cannot read {path}: {exc.strerror}", ExitCode.FILE_ERROR) from None
    except ValueError:
        raise UserError(f"{path}: not JSON", ExitCode.FILE_ERROR) from None
    if not isinstance(data, dict) or not data:
        raise UserError(f"{path}: not a parameter set (JSON name: value)", ExitCode.FILE_ERROR)
    try:
        values = {str(k): float(v) for k, v in data.items()}
    except (TypeError, ValueError):
        raise UserError(f"{path}: a value is not a number", ExitCode.FILE_ERROR) from None
    check_values(values, f"{path}: ")
    return values


def restore(sup: Supervisor, values: Mapping[str, float], save: bool = True) -> int:
    """Write a backup back (kappa in READY, backlash without steps), then SAVE."""
    check_values(values)
    joints: dict[int, dict[str, float]] = {}
    plain: dict[str, float] = {}
    for name, v in values.items():
        family = name.split("[")[0]
        if family in PARAM_FAMILIES:
            joints.setdefault(int(name.split("[")[1].rstrip("]")), {})[family] = v
        else:
            plain[name] = v
    if any(n.startswith("kappa[") for n in plain):
        ops.ensure_ready(sup)
    for name, v in plain.items():
        write_checked(sup, name, v)
    for j, fams in sorted(joints.items()):
        old = read_backlash(sup, j).values()
        merged = [fams.get(f, old[i]) for i, f in enumerate(PARAM_FAMILIES)]
        write_backlash(sup, j, BacklashParams.from_values(merged))
    if save:
        ops.ensure_ready(sup)
        ops.save_params(sup)
    return len(values)
