#!/usr/bin/env bash
# Build (if needed) and run every libFuzzer harness of the firmware core.
#   firmware/fuzz/run.sh [SECONDS]     SECONDS per fuzzer, default 600
#   firmware/fuzz/run.sh --corpus      regenerate the seed corpus only
# Environment: TURBOT_FUZZ_BUILD (default /work/build-fuzz), TURBOT_FUZZERS
# (space-separated subset, default all three).
# New inputs go to $BUILD/work/<fuzzer>/ (the committed seeds in
# firmware/fuzz/corpus/ are read, never written); crash reproducers go to
# $BUILD/work/crash-<fuzzer>-*. Prints per fuzzer:
#   fuzz.execs_<name> N
#   fuzz.crashes_<name> N
# and exits non-zero if any fuzzer crashed (or failed to run).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD="${TURBOT_FUZZ_BUILD:-/work/build-fuzz}"
FUZZERS="${TURBOT_FUZZERS:-fuzz_frames fuzz_param_store fuzz_decode}"

if [[ ! -f "$BUILD/build.ninja" ]]; then
  cmake -S "$ROOT/firmware/fuzz" -B "$BUILD" -G Ninja \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ >/dev/null
fi
cmake --build "$BUILD" -j2 >/dev/null

if [[ "${1:-}" == "--corpus" ]]; then
  for f in fuzz_frames fuzz_param_store fuzz_decode; do
    rm -rf "$ROOT/firmware/fuzz/corpus/$f"
    mkdir -p "$ROOT/firmware/fuzz/corpus/$f"
  done
  "$BUILD/make_corpus" "$ROOT/tests/vectors/frames.txt" "$ROOT/firmware/fuzz/corpus"
  exit 0
fi

SECONDS_EACH="${1:-600}"
failed=0
for f in $FUZZERS; do
  work="$BUILD/work/$f"
  mkdir -p "$work"
  log="$BUILD/work/$f.log"
  rc=0
  # -rss_limit_mb: the default 2 GiB is fine; -timeout 10 s catches a hang
  # (one input is bounded to a few thousand ticks, far below that).
  "$BUILD/$f" -max_total_time="$SECONDS_EACH" -print_final_stats=1 -timeout=10 \
    -artifact_prefix="$BUILD/work/crash-$f-" "$work" "$ROOT/firmware/fuzz/corpus/$f" \
    >"$log" 2>&1 || rc=$?
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  crashes=0
  if [[ $rc -ne 0 ]]; then
    crashes=1  # libFuzzer stops at the first crash
    failed=1
    echo "== $f FAILED (exit $rc), tail of $log:" >&2
    tail -40 "$log" >&2
  fi
  echo "fuzz.execs_$f ${execs:-0}"
  echo "fuzz.crashes_$f $crashes"
done
exit $failed
