#!/usr/bin/env python3
"""Check that api/hand.dbc and handd's protocol code decode frames alike.

Reads JSON lines `{"id": <int>, "data": "<hex>", "decoded": {<signal>:
<value>}}` (as printed by `cargo run -q --example dbc_frames`), decodes each
frame's bytes with cantools from the DBC (raw enum numbers, no choice
names), and checks that both sides name the same signals and that every
value agrees within 1e-9 relative. Also prints the worst-case periodic bus
load computed from the DBC's cycle times and frame lengths.

Usage: cargo run -q --example dbc_frames | python scripts/dbc_check.py -
       python scripts/dbc_check.py FRAMES_JSONL [--dbc api/hand.dbc]
Exits 1 on any disagreement.
"""

import argparse
import json
import os
import sys

import cantools

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REL_TOL = 1e-9


def agree(a, b):
    a, b = float(a), float(b)
    return a == b or abs(a - b) <= REL_TOL * max(abs(a), abs(b))


def check_frame(db, frame):
    """The problems of one frame (empty when the DBC agrees) and its signal count."""
    fid, data = frame["id"], bytes.fromhex(frame["data"])
    try:
        msg = db.get_message_by_frame_id(fid)
    except KeyError:
        return [f"id {fid:#05x}: not in the DBC"], 0
    if len(data) != msg.length:
        return [f"{msg.name}: {len(data)} bytes, the DBC says {msg.length}"], 0
    dbc = msg.decode(data, decode_choices=False, scaling=True)
    ours = frame["decoded"]
    problems = []
    if set(dbc) != set(ours):
        problems.append(
            f"{msg.name} {frame['data']}: signals differ: only in DBC "
            f"{sorted(set(dbc) - set(ours))}, only in handd {sorted(set(ours) - set(dbc))}"
        )
    for name in sorted(set(dbc) & set(ours)):
        if not agree(dbc[name], ours[name]):
            problems.append(
                f"{msg.name} {frame['data']}: {name}: DBC {dbc[name]!r}, handd {ours[name]!r}"
            )
    return problems, len(set(dbc) & set(ours))


def frame_bits_worst_case(dlc):
    payload = 8 * dlc
    return 44 + payload + (34 + payload - 1) // 4 + 3


def bus_load(db):
    """Worst-case load of the cyclic messages, fraction of the DBC's baud rate."""
    baud = db.dbc.attributes["Baudrate"].value
    bits = sum(
        frame_bits_worst_case(m.length) * 1000.0 / m.cycle_time
        for m in db.messages
        if m.cycle_time
    )
    return bits / baud


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("frames", help="JSON lines file, or - for stdin")
    ap.add_argument("--dbc", default=os.path.join(ROOT, "api", "hand.dbc"))
    args = ap.parse_args()
    db = cantools.database.load_file(args.dbc, strict=True)
    src = sys.stdin if args.frames == "-" else open(args.frames, encoding="utf-8")
    frames = signals = 0
    problems = []
    with src:
        for line in src:
            if not line.strip():
                continue
            p, n = check_frame(db, json.loads(line))
            problems.extend(p)
            frames += 1
            signals += n
    for p in problems[:20]:
        print(f"dbc check: MISMATCH {p}", file=sys.stderr)
    if len(problems) > 20:
        print(f"dbc check: ... and {len(problems) - 20} more", file=sys.stderr)
    print(f"dbc check: worst-case periodic bus load from the DBC {bus_load(db):.4f}")
    if problems or frames == 0:
        print(f"dbc check: {frames} frames, {len(problems)} mismatches")
        return 1
    print(f"dbc check: {frames} frames, {signals} signals agreed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
