# shellcheck shell=bash
# The loop of firmware/fuzz/run.sh (libFuzzer binaries) and host/fuzz/run.sh
# (atheris scripts, libFuzzer inside): each harness in turn, from its seed
# corpus, for a bounded time, and its two figures. Sourced, not run. The
# caller defines
#   fuzz_command NAME ARGS...   runs harness NAME with the libFuzzer ARGS
#   fuzz_key NAME execs|crashes prints the figure's key (each script keeps
#                               the names its readers already know)
# then calls
#   fuzz_each SECONDS WORK CORPUS NAME...
# which writes, per harness,
#   WORK/NAME/         new inputs (CORPUS/NAME, the committed seeds, is read,
#                      never written)
#   WORK/NAME.log      the run's output
#   WORK/crash-NAME-*  reproducers of a finding
# prints "KEY N" for execs and crashes, and returns 1 if any harness found
# something (or failed to run), 0 otherwise.

fuzz_each() {
  local seconds=$1 work=$2 corpus=$3
  shift 3
  local name log rc execs crashes failed=0
  mkdir -p "$work"
  for name in "$@"; do
    mkdir -p "$work/$name"
    log="$work/$name.log"
    rc=0
    # -rss_limit_mb: the default 2 GiB is fine; -timeout 10 s catches a hang
    # (one input of any harness runs far below that).
    fuzz_command "$name" -max_total_time="$seconds" -print_final_stats=1 -timeout=10 \
      -artifact_prefix="$work/crash-$name-" "$work/$name" "$corpus/$name" >"$log" 2>&1 || rc=$?
    execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
    crashes=0
    if [[ $rc -ne 0 ]]; then
      crashes=1 # libFuzzer (and atheris) stops at the first finding
      failed=1
      echo "== $name FAILED (exit $rc), tail of $log:" >&2
      tail -40 "$log" >&2
    fi
    echo "$(fuzz_key "$name" execs) ${execs:-0}"
    echo "$(fuzz_key "$name" crashes) $crashes"
  done
  return $failed
}
