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
# A finding goes to host/fuzz/regressions/<harness>/ with its fix.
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

SECONDS_EACH="${1:-600}"
failed=0
mkdir -p "$WORK"
for h in $HARNESSES; do
  mkdir -p "$WORK/$h"
  log="$WORK/$h.log"
  rc=0
  "$PY" "$HERE/atheris_$h.py" -max_total_time="$SECONDS_EACH" -print_final_stats=1 -timeout=10 \
    -artifact_prefix="$WORK/crash-$h-" "$WORK/$h" "$HERE/corpus/$h" >"$log" 2>&1 || rc=$?
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  crashes=0
  if [[ $rc -ne 0 ]]; then
    crashes=1  # atheris stops at the first finding
    failed=1
    echo "== $h FAILED (exit $rc), tail of $log:" >&2
    tail -40 "$log" >&2
  fi
  echo "fuzz.host_$h.execs ${execs:-0}"
  echo "fuzz.host_$h.crashes $crashes"
done
exit $failed
