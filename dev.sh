#!/usr/bin/env bash
# The project's two entry points on a fresh machine (Debian 12, Python 3.11):
#
#   ./dev.sh demo   set everything up, build, and run the main job
#   ./dev.sh test   set everything up, build (plain and ASan+UBSan), lint, and
#                   run every test: ctest, pytest (protocol, host, firmware via
#                   cffi, sim bus, HIL, CLI end to end, vcan through the QEMU
#                   harness, the core on an emulated Cortex-M4F, libFuzzer
#                   smoke runs and cppcheck)
#
# Set-up is idempotent: packages are installed only when missing.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)

APT_PACKAGES=(cmake ninja-build g++ libeigen3-dev clang-format can-utils iproute2 valgrind
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm
  clang libclang-rt-14-dev cppcheck)
JOBS=${JOBS:-2}

log() { printf '\n== %s\n' "$*"; }

need_root() {
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null; then sudo "$@"; else
      echo "dev.sh: installing system packages needs root (or sudo): $*" >&2; exit 1
    fi
  else "$@"; fi
}

setup_system() {
  local missing=()
  for p in "${APT_PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    log "installing system packages: ${missing[*]}"
    need_root apt-get update -qq
    need_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      "${missing[@]}"
  fi
}

setup_python() {
  # Reinstall when `turbot` resolves to another checkout (an editable install
  # elsewhere would silently test the wrong tree).
  local here
  here=$(python3 -c "import turbot, can, cantools, cffi, numpy, pytest, matplotlib, atheris, pytest_rerunfailures; \
print(turbot.__file__)" 2>/dev/null || true)
  if [[ "$here" != "$ROOT/host/src/turbot/"* ]] || ! command -v ruff >/dev/null; then
    log "installing the host package and its Python dependencies"
    python3 -m pip install -q --disable-pip-version-check -e "host[dev,plot]"
  fi
}

build() {  # build DIR [extra cmake args]
  local dir=$1; shift
  log "building firmware in $dir"
  cmake -S . -B "$dir" -G Ninja "$@" >/dev/null
  cmake --build "$dir" -j "$JOBS"
}

lint() {
  log "lint: ruff check, ruff format --check, clang-format"
  ruff check .
  ruff format --check .
  mapfile -t cxx < <(git ls-files 'firmware/*.cpp' 'firmware/*.h' 'firmware/*.c')
  if [ ${#cxx[@]} -gt 0 ]; then clang-format --dry-run -Werror "${cxx[@]}"; fi
}

run_tests() {
  setup_system
  setup_python
  log "provisioning the vcan VM (QEMU, Debian kernel, initramfs; cached after the first run)"
  bash sim_can/vcan_vm/setup.sh
  lint
  build build
  log "ctest"
  (cd build && ctest --output-on-failure -j "$JOBS")
  build build-asan -DTURBOT_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
  log "ctest under ASan+UBSan"
  (cd build-asan && ctest --output-on-failure -j "$JOBS")
  log "pytest"
  TURBOT_SIL_LIB="$ROOT/build/firmware/libturbot_sil.so" TURBOT_BUILD_DIR="$ROOT/build" \
    TURBOT_FW="$ROOT/build/firmware/turbot-fw" python3 -m pytest -q
}

run_demo() {
  setup_system
  setup_python
  build build
  log "bus budget of the default rates (from protocol/turbot.dbc)"
  python3 -m turbot.cli bus-budget
  log "the simulated unit homed and moved by the host, over the sim bus"
  TURBOT_BUILD_DIR="$ROOT/build" python3 -m turbot.cli demo --out out/demo
}

case "${1:-}" in
  demo) run_demo ;;
  test) run_tests ;;
  *) echo "usage: ./dev.sh demo | test" >&2; exit 2 ;;
esac
