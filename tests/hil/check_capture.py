#!/usr/bin/python3
"""Host side of the vcan HIL test: checks what the VM printed on its serial console.

- Sections (runtime output, the driver's vcan tests, the candump -L capture) are complete:
  line counts and SHA-256 as the guest computed them.
- Two drives of the same plan: after it the planner stalls with an aging plan (`stale`: the
  gate must stop on the plan's age, 200 ms) and then silently (`silent`: on the lost
  heartbeat, 150 ms). Each: the runtime exited 0, sent without failure and stopped for that
  reason; in the first it reported receiving the injected status frame. The driver's vcan
  tests passed (none skipped).
- Every frame of the capture, read with python-can and decoded with canmatrix from the DBC:
  E2E CRC-8 recomputed here (poly 0x1D, init 0, xorout 0, data id low byte, high byte, then
  payload bytes 1..7), counters +1 modulo 15 per message, values within the DBC ranges.
- Send rate: the command frames at ~50 Hz, the status frame at ~10 Hz.
- The drive: Standby -> Engaged -> ControlledStop and nothing else; while engaged the curve
  asks for left steer and throttle; after the plan stopped, a controlled stop: throttle 0,
  steering held at its last engaged value, brake ramping at <= 1.0/s to 0.4 and held, the
  stop starting 200 ms (the gate's plan age limit) after the last plan, give or take a tick.
  The plan's end, a runtime log line on the monotonic clock, is placed on the capture's wall
  clock through the runtime's line that logs both clocks at once.

usage: check_capture.py CONSOLE_LOG DBC [--vm-seconds S]
"""
import argparse
import hashlib
import io
import re
import statistics
import sys
import tempfile
import warnings

warnings.filterwarnings("ignore")  # canmatrix 0.9.5 prints SyntaxWarnings on import

try:
    import can
    import canmatrix
    import canmatrix.formats
except ImportError as e:  # never pass silently: the test must fail without its decoder
    print(f"FAIL: {e} (Debian packages python3-can and python3-canmatrix; tools/setup.sh installs them)")
    sys.exit(1)

LONG, STEER, STATUS = 0x120, 0x121, 0x320
RATE_HZ = 50.0
STOP_BRAKE = 0.4
STOP_BRAKE_PER_FRAME = 1.0 / RATE_HZ
# Per drive: the gate's intervention, its limit (the stop follows by up to a tick), the
# status flag it sets, and whether the status frame was injected.
DRIVES = {
    "stale": {"reason": "plan_stale", "limit_s": 0.2, "flag": "Status_PlanStale", "injected": True},
    "silent": {"reason": "heartbeat_lost", "limit_s": 0.15, "flag": "Status_HeartbeatLost", "injected": False},
}
INJECTED = {"Status_Counter": 9, "Status_Mode": 2, "Status_V2xDegraded": 1, "Status_CycleCounter": 4242,
            "Status_DeadlineMisses": 7}
INJECTED_LOG = "S2D_RuntimeStatus received: counter=9 mode=engaged-degraded flags=0x02 cycle=4242 deadline_misses=7"

failures = []


def check(ok, message):
    if not ok:
        failures.append(message)
    return ok


def crc8(data):
    c = 0
    for b in data:
        c ^= b
        for _ in range(8):
            c = ((c << 1) ^ 0x1D) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c


def sections(console):
    """NAME -> list of lines, each checked against the guest's count and SHA-256."""
    found = {}
    lines = console.replace("\r", "").split("\n")
    begin = re.compile(r"^=== S2D-HIL (\w+) BEGIN lines=(\d+) sha256=([0-9a-f]{64}) ===$")
    i = 0
    while i < len(lines):
        m = begin.match(lines[i])
        i += 1
        if not m:
            continue
        name, count, digest = m.group(1), int(m.group(2)), m.group(3)
        body = []
        while i < len(lines) and lines[i] != f"=== S2D-HIL {name} END ===":
            body.append(lines[i])
            i += 1
        text = "".join(line + "\n" for line in body)
        check(len(body) == count, f"section {name}: {len(body)} lines arrived, the guest wrote {count}")
        check(hashlib.sha256(text.encode()).hexdigest() == digest, f"section {name}: SHA-256 differs (damaged copy)")
        found[name] = body
    return found


def decode_capture(lines, db):
    """[(time, id, {signal: phys}, data)] for every frame; failures for each bad one."""
    with tempfile.NamedTemporaryFile("w", suffix=".log") as f:
        f.write("".join(line + "\n" for line in lines))
        f.flush()
        messages = list(can.LogReader(f.name))
    frames = []
    for n, msg in enumerate(messages):
        where = f"capture frame {n} (id 0x{msg.arbitration_id:03X})"
        frame = db.frame_by_id(canmatrix.ArbitrationId(msg.arbitration_id))
        if not check(frame is not None and not msg.is_extended_id, f"{where}: not in the DBC"):
            continue
        data = bytes(msg.data)
        if not check(len(data) == frame.size, f"{where}: length {len(data)}"):
            continue
        data_id = int(frame.attributes["S2D_E2E_DataID"])
        check(crc8([data_id & 0xFF, data_id >> 8] + list(data[1:])) == data[0], f"{where}: CRC mismatch")
        decoded = frame.decode(data)
        values = {name: float(sig.phys_value) for name, sig in decoded.items()}
        for name, value in values.items():
            sig = frame.signal_by_name(name)
            check(float(sig.min) <= value <= float(sig.max), f"{where}: {name} = {value} outside the DBC range")
        frames.append((msg.timestamp, msg.arbitration_id, values))
    return frames


def counter_key(frame_id):
    return {LONG: "LongCmd_Counter", STEER: "SteerCmd_Counter", STATUS: "Status_Counter"}[frame_id]


def check_counters(frames, frame_id):
    last = None
    for t, _, v in frames:
        counter = int(v[counter_key(frame_id)])
        check(counter <= 14, f"0x{frame_id:03X} at {t:.3f}: counter {counter} > 14")
        if last is not None:
            check(counter == (last + 1) % 15, f"0x{frame_id:03X} at {t:.3f}: counter {counter} after {last}")
        last = counter


def rate(frames):
    times = [t for t, _, _ in frames]
    gaps = [b - a for a, b in zip(times, times[1:])]
    return (len(times) - 1) / (times[-1] - times[0]), statistics.median(gaps), max(gaps), gaps


def check_rates(longs, steers, statuses):
    hz, median, worst, gaps = rate(longs)
    late = sum(1 for g in gaps if g > 1.5 / RATE_HZ)
    print(f"command rate: {hz:.2f} Hz over {longs[-1][0] - longs[0][0]:.2f} s, median interval "
          f"{median * 1e3:.2f} ms, max {worst * 1e3:.1f} ms, {late} of {len(gaps)} intervals > 30 ms")
    check(45.0 <= hz <= 51.0, f"command rate {hz:.2f} Hz, expected ~50 Hz")
    check(abs(median - 1.0 / RATE_HZ) <= 0.001, f"median command interval {median * 1e3:.2f} ms, expected 20 ms")
    check(late <= 0.05 * len(gaps), f"{late} command intervals > 30 ms (more than 5 %)")
    check(len(longs) == len(steers), f"{len(longs)} longitudinal and {len(steers)} steering frames")
    for (ta, _, a), (tb, _, b) in zip(longs, steers):
        # Both frames of a tick carry one counter; under TCG the guest may be descheduled
        # between the two writes, so time only bounds them to the same tick.
        check(a["LongCmd_Counter"] == b["SteerCmd_Counter"] and abs(ta - tb) < 1.0 / RATE_HZ,
              f"tick at {ta:.3f}: longitudinal and steering frames not paired")
    shz, _, _, _ = rate(statuses)
    print(f"status rate: {shz:.2f} Hz ({len(statuses)} frames)")
    check(9.0 <= shz <= 10.2, f"status rate {shz:.2f} Hz, expected ~10 Hz")


def phases(longs, steers):
    """Index ranges of the mode sequence, which must be Standby* Engaged+ ControlledStop+."""
    modes = [int(v["LongCmd_Mode"]) for _, _, v in longs]
    runs = []
    for m in modes:
        if not runs or runs[-1][0] != m:
            runs.append([m, 0])
        runs[-1][1] += 1
    names = [{0: "standby", 1: "engaged", 2: "stop"}[m] for m, _ in runs]
    print("modes: " + " -> ".join(f"{n} x{c}" for n, (_, c) in zip(names, runs)))
    order = [m for m, _ in runs]
    check(order in ([1, 2], [0, 1, 2]), f"mode sequence {names}, expected standby -> engaged -> stop")
    first_engaged = modes.index(1) if 1 in modes else None
    first_stop = modes.index(2) if 2 in modes else None
    for (_, _, a), (_, _, b) in zip(longs, steers):
        check(a["LongCmd_Mode"] == b["SteerCmd_Mode"], "longitudinal and steering modes differ in one tick")
    return first_engaged, first_stop


def check_engaged(longs, steers, first_engaged, first_stop):
    engaged = range(first_engaged, first_stop)
    throttle = max(longs[i][2]["LongCmd_Throttle"] for i in engaged)
    steer = steers[first_stop - 1][2]["SteerCmd_Steer"]
    print(f"engaged: {len(engaged)} ticks, {longs[first_stop][0] - longs[first_engaged][0]:.2f} s, "
          f"max throttle {throttle:.3f}, last steer {steer:+.4f}")
    check(0.05 < throttle <= 0.75, f"engaged: max throttle {throttle}, expected in (0.05, 0.75]")
    check(steer > 0.01, f"engaged: last steer {steer}, expected left (> 0) on the left curve")
    check(all(longs[i][2]["LongCmd_Brake"] == 0 for i in engaged), "engaged: brake applied while below plan speed")


def check_stop(longs, steers, first_stop, plan_end, limit_s):
    stop = range(first_stop, len(longs))
    held = steers[first_stop - 1][2]["SteerCmd_Steer"]
    brakes = [longs[i][2]["LongCmd_Brake"] for i in stop]
    t_stop = longs[first_stop][0]
    print(f"controlled stop: {len(brakes)} ticks ({longs[-1][0] - t_stop:.2f} s), steer held at {held:+.4f}, "
          f"brake {brakes[0]:.3f} -> {brakes[-1]:.3f}")
    check(all(longs[i][2]["LongCmd_Throttle"] == 0 for i in stop), "stop: throttle not cut")
    check(all(abs(steers[i][2]["SteerCmd_Steer"] - held) < 1e-4 for i in stop), "stop: steering not held")
    check(all(b2 >= b1 and b2 - b1 <= STOP_BRAKE_PER_FRAME + 1e-4 for b1, b2 in zip(brakes, brakes[1:])),
          "stop: brake does not ramp up at <= 1.0/s")
    check(abs(brakes[-1] - STOP_BRAKE) < 1e-4, f"stop: brake ends at {brakes[-1]}, expected the plateau {STOP_BRAKE}")
    check(longs[-1][0] - t_stop >= 1.0, "stop: the stop profile was sent for less than 1 s")
    if plan_end is not None:
        delay = t_stop - plan_end
        print(f"plan ended at {plan_end:.3f} (capture clock); stop began {delay * 1e3:.0f} ms later")
        check(limit_s - 0.03 <= delay <= limit_s + 0.08,
              f"stop began {delay * 1e3:.0f} ms after the plan ended, expected ~{limit_s * 1e3:.0f} ms")


def plan_end_time(runtime, offset):
    for line in runtime:
        m = re.match(r"^\s*([0-9.]+) I \[plan\] plan script ended", line)
        if m and offset is not None:
            return float(m.group(1)) + offset
    check(False, "the runtime did not log the end of the plan script")
    return None


def check_runtime(runtime, spec, result):
    text = "\n".join(runtime)
    check("runtime_rc=0" in result, f"s2d-runtime failed in the VM: {result}")
    if spec["injected"]:
        check(INJECTED_LOG in text, "the runtime did not report the injected status frame")
        rx = r"can rx: 1 frames: 1 S2D_RuntimeStatus, 0 commands, 0 undecodable, 0 other"
    else:
        rx = r"can rx: 0 frames: "
    check(re.search(rx, text) is not None, f"the runtime's receive counts are not /{rx}/")
    check(re.search(r"can tx: \d+ frames sent, 0 queue full, 0 unavailable, 0 rejected, 0 i/o errors", text)
          is not None, "the runtime reported transmit failures")
    check("gate: controlled-stop" in text and f"{spec['reason']}=1" in text,
          f"the gate did not stop on {spec['reason']}")


