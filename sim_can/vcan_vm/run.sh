#!/usr/bin/env bash
# Run a command with a real SocketCAN vcan0 up.
#
#   sim_can/vcan_vm/run.sh [options] -- CMD ARGS...
#
# If this kernel can create vcan0 (or already has it), CMD runs natively.
# Otherwise (the usual case here: the host kernel has no CAN support) CMD runs
# inside a throw-away QEMU/TCG VM booted on Debian's kernel, with:
#   - the host root, read-only over 9p, as /; cwd = the caller's cwd;
#   - tmpfs on /tmp, /run, /dev/shm; every --share DIR writable at its own path;
#   - the caller's environment (PATH, PYTHONPATH, HOME, ...), plus
#     PYTHONDONTWRITEBYTECODE=1, "-p no:cacheprovider" in PYTEST_ADDOPTS and
#     TURBOT_VCAN_GUEST=1 (a pyenv shim found first for python3 gets the interpreter it
#     would pick put ahead of it: shims cost seconds under TCG);
#   - stdin = /dev/null; stdout and stderr both arrive on this script's stdout
#     (the serial console; a pipe in the guest unless our stdout is a
#     terminal). The harness's own messages go to stderr.
# The VM log shows `uname -r` and `ip -details link show vcan0` before CMD.
#
# Exit status: CMD's own, or (with a "vcan_vm: ERROR" line on stderr)
#   123 the VM booted but CMD's status never came back
#   124 --timeout expired (the VM was killed)
#   125 provisioning failed, QEMU did not start, the guest never booted, or
#       its setup (modules, mounts, vcan0) failed
#
# Options (environment variable in brackets):
#   --timeout S      kill the VM after S seconds [TURBOT_VCAN_TIMEOUT, 900]
#   --boot-timeout S fail (125) if the guest has not booted after S seconds
#                    [TURBOT_VCAN_BOOT_TIMEOUT, 120; a normal boot takes 3-5 s]
#   --share DIR      mount DIR writable at the same path in the VM (repeatable)
#                    [TURBOT_VCAN_SHARES, colon-separated]
#   --share-ro DIR   the same, read-only (for paths under /tmp, which is a tmpfs)
#   --vm | --native  force a mode [TURBOT_VCAN_MODE=auto|vm|native]
#   --mem MIB        guest memory [TURBOT_VCAN_MEM, 512]
#   --smp N          guest CPUs [TURBOT_VCAN_SMP, 1]
#   --nice N         run QEMU at niceness N (negative: ahead of other work on a
#                    loaded host; needs root) [TURBOT_VCAN_NICE, 0]
#   --net            a virtio NIC on QEMU user networking: the guest is
#                    10.0.2.15 and reaches the host's 127.0.0.1 as 10.0.2.2
#                    (turbot-canbridge joins vcan0 to a sim bus server there)
#                    [TURBOT_VCAN_NET=1]
#   --verbose        show the guest kernel's log
# Other knobs: TURBOT_VCAN_CACHE (cache dir, default /var/cache/turbot-vcan),
#   TURBOT_VCAN_KERNEL (kernel image to boot instead of the cached one),
#   TURBOT_VCAN_KEEP_PATH=1 (leave pyenv shims first in the guest's PATH), and
#   for experiments TURBOT_VCAN_MACHINE (q35), TURBOT_VCAN_APPEND (more kernel
#   command line), TURBOT_VCAN_QEMU_ARGS (more QEMU arguments, split on blanks).
set -uo pipefail

# shellcheck source-path=SCRIPTDIR
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

timeout_s=${TURBOT_VCAN_TIMEOUT:-900}
boot_timeout_s=${TURBOT_VCAN_BOOT_TIMEOUT:-120}
mode=${TURBOT_VCAN_MODE:-auto}
mem_mib=${TURBOT_VCAN_MEM:-512}
smp=${TURBOT_VCAN_SMP:-1}
net=${TURBOT_VCAN_NET:-0}
nice_n=${TURBOT_VCAN_NICE:-0}
verbose=0
shares_rw=()
shares_ro=()
if [[ -n ${TURBOT_VCAN_SHARES:-} ]]; then
  IFS=: read -r -a shares_rw <<<"$TURBOT_VCAN_SHARES"
fi

usage() {
  sed -n '2,/^set -uo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//' >&2
  exit 2
}

while [[ $# -gt 0 ]]; do
  case $1 in
    --timeout) timeout_s=${2:?}; shift 2 ;;
    --boot-timeout) boot_timeout_s=${2:?}; shift 2 ;;
    --share) shares_rw+=("${2:?}"); shift 2 ;;
    --share-ro) shares_ro+=("${2:?}"); shift 2 ;;
    --vm) mode=vm; shift ;;
    --native) mode=native; shift ;;
    --mem) mem_mib=${2:?}; shift 2 ;;
    --smp) smp=${2:?}; shift 2 ;;
    --verbose) verbose=1; shift ;;
    --net) net=1; shift ;;
    --nice) nice_n=${2:?}; shift 2 ;;
    --) shift; break ;;
    -h | --help) usage ;;
    *) echo "vcan_vm: unknown option $1" >&2; usage ;;
  esac
done
[[ $# -gt 0 ]] || { echo "vcan_vm: no command given" >&2; usage; }
[[ $timeout_s =~ ^[0-9]+$ && $timeout_s -gt 0 ]] || vv_die 2 "--timeout must be a positive integer"
[[ $boot_timeout_s =~ ^[0-9]+$ && $boot_timeout_s -gt 0 ]] ||
  vv_die 2 "--boot-timeout must be a positive integer"
[[ $mem_mib =~ ^[0-9]+$ && $mem_mib -ge 128 ]] || vv_die 2 "--mem must be at least 128 (MiB)"
[[ $smp =~ ^[0-9]+$ && $smp -ge 1 ]] || vv_die 2 "--smp must be a positive integer"
[[ $nice_n =~ ^-?[0-9]+$ ]] || vv_die 2 "--nice must be an integer"
case $mode in auto | vm | native) ;; *) vv_die 2 "TURBOT_VCAN_MODE must be auto, vm or native" ;; esac

# ---------------------------------------------------------------- native mode
vv_native_vcan_up() {
  if ! ip link show vcan0 >/dev/null 2>&1; then
    [[ $EUID == 0 ]] || return 1
    modprobe vcan >/dev/null 2>&1
    ip link add dev vcan0 type vcan >/dev/null 2>&1 || return 1
  fi
  ip link set up vcan0 >/dev/null 2>&1 || ip link show vcan0 | grep -q '[<,]UP[,>]'
}

if [[ $mode != vm ]] && vv_native_vcan_up; then
  vv_log "native vcan0 on this kernel"
  echo "vcan_vm(native): kernel $(uname -r)"
  ip -details link show vcan0
  # Same signal behaviour as the VM path: the command does not outlive us.
  timeout --foreground -k 5 "$timeout_s" "$@"
  rc=$?
  [[ $rc == 0 ]] || vv_log "the command failed natively with exit status $rc"
  exit "$rc"
fi
[[ $mode == native ]] && vv_die "$VV_EXIT_NO_BOOT" "native mode requested but this kernel cannot create vcan0"

# -------------------------------------------------------------------- VM mode
t_start=$(date +%s.%N)
vv_provision
kernel=${TURBOT_VCAN_KERNEL:-$VV_KERNEL_IMAGE}
[[ -r $kernel ]] || vv_die "$VV_EXIT_NO_BOOT" "kernel image $kernel is not readable"

alive() { [[ -e /proc/$1/stat ]] && [[ $(</proc/"$1"/stat) != *") Z "* ]]; }

# Job directories of SIGKILLed runs (no trap ran) are removed by the next run.
for stale in "${TMPDIR:-/tmp}"/turbot-vcan-job.*; do
  [[ -f $stale/owner ]] && ! alive "$(<"$stale/owner")" && rm -rf "$stale"
done
job=$(mktemp -d "${TMPDIR:-/tmp}/turbot-vcan-job.XXXXXX") || vv_die "$VV_EXIT_NO_BOOT" "mktemp failed"
echo $$ >"$job/owner"
qpid=""
watchdog_pid=""
# shellcheck disable=SC2317  # invoked by the traps
cleanup() {
  [[ -n $qpid ]] && kill -KILL "$qpid" 2>/dev/null
  [[ -n $watchdog_pid ]] && kill "$watchdog_pid" 2>/dev/null
  rm -rf "$job"
}
trap cleanup EXIT
trap 'vv_log "interrupted"; exit 130' INT TERM

