"""Layers of the host package: kinematics is below control (control imports
kinematics, never the other way round), so neither can be half-initialised by
the other at import."""

from __future__ import annotations

import json
import subprocess
import sys


def test_kinematics_imports_no_control_module() -> None:
    code = (
        "import json, pkgutil, importlib, sys, turbot.kinematics as k\n"
        "for m in pkgutil.iter_modules(k.__path__):\n"
        "    importlib.import_module(f'turbot.kinematics.{m.name}')\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('turbot.control'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []
