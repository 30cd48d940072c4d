# shellcheck shell=bash disable=SC2034  # constants and results are for the sourcing script
# Shared by setup.sh and run.sh: provisioning of the vcan VM (packages, Debian
# kernel, initramfs) into a cache that later runs reuse without any network.
#
# Cache layout ($TURBOT_VCAN_CACHE, default /var/cache/turbot-vcan):
#   kernel/<pkg>/vmlinuz          the kernel image of Debian package <pkg>
#   kernel/<pkg>/vmlinux          the same, decompressed (ELF, booted via PVH)
#   kernel/<pkg>/modules/*.ko     only the modules the VM loads (a few MB, not 400)
#   kernel/<pkg>/modules.list     their load order (dependencies first)
#   kernel/current                name of the package in use
#   initramfs-<hash>.cpio         busybox + init.sh + modules; <hash> covers all three

VV_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VV_CACHE="${TURBOT_VCAN_CACHE:-/var/cache/turbot-vcan}"

# Exit codes of the harness itself (CMD's own status passes through unchanged).
VV_EXIT_NO_STATUS=123  # VM booted but CMD's status never came back
VV_EXIT_TIMEOUT=124    # --timeout expired; the VM was killed
VV_EXIT_NO_BOOT=125    # setup failed, QEMU did not start, or the guest never booted

# Modules the guest needs beyond the built-in kernel. can-bcm: python-can's
# socketcan backend sends periodic frames through the broadcast manager.
# virtio_net: the NIC of run.sh --net (QEMU user networking), through which
# turbot-canbridge joins vcan0 to a sim bus server on the host.
VV_MODULES=(virtio_pci 9pnet_virtio 9p can can-raw can-bcm can-isotp vcan virtio_net)
VV_HOST_PACKAGES=(qemu-system-x86 busybox-static can-utils iproute2)

vv_log() { echo "vcan_vm: $*" >&2; }
vv_die() {
  local code=$1
  shift
  echo "vcan_vm: ERROR: $*" >&2
  exit "$code"
}

vv_apt_updated=0
vv_apt_update_once() {
  [[ $vv_apt_updated == 1 ]] && return 0
  vv_log "apt-get update"
  apt-get update -qq >&2 || vv_die "$VV_EXIT_NO_BOOT" "apt-get update failed"
  vv_apt_updated=1
}

# A busybox that needs shared libraries cannot run from the initramfs.
vv_busybox_is_static() {
  [[ -x /bin/busybox ]] && ! ldd /bin/busybox >/dev/null 2>&1
}

