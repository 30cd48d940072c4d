"""`turbot home`: potentiometer homing with a progress bar per joint."""

from __future__ import annotations

import argparse
import math
import sys

from turbot import operations
from turbot.cli.common import add_unit_arguments, connected, progress_bar
from turbot.cli.motion import measured_configuration, stop_on_interrupt
from turbot.control.guard import UnitRules, finite, positive
from turbot.errors import describe
from turbot.exitcodes import ExitCode, UserError
from turbot.profile import INSERTION_JOINT, JOINT_COUNT, JOINT_NAMES, param_by_name, profile
from turbot.supervisor import NodeState, Supervisor


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("home", help="home all joints (or the named ones) on their potentiometers")
    add_unit_arguments(p)
    p.add_argument("--joints", help="comma-separated joint indices 0-9 (default: all)")
    p.add_argument(
        "--insertion-target",
        type=float,
        metavar="MM",
        help="move the insertion stage here after homing (default: keep its place)",
    )
    p.add_argument("--homing-timeout", type=float, default=20.0, help="seconds (default 20)")
    p.set_defaults(handler=run)


def parse_joints(text: str | None) -> list[int]:
    if not text:
        return list(range(JOINT_COUNT))
    try:
        joints = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise UserError(f"--joints {text!r}: comma-separated numbers 0-9", ExitCode.USAGE) from None
    bad = [j for j in joints if not 0 <= j < JOINT_COUNT]
    if bad or not joints:
        raise UserError(f"--joints {text!r}: joints are 0-9", ExitCode.USAGE)
    return joints


def home(
    sup: Supervisor,
    joints: list[int],
    insertion_target: float | None,
    timeout_s: float,
    show: bool = True,
) -> dict[int, dict]:
    """Run homing (turbot.operations.home) with a progress display."""
    result = operations.home(
        sup, joints, insertion_target, timeout_s, progress=_draw if show else None
    )
    if show:
        _draw(sup, joints, final=True)
    return result


def _draw(sup: Supervisor, joints: list[int], final: bool = False) -> None:
    names = sup.codec.choices("HOMING_STATUS", "phase")
    parts = []
    for j in joints:
        h = sup.homing.get(j, {})
        pct = float(h.get("progress_pct", 0.0)) / 100.0
        parts.append(
            f"{JOINT_NAMES[j]:<5} {progress_bar(pct, 16)} {names.get(int(h.get('phase', 0)), '?')}"
        )
    if sys.stdout.isatty() and not final:
        print("\x1b[2J\x1b[H" + "\n".join(parts), flush=True)
    elif final or not sys.stdout.isatty():
        done = sum(1 for j in joints if sup.status.homed_mask >> j & 1)
        pct = sum(float(sup.homing.get(j, {}).get("progress_pct", 0.0)) for j in joints)
        print(
            f"homing: {progress_bar(pct / 100.0 / len(joints))}, {done}/{len(joints)} joints done",
            flush=True,
        )


def straightness_note(sup: Supervisor, joints: list[int]) -> str:
    """What homing could do for the backbones' play (firmware core/homing.h):
    with the compensation's lambda known the nuts end at +lambda+ and the
    robot is straight; without it each backbone rests where friction left it."""
    off = [j for j in joints if sup.param("READ", param_by_name(f"backlash_mode[{j}]").id) == 0.0]
    if not off:
        return "backlash compensation on: nuts at +lambda+, backbones at straight"
    names = ", ".join(JOINT_NAMES[j] for j in off)
    return (
        f"backlash compensation off on {names}: those backbones rest within their play, so "
        "the robot may not be straight (turbot calibrate backlash --save, then home again)"
    )


def check_homing(sup: Supervisor, joints: list[int], insertion_target: float | None) -> None:
    """The unit's rules for the homing moves, where the unit knows where it is.

    Homing moves every joint of the mask together, so a bent segment is not
    straight before the stage moves: the stage's travel (its target, and the
    verify excursion of up to verify_move_mm homing adds on a short move) must
    not pull a segment that reads bent inside the sheath.
    """
    if insertion_target is None:
        return
    rules = UnitRules.from_supervisor(sup, bent_segments=())
    rules.check_joint(INSERTION_JOINT, insertion_target)
    homed = sup.status.homed_mask
    if not homed >> INSERTION_JOINT & 1:
        return  # where the stage is is not known until it is homed: nothing to compare
    psi = measured_configuration(sup)
    low = min(float(psi[6]), insertion_target)
    if abs(insertion_target - float(psi[6])) < float(profile()["homing"]["verify_move_mm"]):
        low -= float(profile()["homing"]["verify_move_mm"])
    for s in range(3):
        if all(homed >> j & 1 for j in range(3 * s, 3 * s + 3)):
            continue
        psi[2 * s] = math.pi / 2  # not homed: its bend is unknown, the unit's to judge
    rules.check_stage_travel(psi, low)


def run(args: argparse.Namespace) -> int:
    joints = parse_joints(args.joints)
    positive("--homing-timeout", args.homing_timeout)
    finite("--insertion-target", args.insertion_target)
    with connected(args, moves=True) as sup:
        check_homing(sup, joints, args.insertion_target)
        with stop_on_interrupt(sup):
            result = home(sup, joints, args.insertion_target, args.homing_timeout)
        print(f"{'joint':<6} {'result':<8} {'offset mm':>11} {'pot-enc um':>11}")
        failed = False
        for j, h in result.items():
            code = int(h.get("result", 0))
            ok = h["ok"]
            failed |= not ok
            print(
                f"{JOINT_NAMES[j]:<6} {'ok' if ok else 'FAILED':<8} {h.get('offset_mm', 0):>11.5f} "
                f"{h.get('pot_minus_encoder_um', 0):>11.1f}" + ("" if ok else f"  {describe(code)}")
            )
        print(f"unit is {sup.state_name()}")
        if not failed and any(j != INSERTION_JOINT for j in result):
            print(straightness_note(sup, [j for j in result if j != INSERTION_JOINT]))
        if failed or sup.status.state != NodeState.READY:
            for f in sup.faults:
                print(f"fault: {f.words()}")
            return int(ExitCode.UNIT_FAULT)
    return int(ExitCode.OK)