# Paths under these are tmpfs in the guest, so the host's files are not there.
vv_under_guest_tmpfs() {
  [[ $1 == /tmp || $1 == /tmp/* || $1 == /run || $1 == /run/* || $1 == /dev/shm/* ]]
}

qemu_shares=()
: >"$job/mounts"
n_share=0
add_share() { # MODE PATH
  local share_mode=$1 path
  path=$(realpath -e -- "$2" 2>/dev/null) || vv_die 2 "share $2 does not exist"
  [[ -d $path ]] || vv_die 2 "share $path is not a directory"
  [[ $path != *$'\n'* && $path != *' '* ]] || vv_die 2 "share path '$path' has a blank"
  [[ $path != / ]] || vv_die 2 "cannot share / writable"
  local tag=share$n_share ro=""
  n_share=$((n_share + 1))
  [[ $share_mode == ro ]] && ro=",readonly=on"
  qemu_shares+=(-virtfs "local,path=$path,mount_tag=$tag,security_model=none,multidevs=remap$ro")
  echo "$tag $share_mode $path" >>"$job/mounts"
}
for d in "${shares_rw[@]}"; do [[ -n $d ]] && add_share rw "$d"; done
for d in "${shares_ro[@]}"; do [[ -n $d ]] && add_share ro "$d"; done

# The caller's cwd must exist in the guest: share it read-only if the guest
# would otherwise hide it under a tmpfs (and no share covers it already).
cwd=$(pwd -P)
if vv_under_guest_tmpfs "$cwd"; then
  covered=0
  while read -r _ _ p; do
    [[ $cwd == "$p" || $cwd == "$p"/* ]] && covered=1
  done <"$job/mounts"
  [[ $covered == 1 ]] || add_share ro "$cwd"
fi

# The script the guest runs inside the chroot: environment, cwd, CMD.
{
  echo '# generated by sim_can/vcan_vm/run.sh'
  while IFS= read -r -d '' kv; do
    name=${kv%%=*}
    [[ $name =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]] || continue
    case $name in PWD | OLDPWD | SHLVL | _ | TMPDIR) continue ;; esac
    printf 'export %s=%q\n' "$name" "${kv#*=}"
  done < <(env -0)
  # TMPDIR survives only if it is usable in the guest (e.g. a --share).
  if [[ -n ${TMPDIR:-} ]]; then
    printf 'if mkdir -p %q 2>/dev/null && [ -w %q ]; then export TMPDIR=%q; fi\n' \
      "$TMPDIR" "$TMPDIR" "$TMPDIR"
  fi
  echo 'export PYTHONDONTWRITEBYTECODE=1 TURBOT_VCAN_GUEST=1'
  # A harness started by CMD finds vcan0 here and runs natively, not nested.
  echo 'unset TURBOT_VCAN_MODE TURBOT_VCAN_KERNEL TURBOT_VCAN_NET'
  # A pyenv shim is a chain of bash scripts: 0.1 s here, 6-7 s under TCG. When
  # the python3 that PATH finds first is a shim, put the interpreter pyenv
  # would pick (for this cwd) ahead of it instead; a python3 ahead of the
  # shims (a project venv, the system's) stays the one found.
  if [[ $(command -v python3) == */.pyenv/shims/python3 && ${TURBOT_VCAN_KEEP_PATH:-0} != 1 ]] &&
    py=$(pyenv which python3 2>/dev/null); then
    # shellcheck disable=SC2016  # $PATH expands in the guest
    printf 'export PATH=%q:"$PATH"\n' "$(dirname "$py")"
  fi
  # shellcheck disable=SC2016  # expands in the guest
  echo 'export PYTEST_ADDOPTS="${PYTEST_ADDOPTS:+$PYTEST_ADDOPTS }-p no:cacheprovider"'
  printf 'cd -- %q || { echo "vcan_vm(guest): cannot cd to %q" >&2; exit 125; }\n' "$cwd" "$cwd"
  printf 'exec'
  printf ' %q' "$@"
  printf '\n'
} >"$job/run"

[[ -t 1 ]] && : >"$job/tty"

cmdline="console=ttyS0 panic=-1"
if [[ $verbose == 1 ]]; then cmdline+=" loglevel=7"; else cmdline+=" quiet loglevel=1"; fi
# Skip work that costs seconds under TCG and means nothing in a disposable VM.
# (cryptomgr.notests alone saves about 0.3 s of algorithm self-tests.)
cmdline+=" mitigations=off cryptomgr.notests no_timer_check tsc=reliable i8042.noaux i8042.nokbd"
cmdline+=" ${TURBOT_VCAN_APPEND:-}"

