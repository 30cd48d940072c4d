"""The CLI's table of subcommands: what `turbot --help` lists without importing
a command is what the command modules register, and a command imports only
its own module (no numpy, cantools or supervisor for --version or a refused
e-stop)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from turbot.cli import COMMANDS, build_parser
from turbot.exitcodes import ExitCode

HEAVY = ("numpy", "cantools", "can", "matplotlib", "turbot.supervisor", "turbot.protocol")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, str]:
    """name -> help of the parser's subcommands."""
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return {c.dest: c.help for c in sub._choices_actions}


def test_table_matches_what_the_modules_register() -> None:
    full = build_parser(full=True)
    registered = _subcommands(full)
    table = {name: help_text for name, _, help_text in COMMANDS}
    assert registered == table
    (sub,) = [a for a in full._actions if isinstance(a, argparse._SubParsersAction)]
    for name, module, _ in COMMANDS:
        handler = sub.choices[name].get_default("handler")
        assert handler is not None, name
        assert handler.__module__ == f"turbot.cli.{module}", name


def test_lazy_parser_lists_every_command_and_parses_the_chosen_one() -> None:
    lazy = build_parser("estop")
    assert _subcommands(lazy) == {name: h for name, _, h in COMMANDS}
    args = lazy.parse_args(["estop", "--all", "-i", "virtual"])
    assert args.all and args.interface == "virtual" and args.handler.__name__ == "run_estop"


def _modules_after(argv: list[str], tmp_path: Path) -> tuple[int, str, list[str]]:
    """Run turbot.cli.main(argv) in a fresh interpreter with no python-can
    configuration; (exit code, stderr, heavy or command modules imported)."""
    code = (
        "import json, sys\n"
        "from turbot.cli import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as e:\n"
        "    rc = e.code\n"
        f"heavy = {HEAVY!r}\n"
        "mods = sorted(m for m in sys.modules if m.startswith('turbot.cli.')"
        " or any(m == h or m.startswith(h + '.') for h in heavy))\n"
        "print(json.dumps([rc, mods]))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(tmp_path)
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    rc, mods = json.loads(proc.stdout.splitlines()[-1])
    return rc, proc.stderr, mods


def test_version_imports_no_command(tmp_path: Path) -> None:
    rc, _, mods = _modules_after(["--version"], tmp_path)
    assert rc == 0 and mods == []


def test_estop_without_a_bus_imports_only_its_module_and_python_can(tmp_path: Path) -> None:
    rc, err, mods = _modules_after(["estop"], tmp_path)
    assert rc == int(ExitCode.NO_BUS)
    assert err.count("\n") == 1 and err.startswith("turbot estop: cannot open the CAN bus")
    commands = [m for m in mods if m.startswith("turbot.cli.")]
    assert commands == ["turbot.cli.common", "turbot.cli.node_cmd"]
    others = {m.split(".")[0] for m in mods if not m.startswith("turbot.")}
    assert others == {"can"}, others  # no numpy, cantools or matplotlib
    assert "turbot.supervisor" not in mods
