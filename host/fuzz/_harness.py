"""What the atheris harnesses share: instrumented imports and the entry point.

Each harness is ``atheris_<name>.py`` with ``test_one_input(data: bytes)``
that raises only on a finding: an exception that is not the code's documented
error type, or a broken invariant (AssertionError). Run one directly with
libFuzzer options: ``python3 host/fuzz/atheris_codec.py -max_total_time=30
WORK_DIR host/fuzz/corpus/codec`` (host/fuzz/run.sh runs them all).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import atheris


def instrumented():
    """Context manager: coverage-instrument turbot's modules as they import.

    Only turbot: cantools, numpy and python-can are the libraries under the
    code, not the code under test, and instrumenting them slows every input.
    """
    return atheris.instrument_imports(include=["turbot"])


def main(test_one_input: Callable[[bytes], None]) -> None:
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()
