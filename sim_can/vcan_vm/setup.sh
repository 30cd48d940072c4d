#!/usr/bin/env bash
# Provision the vcan VM ahead of time (CI's first step): host packages, the
# Debian kernel and the initramfs, into $TURBOT_VCAN_CACHE (default
# /var/cache/turbot-vcan). Idempotent; a second call does no network access.
#   --refresh  forget the cached kernel and fetch the current one
set -euo pipefail
# shellcheck source-path=SCRIPTDIR
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
if [[ ${1:-} == --refresh ]]; then
  rm -f "$VV_CACHE/kernel/current"
fi
vv_provision
echo "kernel:    $VV_KERNEL_IMAGE ($(<"$VV_KERNEL_DIR/kver"))"
echo "initramfs: $VV_INITRAMFS"