qemu_args=(
  -machine "${TURBOT_VCAN_MACHINE:-q35},accel=tcg" -cpu max -m "$mem_mib" -smp "$smp"
  -nodefaults -no-user-config -display none -serial stdio -no-reboot
  -kernel "$kernel" -initrd "$VV_INITRAMFS" -append "$cmdline"
  -virtfs "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap"
  -virtfs "local,path=$job,mount_tag=turbotjob,security_model=none"
  "${qemu_shares[@]}"
)
# romfile= : no PXE option ROM (the kernel is booted directly; ipxe-qemu is a
# recommends, not installed).
[[ $net == 1 ]] && qemu_args+=(-netdev "user,id=net0" -device "virtio-net-pci,netdev=net0,romfile=")
# Extra QEMU arguments, split on blanks (for experiments; no quoting).
read -r -a extra_qemu_args <<<"${TURBOT_VCAN_QEMU_ARGS:-}"
qemu_args+=("${extra_qemu_args[@]}")

vv_log "booting the VM (TCG, ${mem_mib} MiB, ${smp} CPU$([[ $net == 1 ]] && echo ', user net')) for: $*"
t_qemu=$(date +%s.%N)
# If this script is SIGKILLed (say, by a test runner's timeout) no trap runs:
# the parent-death signal still takes QEMU down instead of leaving it spinning.
deathsig=()
command -v setpriv >/dev/null && deathsig=(setpriv --pdeathsig KILL --)
[[ $nice_n != 0 ]] && deathsig=(nice -n "$nice_n" "${deathsig[@]}")
"${deathsig[@]}" qemu-system-x86_64 "${qemu_args[@]}" </dev/null &
qpid=$!
# Watchdog: polls once a second instead of sleeping the whole timeout, so it
# ends by itself within a second of QEMU, or of this script (SIGKILLed: QEMU
# then dies of its parent-death signal, but may stay a zombie for a while).
(
  boot_deadline=$((SECONDS + boot_timeout_s))
  deadline=$((SECONDS + timeout_s))
  while alive "$qpid" && alive $$; do
    verdict=""
    [[ $SECONDS -ge $deadline ]] && verdict=timed_out
    [[ $SECONDS -ge $boot_deadline && ! -f $job/booted ]] && verdict=boot_timed_out
    if [[ -n $verdict ]]; then
      : >"$job/$verdict"
      kill -TERM "$qpid" 2>/dev/null
      sleep 5
      kill -KILL "$qpid" 2>/dev/null
      exit 0
    fi
    sleep 1
  done
) >/dev/null 2>&1 &
watchdog_pid=$!
wait "$qpid"
qemu_rc=$?
qpid=""
t_end=$(date +%s.%N)

if [[ -f $job/boot_timed_out ]]; then
  vv_die "$VV_EXIT_NO_BOOT" "the VM did not boot within ${boot_timeout_s} s and was killed;" \
    "rerun with --verbose for the guest kernel log"
fi
if [[ -f $job/timed_out ]]; then
  vv_die "$VV_EXIT_TIMEOUT" "timeout: the VM ran longer than ${timeout_s} s and was killed"
fi
if [[ ! -f $job/booted ]]; then
  vv_die "$VV_EXIT_NO_BOOT" "the VM did not boot (qemu exit status $qemu_rc, kernel $kernel);" \
    "rerun with --verbose for the guest kernel log"
fi
if [[ -f $job/failed ]]; then
  vv_die "$VV_EXIT_NO_BOOT" "the VM booted but its setup failed: $(<"$job/failed")"
fi
if [[ ! -f $job/status ]]; then
  vv_die "$VV_EXIT_NO_STATUS" "the VM booted but the command's exit status never came back" \
    "(qemu exit status $qemu_rc)"
fi
rc=$(<"$job/status")
[[ $rc =~ ^[0-9]+$ ]] || vv_die "$VV_EXIT_NO_STATUS" "garbled exit status '$rc' from the VM"

mtime() { stat -c %.6Y "$1"; }
awk -v s="$t_start" -v q="$t_qemu" -v b="$(mtime "$job/booted")" -v c="$(mtime "$job/started")" \
  -v x="$(mtime "$job/status")" -v e="$t_end" -v rc="$rc" 'BEGIN {
  printf "vcan_vm: timing: provision %.2f s, qemu-to-root-mounted %.2f s, qemu-to-command %.2f s," \
    " command %.2f s, poweroff %.2f s, total %.2f s (exit status %d)\n",
    q - s, b - q, c - q, x - c, e - x, e - s, rc }' >&2
[[ $rc == 0 ]] || vv_log "the command failed in the VM with exit status $rc"
exit "$rc"
