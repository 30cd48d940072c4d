"""`turbot calibrate ...` end to end against the in-process SIL (--sil)."""

from __future__ import annotations

import argparse
import json

import calib_support  # noqa: F401  (skips without the SIL library)
import pytest
from turbot.cli import calibrate_cmd
from turbot.exitcodes import ExitCode, UserError


def turbot(*argv: str) -> int:
    """What turbot.cli.main does for this command (registered by the lead)."""
    parser = argparse.ArgumentParser(prog="turbot")
    sub = parser.add_subparsers(dest="command")
    calibrate_cmd.register(sub)
    args = parser.parse_args(["calibrate", *argv])
    try:
        return int(args.handler(args))
    except UserError as exc:
        print(f"turbot calibrate: {exc}")
        return int(exc.code)


def test_backlash_then_kappa_then_restore(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert turbot("backlash", "--sil", "--segments", "1", "--out", str(out)) == 0
    text = capsys.readouterr().out
    assert "q11" in text and "fit residual" in text and "wrote the compensation of 3 joints" in text
    written = json.loads((out / "backlash.json").read_text())
    assert written["backlash_mode[0]"] == 2.0
    assert 0.25 < written["backlash_lambda_pos_mm[0]"] < 0.31  # the plant's 0.28 mm
    assert (out / "backlash_fit.png").stat().st_size > 10_000

    code = turbot(
        "kappa",
        "--sil",
        "--segments",
        "1",
        "--theta-step-deg",
        "30",
        "--delta-step-deg",
        "180",
        "--out",
        str(out),
        "--sil-params",
        str(out / "backlash.json"),
        "--backup",
        str(tmp_path / "b.json"),
    )
    text = capsys.readouterr().out
    assert code == 0, text
    assert "wrote 156 kappa parameters, saved" in text
    kappa = json.loads((out / "kappa.json").read_text())
    assert len(kappa) == 156 and all(1.7 < v < 2.0 for v in kappa.values())
    backup = json.loads((tmp_path / "b.json").read_text())
    assert set(backup) == set(kappa) and all(abs(v - 1.725) < 1e-6 for v in backup.values())
    assert turbot("restore", "--sil", str(tmp_path / "b.json")) == 0
    assert "restored 156 parameters" in capsys.readouterr().out


def test_evaluate_writes_the_figures_and_the_map(tmp_path, capsys) -> None:
    out = tmp_path / "ev"
    code = turbot(
        "evaluate",
        "--sil",
        "--segments",
        "2",
        "--theta-step-deg",
        "30",
        "--delta-step-deg",
        "180",
        "--out",
        str(out),
    )
    assert code == 0
    figures = json.loads((out / "evaluation.json").read_text())
    assert figures["segment2_mean_abs_error_deg"] > 5.0  # uncalibrated: mostly backlash
    assert (out / "error_map.png").exists()
    assert "segment 2: mean |bending error|" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "code", "words"),
    [
        (("kappa", "--sil", "--theta-step-deg", "7"), ExitCode.USAGE, "must divide 60"),
        (("kappa", "--sil", "--segments", "4"), ExitCode.USAGE, "segments are 1, 2, 3"),
        (("kappa", "--sil", "--max-iterations", "0"), ExitCode.USAGE, "max-iterations"),
        (("backlash", "--sil", "--amplitude-deg", "80"), ExitCode.USAGE, "outside 5..60"),
        (("restore", "--sil", "/nonexistent/backup.json"), ExitCode.FILE_ERROR, "cannot read"),
    ],
)
def test_bad_input_is_refused_before_anything_moves(argv, code, words, capsys) -> None:
    assert turbot(*argv) == code
    assert words in capsys.readouterr().out


def test_restore_checks_every_value_before_writing(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"kappa[0][0]": 1.8, "kappa[0][1]": 9.0}))
    assert turbot("restore", "--sil", str(bad)) == ExitCode.USAGE
    assert "kappa[0][1] = 9 outside [0.1, 5]" in capsys.readouterr().out
    bad.write_text(json.dumps({"no_such_param": 1.0}))
    assert turbot("restore", "--sil", str(bad)) == ExitCode.USAGE
    bad.write_text("[1, 2]")
    assert turbot("restore", "--sil", str(bad)) == ExitCode.FILE_ERROR
