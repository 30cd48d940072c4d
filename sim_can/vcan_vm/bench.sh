#!/usr/bin/env bash
# Boot-time figures of the vcan VM: N runs of `true` per guest CPU count,
# min / median / max of qemu-to-command and total wall time (from run.sh's
# timing line). Figures only; nothing is asserted.
#   sim_can/vcan_vm/bench.sh [N=5] [SMP...=1 2]
set -euo pipefail
here=$(dirname "${BASH_SOURCE[0]}")
runs=${1:-5}
shift || true
smps=("$@")
[[ ${#smps[@]} -gt 0 ]] || smps=(1 2)

"$here/setup.sh" >/dev/null
for smp in "${smps[@]}"; do
  boot=()
  total=()
  for ((i = 0; i < runs; i++)); do
    line=$("$here/run.sh" --vm --smp "$smp" -- true 2>&1 >/dev/null | grep 'vcan_vm: timing:')
    boot+=("$(sed -n 's/.*qemu-to-command \([0-9.]*\) s.*/\1/p' <<<"$line")")
    total+=("$(sed -n 's/.*total \([0-9.]*\) s.*/\1/p' <<<"$line")")
  done
  stats() { printf '%s\n' "$@" | sort -n | awk '{v[NR] = $1} END {
    printf "min %.2f  median %.2f  max %.2f s", v[1], v[int((NR + 1) / 2)], v[NR] }'; }
  echo "smp $smp, $runs runs: qemu-to-command $(stats "${boot[@]}") | total $(stats "${total[@]}")"
done
echo "host load average: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) CPUs"
