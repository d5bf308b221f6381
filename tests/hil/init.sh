#!/bin/busybox sh
# /init of the HIL VM (tests/hil/run_hil.sh builds the initramfs around it). Loads the CAN
# modules, creates vcan0, records it with candump -L while s2d-runtime drives the scripted
# plan twice (the planner then stalls with an aging plan, and then silently) and a status
# frame is injected from outside with cansend in the first drive, runs the SocketCAN driver's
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

# drive NAME PLAN_END [INJECT]: one scripted drive recorded by candump into /tmp/NAME.*;
# with INJECT, a status frame from "another node" 1.5 s in: counter 9, mode engaged-degraded,
# V2xDegraded, cycle 4242, 7 deadline misses, E2E CRC-8 0xEA (check_capture.py recomputes it).
drive() {
  candump -L vcan0 >"/tmp/$1.capture" 2>"/tmp/$1.candump" &
  candump_pid=$!
  sleep 0.3
  inject_pid=""
  if [ -n "${3:-}" ]; then
    (sleep 1.5 && cansend vcan0 320#EA29029210070000) &
    inject_pid=$!
  fi
  s2d-runtime --config /etc/s2d/runtime.yaml --can vcan0 --plan-file /etc/s2d/drive.plan \
    --plan-end "$2" --after-plan-cycles 20 >"/tmp/$1.runtime" 2>&1
  echo "S2D-HIL RESULT $1 runtime_rc=$?"
  [ -z "$inject_pid" ] || wait "$inject_pid"
  sleep 0.2
  kill -INT "$candump_pid"
  wait "$candump_pid"
}
drive stale stale inject
drive silent silent

vcan_rc=0
can_vcan_tests >/tmp/vcan_tests.log 2>&1 || vcan_rc=$?

section() {  # section NAME FILE
  echo "=== S2D-HIL $1 BEGIN lines=$(wc -l <"$2") sha256=$(sha256sum "$2" | cut -d' ' -f1) ==="
  cat "$2"
  echo "=== S2D-HIL $1 END ==="
}
echo "S2D-HIL RESULT vcan_tests_rc=$vcan_rc"
for name in stale silent; do
  section "RUNTIME_$name" "/tmp/$name.runtime"
  section "CAPTURE_$name" "/tmp/$name.capture"
done
section VCAN_TESTS /tmp/vcan_tests.log
echo "S2D-HIL DONE uptime=$(cut -d' ' -f1 /proc/uptime)"
poweroff -f
