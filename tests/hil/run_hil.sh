#!/usr/bin/env bash
# The vcan hardware-in-loop test: boots Debian's kernel (fetched by tools/setup.sh through
# tests/hil/fetch_kernel.sh) in qemu-system-x86_64 under TCG (no KVM needed), with an
# initramfs of busybox-static, can-utils' candump and cansend, the can-dev, vcan, can and
# can-raw modules, s2d-runtime and the driver's vcan tests with their shared libraries; the
# guest's /init is tests/hil/init.sh. The serial console comes back as console.log and
# check_capture.py decodes the candump capture in it with the DBC.
#   run_hil.sh S2D_RUNTIME CAN_VCAN_TESTS SOURCE_DIR WORK_DIR
set -euo pipefail

runtime_bin="$1"
vcan_tests_bin="$2"
src="$3"
work="$4"
cache="${S2D_HIL_CACHE:-$src/.cache/hil}"
boot_timeout_s="${S2D_HIL_TIMEOUT_S:-150}"
# Guest time from the instruction count (icount, 4 ns an instruction, idle time skipped):
# the guest's clock then does not see the host's load, so a busy CI machine cannot make the
# 50 Hz sender late in guest time, and the VM finishes faster than real time. Rates and
# delays are measured on the guest's clock. S2D_HIL_ICOUNT=off runs the guest on the host's
# real time instead (two vCPUs), where a loaded host shows as late ticks.
if [ "${S2D_HIL_ICOUNT:-on}" = "off" ]; then
  timing=(-smp 2)
else
  timing=(-smp 1 -icount shift=2,sleep=off)
fi

die() {
  echo "hil: $*" >&2
  exit 1
}

kdir="$cache/current"
vmlinuz=$(ls "$kdir"/boot/vmlinuz-* 2>/dev/null | head -1 || true)
[ -n "$vmlinuz" ] || die "no kernel in $kdir (tools/setup.sh fetches it: tests/hil/fetch_kernel.sh)"
for tool in qemu-system-x86_64 cpio candump cansend; do
  command -v "$tool" >/dev/null || die "$tool not found (tools/setup.sh installs qemu-system-x86, cpio, can-utils)"
done
busybox=/bin/busybox
# busybox-static's binary needs no libraries in the image (ldd refuses it).
[ -x "$busybox" ] && ! ldd "$busybox" >/dev/null 2>&1 || die "$busybox is missing or not static (busybox-static)"

# Copies a binary and the shared libraries ldd names (the loader included) into the image.
copy_with_libs() {
  local bin="$1" image="$2"
  cp -L "$bin" "$image/bin/"
  ldd "$bin" 2>/dev/null | grep -o '/[^ ]*' | while read -r lib; do
    mkdir -p "$image$(dirname "$lib")"
    cp -Ln "$lib" "$image$lib"
  done
}

# Finds a module under the kernel's tree, decompressing .ko.xz / .ko.zst if Debian ships them so.
copy_module() {
  local name="$1" image="$2" found
  found=$(find "$kdir/lib/modules" \( -name "$name.ko" -o -name "$name.ko.xz" -o -name "$name.ko.zst" \) | head -1)
  [ -n "$found" ] || die "module $name not in $kdir"
  case "$found" in
    *.xz) xz -dc "$found" >"$image/lib/modules/$name.ko" ;;
    *.zst) zstd -qdc "$found" >"$image/lib/modules/$name.ko" ;;
    *) cp "$found" "$image/lib/modules/$name.ko" ;;
  esac
}

build_initramfs() {
  local image="$work/image"
  rm -rf "$image"
  mkdir -p "$image"/{bin,dev,proc,sys,tmp,etc/s2d,lib/modules}
  cp "$busybox" "$image/bin/busybox"
  for bin in "$(command -v candump)" "$(command -v cansend)" "$runtime_bin" "$vcan_tests_bin"; do
    copy_with_libs "$bin" "$image"
  done
  for module in can-dev vcan can can-raw; do copy_module "$module" "$image"; done
  cp "$src/runtime/config/runtime.yaml" "$src/tests/hil/drive.plan" "$image/etc/s2d/"
  cp "$src/tests/hil/init.sh" "$image/init"
  chmod +x "$image/init"
  (cd "$image" && find . | cpio -o -H newc --quiet) >"$work/initramfs.cpio"
}

mkdir -p "$work"
t0=$(date +%s.%N)
build_initramfs
t1=$(date +%s.%N)
echo "hil: initramfs $(du -h "$work/initramfs.cpio" | cut -f1) built in $(awk "BEGIN{printf \"%.1f\", $t1-$t0}") s; booting $(basename "$vmlinuz")"
set +e
timeout "$boot_timeout_s" qemu-system-x86_64 -nographic -no-reboot -m 512 "${timing[@]}" -cpu max -accel tcg \
  -kernel "$vmlinuz" -initrd "$work/initramfs.cpio" -net none \
  -append "console=ttyS0 panic=-1 quiet loglevel=1" </dev/null >"$work/console.log" 2>"$work/qemu.err"
qemu_rc=$?
set -e
t2=$(date +%s.%N)
vm_s=$(awk "BEGIN{printf \"%.1f\", $t2-$t1}")
echo "hil: VM ran $vm_s s (qemu exit $qemu_rc, ${timing[*]}); console in $work/console.log"
[ "$qemu_rc" -ne 124 ] || die "the VM did not power off within $boot_timeout_s s: $(tail -5 "$work/console.log")"
[ "$qemu_rc" -eq 0 ] || die "qemu failed ($qemu_rc): $(cat "$work/qemu.err")"
/usr/bin/python3 "$src/tests/hil/check_capture.py" "$work/console.log" "$src/drivers/can/select2drive.dbc" --vm-seconds "$vm_s"
