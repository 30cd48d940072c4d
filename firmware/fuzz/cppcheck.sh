#!/usr/bin/env bash
# Static analysis of the firmware with cppcheck; exit 1 on any finding not
# suppressed (with its reason) in firmware/cppcheck.suppressions.
#   firmware/fuzz/cppcheck.sh [GENERATED_DIR]
# CPPCHECK_PATHS overrides the checked paths (the self-test plants a bug);
# CPPCHECK_SUPPRESSIONS the suppressions file (the stale-entry test uses none).
# GENERATED_DIR holds turbot_can.h / turbot_params.h / turbot_profile.h
# (default: generated into a temporary directory with the build's own
# generator commands, so this runs without a build). Eigen is deliberately
# not on the include path: cppcheck then treats it as an unknown library
# instead of analysing (and slowly expanding) its templates.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
GEN="${1:-}"
if [[ -z "$GEN" ]]; then
  GEN="$(mktemp -d)"
  trap 'rm -rf "$GEN"' EXIT
  python3 -m cantools generate_c_source --use-float --use-round --database-name turbot_can \
    -o "$GEN" protocol/turbot.dbc >/dev/null
  python3 firmware/tools/gen_config.py protocol/turbot_profile.toml protocol/parameters.toml \
    "$GEN" >/dev/null
fi

exec cppcheck --std=c++17 --enable=warning,performance,portability --error-exitcode=1 \
  --inline-suppr --suppressions-list="${CPPCHECK_SUPPRESSIONS:-firmware/cppcheck.suppressions}" --quiet -j2 \
  --template='{file}:{line}: {severity}:{id}: {message}' \
  -I firmware -I "$GEN" ${CPPCHECK_PATHS:-firmware/core firmware/sim firmware/app firmware/hal}
