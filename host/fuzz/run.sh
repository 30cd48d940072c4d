#!/usr/bin/env bash
# Run every atheris harness of the host (host/fuzz/atheris_*.py) for longer.
#   host/fuzz/run.sh [SECONDS]      SECONDS per harness, default 600
#   host/fuzz/run.sh --corpus       regenerate the seed corpus only
# Environment: TURBOT_HOST_FUZZ_WORK (default /tmp/turbot-host-fuzz),
# TURBOT_HARNESSES (space-separated subset, default all).
# New inputs go to $WORK/<harness>/ (the committed seeds in host/fuzz/corpus/
# are read, never written); reproducers to $WORK/crash-<harness>-*. Prints:
#   fuzz.host_<name>.execs N
#   fuzz.host_<name>.crashes N
# and exits non-zero if any harness found something (or failed to run).
# A finding goes to host/fuzz/regressions/<harness>/ with its fix. The loop is
# tests/fuzz/fuzz_each.sh, shared with firmware/fuzz/run.sh.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
export PYTHONPATH="$ROOT/host/src${PYTHONPATH:+:$PYTHONPATH}"
PY="${PYTHON:-python3}"
WORK="${TURBOT_HOST_FUZZ_WORK:-/tmp/turbot-host-fuzz}"
HARNESSES="${TURBOT_HARNESSES:-codec supervisor udp_master files}"

if [[ "${1:-}" == "--corpus" ]]; then
  "$PY" "$HERE/make_corpus.py"
  exit 0
fi

# shellcheck source=SCRIPTDIR/../../tests/fuzz/fuzz_each.sh
source "$ROOT/tests/fuzz/fuzz_each.sh"
fuzz_command() { "$PY" "$HERE/atheris_$1.py" "${@:2}"; }
fuzz_key() { echo "fuzz.host_$1.$2"; }
# shellcheck disable=SC2086  # HARNESSES is a space-separated list
fuzz_each "${1:-600}" "$WORK" "$HERE/corpus" $HARNESSES
