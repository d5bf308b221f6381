#!/usr/bin/python3
"""Independent decoder check: frames that the C++ codec wrote into a candump log are read
back with python-can's candump reader and decoded with canmatrix from the project's DBC,
and every signal is compared with the value the C++ side meant to send. The E2E CRC-8 and
the counters are recomputed here from the DBC's own definition (poly 0x1D, init 0, xorout
0, data id attribute low byte first, then payload bytes 1..7), independently of the C++.

usage: canmatrix_decode.py DBC CANDUMP_LOG EXPECTED_JSONL
EXPECTED_JSONL: one JSON object per frame, in log order: {"id": 288, "signals": {...}}
"""
import json
import sys
import warnings

warnings.filterwarnings("ignore")  # canmatrix 0.9.5 prints SyntaxWarnings on import

try:
    import can
    import canmatrix
    import canmatrix.formats
except ImportError as e:  # never pass silently: the test must fail without its decoder
    print(f"FAIL: {e} (Debian packages python3-can and python3-canmatrix; tools/setup.sh installs them)")
    sys.exit(1)


def crc8(data):
    c = 0
    for b in data:
        c ^= b
        for _ in range(8):
            c = ((c << 1) ^ 0x1D) & 0xFF if c & 0x80 else (c << 1) & 0xFF
    return c


def main():
    dbc_path, log_path, expected_path = sys.argv[1:4]
    db = canmatrix.formats.loadp_flat(dbc_path)
    expected = [json.loads(line) for line in open(expected_path) if line.strip()]
    messages = list(can.LogReader(log_path))
    failures = []
    if len(messages) != len(expected):
        print(f"FAIL: {len(messages)} frames in the log, {len(expected)} expected")
        return 1
    last_counter = {}
    for n, (msg, want) in enumerate(zip(messages, expected)):
        where = f"frame {n} id 0x{msg.arbitration_id:03X}"
        if msg.arbitration_id != want["id"] or msg.is_extended_id:
            failures.append(f"{where}: id/format differs from expected 0x{want['id']:03X}")
            continue
        frame = db.frame_by_id(canmatrix.ArbitrationId(msg.arbitration_id))
        if frame is None:
            failures.append(f"{where}: not in the DBC")
            continue
        data = bytes(msg.data)
        if len(data) != frame.size:
            failures.append(f"{where}: length {len(data)}, DBC says {frame.size}")
            continue
        data_id = int(frame.attributes["S2D_E2E_DataID"])
        crc = crc8([data_id & 0xFF, data_id >> 8] + list(data[1:]))
        if crc != data[0]:
            failures.append(f"{where}: CRC 0x{data[0]:02X}, recomputed 0x{crc:02X}")
        decoded = frame.decode(data)
        prefix = frame.signals[0].name.split("_")[0]
        counter = int(decoded[prefix + "_Counter"].raw_value)
        if counter > 14:
            failures.append(f"{where}: counter {counter} > 14")
        if msg.arbitration_id in last_counter and counter != (last_counter[msg.arbitration_id] + 1) % 15:
            failures.append(f"{where}: counter {counter} after {last_counter[msg.arbitration_id]}")
        last_counter[msg.arbitration_id] = counter
        for name, value in want["signals"].items():
            if name not in decoded:
                failures.append(f"{where}: signal {name} not decoded by canmatrix")
                continue
            sig = frame.signal_by_name(name)
            got = float(decoded[name].phys_value)
            # Half a quantisation step: the codec rounds to the nearest step.
            if abs(got - value) > float(sig.factor) / 2 + 1e-9:
                failures.append(f"{where}: {name} = {got}, expected {value}")
            if got < float(sig.min) or got > float(sig.max):
                failures.append(f"{where}: {name} = {got} outside the DBC range")
    for f in failures[:30]:
        print("FAIL:", f)
    print(f"canmatrix decoded {len(messages)} frames, {len(failures)} mismatches")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