vv_ensure_packages() {
  local missing=()
  command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
  vv_busybox_is_static || missing+=(busybox-static)
  command -v cansend >/dev/null && command -v candump >/dev/null || missing+=(can-utils)
  command -v ip >/dev/null || missing+=(iproute2)
  [[ ${#missing[@]} == 0 ]] && return 0
  [[ $EUID == 0 ]] || vv_die "$VV_EXIT_NO_BOOT" "missing packages ${missing[*]}; run as root" \
    "or: apt-get install -y --no-install-recommends ${VV_HOST_PACKAGES[*]}"
  vv_apt_update_once
  vv_log "installing ${missing[*]}"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    -o DPkg::Lock::Timeout=300 "${missing[@]}" >&2 ||
    vv_die "$VV_EXIT_NO_BOOT" "apt-get install ${missing[*]} failed"
}

# The package linux-image-amd64 depends on names the current kernel package.
vv_kernel_package_name() {
  apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends:/ {print $2; exit}'
}

# Order $@ (module names) so that every module follows its dependencies, adding
# the dependencies that the list does not name. Dependencies come from each
# .ko's modinfo "depends=" string (no modinfo/depmod needed on the host).
vv_module_closure() {
  local tree=$1
  shift
  local -A path_of=() done_=()
  local f name
  while IFS= read -r f; do
    name=$(basename "$f" .ko)
    path_of[$name]=$f
    path_of[${name//-/_}]=$f
  done < <(find "$tree" -name '*.ko')
  vv_visit() {
    local m=$1 ko deps d
    m=${m//-/_}
    [[ -n ${done_[$m]:-} ]] && return 0
    if grep -qx "kernel/.*/${m}.ko\|kernel/.*/${m//_/-}.ko" "$tree/../modules.builtin" 2>/dev/null; then
      done_[$m]=builtin
      return 0
    fi
    ko=${path_of[$m]:-}
    [[ -n $ko ]] || vv_die "$VV_EXIT_NO_BOOT" "kernel module $m not found in $tree"
    done_[$m]=visiting
    deps=$(tr '\0' '\n' <"$ko" | sed -n 's/^depends=//p' | head -n1)
    for d in ${deps//,/ }; do vv_visit "$d"; done
    done_[$m]=1
    echo "$ko"
  }
  for name in "$@"; do vv_visit "$name"; done
}

# Debian's bzImage carries an XZ-compressed vmlinux; inflating it takes the
# guest about 4 s under TCG, half the boot. QEMU boots the ELF vmlinux directly
# through its PVH entry note, so decompress it once here (about 1 s).
vv_extract_vmlinux() {
  local dir=$1
  command -v python3 >/dev/null || return 1
  python3 - "$dir/vmlinuz" "$dir/vmlinux.tmp" <<'PY' || return 1
import lzma, sys
image = open(sys.argv[1], "rb").read()
start = image.find(b"\xfd7zXZ\x00")
if start < 0:
    sys.exit("no XZ payload in " + sys.argv[1])
elf = lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(image[start:])
if elf[:4] != b"\x7fELF":
    sys.exit("XZ payload of " + sys.argv[1] + " is not an ELF vmlinux")
open(sys.argv[2], "wb").write(elf)
PY
  mv "$dir/vmlinux.tmp" "$dir/vmlinux"
}

# Sets VV_KERNEL_IMAGE: the fast-booting vmlinux, or the bzImage if that
# cannot be made (slower boot, same behaviour).
vv_pick_image() {
  [[ -f $VV_KERNEL_DIR/vmlinux ]] || vv_extract_vmlinux "$VV_KERNEL_DIR" ||
    vv_log "warning: cannot decompress vmlinux; booting the bzImage (about 4 s slower)"
  if [[ -f $VV_KERNEL_DIR/vmlinux ]]; then
    VV_KERNEL_IMAGE=$VV_KERNEL_DIR/vmlinux
  else
    VV_KERNEL_IMAGE=$VV_KERNEL_DIR/vmlinuz
  fi
}

# Populates $VV_CACHE/kernel/<pkg> from the Debian package (once).
vv_ensure_kernel() {
  local pkg=""
  [[ -f $VV_CACHE/kernel/current ]] && pkg=$(<"$VV_CACHE/kernel/current")
  # A cache made for another module list (an older lib.sh) is fetched again.
  if [[ -n $pkg && -f $VV_CACHE/kernel/$pkg/vmlinuz && -f $VV_CACHE/kernel/$pkg/modules.list &&
    $(cat "$VV_CACHE/kernel/$pkg/modules.want" 2>/dev/null) == "${VV_MODULES[*]}" ]]; then
    VV_KERNEL_DIR=$VV_CACHE/kernel/$pkg
    vv_pick_image
    return 0
  fi
  pkg=$(vv_kernel_package_name)
  if [[ -z $pkg ]]; then
    vv_apt_update_once
    pkg=$(vv_kernel_package_name)
  fi
  [[ -n $pkg ]] || vv_die "$VV_EXIT_NO_BOOT" "apt-cache cannot resolve linux-image-amd64"
  local work
  work=$(mktemp -d "$VV_CACHE/.kernel.XXXXXX")
  vv_log "downloading $pkg"
  # _apt cannot write this root-only directory: apt warns and downloads as root.
  (cd "$work" && apt-get download -q "$pkg" >&2 2>"$work/download.log") ||
    { cat "$work/download.log" >&2; vv_die "$VV_EXIT_NO_BOOT" "apt-get download $pkg failed"; }
  dpkg-deb -x "$work"/*.deb "$work/x" || vv_die "$VV_EXIT_NO_BOOT" "cannot unpack $pkg"
  local kver moddir out
  kver=$(ls "$work/x/lib/modules")
  moddir=$work/x/lib/modules/$kver
  out=$work/out
  mkdir -p "$out/modules"
  cp "$work/x/boot/vmlinuz-$kver" "$out/vmlinuz"
  echo "$kver" >"$out/kver"
  local ko kos
  kos=$(vv_module_closure "$moddir/kernel" "${VV_MODULES[@]}") || exit $?
  : >"$out/modules.list"
  for ko in $kos; do
    [[ $ko == *.ko ]] || vv_die "$VV_EXIT_NO_BOOT" "compressed module $ko is not supported"
    cp "$ko" "$out/modules/"
    basename "$ko" >>"$out/modules.list"
  done
  echo "${VV_MODULES[*]}" >"$out/modules.want"
  mkdir -p "$VV_CACHE/kernel"
  rm -rf "${VV_CACHE:?}/kernel/$pkg"
  mv "$out" "$VV_CACHE/kernel/$pkg"
  echo "$pkg" >"$VV_CACHE/kernel/current"
  rm -rf "$work"
  VV_KERNEL_DIR=$VV_CACHE/kernel/$pkg
  vv_pick_image
  vv_log "kernel $kver cached in $VV_KERNEL_DIR ($(wc -l <"$VV_KERNEL_DIR/modules.list") modules)"
}

# Builds (or reuses) the initramfs for the current kernel and init.sh.
vv_ensure_initramfs() {
  local hash
  hash=$( (cat "$VV_DIR/init.sh" /bin/busybox "$VV_KERNEL_DIR/modules.list" "$VV_KERNEL_DIR/kver") |
    sha256sum | cut -c1-16)
  VV_INITRAMFS=$VV_CACHE/initramfs-$hash.cpio
  [[ -f $VV_INITRAMFS ]] && return 0
  local stage
  stage=$(mktemp -d "$VV_CACHE/.initramfs.XXXXXX")
  mkdir -p "$stage/bin" "$stage/modules"
  cp /bin/busybox "$stage/bin/busybox"
  cp "$VV_DIR/init.sh" "$stage/init"
  chmod 755 "$stage/init"
  cp "$VV_KERNEL_DIR"/modules/*.ko "$stage/modules/"
  cp "$VV_KERNEL_DIR/modules.list" "$stage/modules.list"
  # Uncompressed: the guest unpacks it faster than it would inflate it under TCG.
  (cd "$stage" && find . -mindepth 1 | /bin/busybox cpio -o -H newc >"$VV_INITRAMFS.tmp" 2>/dev/null) ||
    vv_die "$VV_EXIT_NO_BOOT" "cannot build the initramfs"
  mv "$VV_INITRAMFS.tmp" "$VV_INITRAMFS"
  rm -rf "$stage"
  # Older builds (from an older init.sh); a VM already booted has read its copy.
  find "$VV_CACHE" -maxdepth 1 -name 'initramfs-*.cpio' ! -name "${VV_INITRAMFS##*/}" -delete
  vv_log "initramfs $VV_INITRAMFS built"
}

# Everything a VM run needs; serialised so concurrent first runs do not race.
vv_provision() {
  mkdir -p "$VV_CACHE" 2>/dev/null || vv_die "$VV_EXIT_NO_BOOT" "cannot create cache $VV_CACHE"
  exec {vv_lock_fd}>"$VV_CACHE/.lock"
  flock "$vv_lock_fd"
  vv_ensure_packages
  vv_ensure_kernel
  vv_ensure_initramfs
  flock -u "$vv_lock_fd"
  exec {vv_lock_fd}>&-
}
