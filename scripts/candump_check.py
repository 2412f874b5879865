#!/usr/bin/env python3
"""Checks a candump recording of handd with python-can's candump-log reader
(an implementation independent of the daemon's): every line reads, and the
SENSORS frames (ids 0x100 + finger, api/hand.dbc) and SYNC frames (0x080)
come at about RATE per second per finger over SECONDS.

Usage: candump_check.py FILE --seconds S [--fingers 4] [--rate 1000]
       [--tolerance 0.05]
"""

import argparse
import sys
from collections import Counter

import can


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--fingers", type=int, default=4)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--tolerance", type=float, default=0.05)
    a = ap.parse_args()
    with open(a.file) as f:
        lines = sum(1 for line in f if line.strip())
    msgs = list(can.CanutilsLogReader(a.file))
    ids = Counter(m.arbitration_id for m in msgs)
    span = msgs[-1].timestamp - msgs[0].timestamp if msgs else 0.0
    sensors = [ids.get(0x100 + i, 0) for i in range(a.fingers)]
    print(f"{a.file}: {len(msgs)} frames in {span:.3f} s; SENSORS {sensors} "
          f"(total {sum(sensors)}), SYNC {ids.get(0x080, 0)}")
    problems = []
    if len(msgs) != lines:
        problems.append(f"{lines} lines but {len(msgs)} frames read")
    want = a.rate * a.seconds
    for i, n in enumerate(sensors + [ids.get(0x080, 0)]):
        name = f"SENSORS finger {i}" if i < a.fingers else "SYNC"
        if abs(n - want) > want * a.tolerance:
            problems.append(f"{name}: {n} frames, want ≈ {want:.0f}")
    for p in problems:
        print("FAIL:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
