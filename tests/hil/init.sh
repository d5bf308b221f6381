#!/bin/busybox sh
# /init of the HIL VM (tests/hil/run_hil.sh builds the initramfs around it). Loads the CAN
# modules, creates vcan0, records it with candump -L while s2d-runtime drives the scripted
# plan and a status frame is injected from outside with cansend, runs the SocketCAN driver's
# vcan tests, then prints everything to the serial console between markers (with line
# counts and SHA-256 sums, so the host can tell a complete copy from a damaged one) and
# powers off. Any failure prints S2D-HIL FAIL and powers off: the host never waits on a
# hung guest beyond its timeout.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mkdir -p /tmp && mount -t tmpfs tmp /tmp
echo 1 >/proc/sys/kernel/printk

fail() {
  echo "S2D-HIL FAIL: $*"
  poweroff -f
}
echo "S2D-HIL BOOTED uptime=$(cut -d' ' -f1 /proc/uptime)"

# Dependency order: vcan needs can-dev, can-raw needs can.
for module in can-dev vcan can can-raw; do
  insmod "/lib/modules/$module.ko" || fail "insmod $module"
done
ip link add dev vcan0 type vcan || fail "ip link add vcan0 type vcan"
ip link set up vcan0 || fail "ip link set up vcan0"

candump -L vcan0 >/tmp/capture.log 2>/tmp/candump.err &
candump_pid=$!
sleep 0.3
# The injected status frame: counter 9, mode engaged-degraded, V2xDegraded, cycle 4242,
# 7 deadline misses, E2E CRC-8 0xEA (check_capture.py recomputes and requires all of it).
(sleep 1.5 && cansend vcan0 320#EA29029210070000) &
inject_pid=$!
start=$(cut -d' ' -f1 /proc/uptime)
s2d-runtime --config /etc/s2d/runtime.yaml --can vcan0 --plan-file /etc/s2d/drive.plan \
  --after-plan-cycles 20 >/tmp/runtime.log 2>&1
runtime_rc=$?
end=$(cut -d' ' -f1 /proc/uptime)
wait "$inject_pid"
sleep 0.2
kill -INT "$candump_pid"
wait "$candump_pid"

vcan_rc=0
can_vcan_tests >/tmp/vcan_tests.log 2>&1 || vcan_rc=$?

section() {  # section NAME FILE
  echo "=== S2D-HIL $1 BEGIN lines=$(wc -l <"$2") sha256=$(sha256sum "$2" | cut -d' ' -f1) ==="
  cat "$2"
  echo "=== S2D-HIL $1 END ==="
}
echo "S2D-HIL RESULT runtime_rc=$runtime_rc vcan_tests_rc=$vcan_rc drive_start=$start drive_end=$end"
section RUNTIME /tmp/runtime.log
section VCAN_TESTS /tmp/vcan_tests.log
section CAPTURE /tmp/capture.log
echo "S2D-HIL DONE uptime=$(cut -d' ' -f1 /proc/uptime)"
poweroff -f