def stamp_offset(runtime):
    """Capture (wall clock) time minus the runtime's monotonic time, from its clocks line."""
    for line in runtime:
        m = re.search(r"clocks: monotonic ([0-9.]+) s is wall clock ([0-9.]+) s", line)
        if m:
            return float(m.group(2)) - float(m.group(1))
    check(False, "the runtime did not log its clocks")
    return None


def check_drive(name, runtime, capture, db, result):
    spec = DRIVES[name]
    print(f"-- drive '{name}': after the plan, {spec['reason']} expected")
    check_runtime(runtime, spec, result)
    frames = decode_capture(capture, db)
    injected = [f for f in frames if f[1] == STATUS and all(f[2].get(k) == v for k, v in INJECTED.items())]
    want = 1 if spec["injected"] else 0
    check(len(injected) == want, f"{len(injected)} injected status frames in the capture, expected {want}")
    statuses = [f for f in frames if f[1] == STATUS and f not in injected]
    longs = [f for f in frames if f[1] == LONG]
    steers = [f for f in frames if f[1] == STEER]
    print(f"capture: {len(frames)} frames ({len(longs)} 0x120, {len(steers)} 0x121, {len(statuses)} 0x320 "
          f"from the runtime, {len(injected)} injected)")
    if len(longs) < 100 or len(statuses) < 10:
        failures.append(f"{name}: too few frames in the capture to judge")
        return
    for frame_id, group in ((LONG, longs), (STEER, steers), (STATUS, statuses)):
        check_counters(group, frame_id)
    check_rates(longs, steers, statuses)
    first_engaged, first_stop = phases(longs, steers)
    if first_engaged is None or first_stop is None:
        return
    check_engaged(longs, steers, first_engaged, first_stop)
    offset = stamp_offset(runtime)
    check_stop(longs, steers, first_stop, plan_end_time(runtime, offset) if offset is not None else None,
               spec["limit_s"])
    stop_status = [v for t, _, v in statuses if t > longs[first_stop][0] + 0.1]
    check(stop_status and all(v["Status_Mode"] == 3 and v[spec["flag"]] == 1 for v in stop_status),
          f"{name}: status frames after the stop do not say controlled-stop with {spec['flag']}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("console")
    parser.add_argument("dbc")
    parser.add_argument("--vm-seconds", type=float)
    args = parser.parse_args()
    console = open(args.console, errors="replace").read().replace("\r", "")
    if "S2D-HIL FAIL" in console or "S2D-HIL DONE" not in console:
        tail = "\n".join(console.split("\n")[-15:])
        print(f"FAIL: the VM did not complete the drives:\n{tail}")
        return 1
    found = sections(console)
    for name in [f"{kind}_{drive}" for drive in DRIVES for kind in ("RUNTIME", "CAPTURE")] + ["VCAN_TESTS"]:
        if name not in found:
            print(f"FAIL: no {name} section on the console")
            return 1
    booted = float(re.search(r"S2D-HIL BOOTED uptime=([0-9.]+)", console).group(1))
    done = float(re.search(r"S2D-HIL DONE uptime=([0-9.]+)", console).group(1))
    vm = f", VM wall time {args.vm_seconds:.1f} s on the host" if args.vm_seconds else ""
    print(f"guest: /init at {booted:.2f} s of uptime, done at {done:.2f} s{vm}")
    db = canmatrix.formats.loadp_flat(args.dbc)
    for name in DRIVES:
        result = re.search(rf"S2D-HIL RESULT {name} .*", console)
        check_drive(name, found[f"RUNTIME_{name}"], found[f"CAPTURE_{name}"], db, result.group(0) if result else "")
    vcan_tests = found["VCAN_TESTS"]
    check("vcan_tests_rc=0" in console and any("[  PASSED  ] 4 tests." in line for line in vcan_tests)
          and not any("SKIPPED" in line for line in vcan_tests), "the driver's vcan tests did not all pass in the VM")
    for f in failures[:40]:
        print("FAIL:", f)
    print(f"hil: {len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
