#!/usr/bin/env bash
# The daemon and its simulated hand with every core of the machine busy: one
# busy loop per core (at the same priority as any other user's program)
# beside the daemon for SECONDS, with the hand enabled (so that a lapsed host
# heartbeat would fault it). Passes when, over the loaded period, the bus
# had no silent event, no finger a stale event or a missed sample, and the
# hand stayed enabled (no heartbeat lapse). Prints the figures either way.
# Usage: scripts/saturation.sh [SECONDS]   (default 60; at most 3600)
#   HANDD_BIN  the daemon to run (default: a debug build, built if missing)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
seconds=${1:-60}
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ] || [ "$seconds" -gt 3600 ]; then
    echo "saturation.sh: SECONDS must be a whole number from 1 to 3600, got '$seconds'" >&2
    exit 2
fi
. scripts/handd-daemon.sh

loops=()
stop_all() {
    for p in "${loops[@]}"; do kill "$p" 2>/dev/null || true; done
    for p in "${loops[@]}"; do wait "$p" 2>/dev/null || true; done
    stop_handd
}

start_handd
trap stop_all EXIT

hand() { curl -sf "$handd_url/v1/hand"; }
# The figures that must not move: bus silent events, per finger stale events
# and gaps, and whether the hand is enabled.
figures() {
    hand | python3 -c '
import json, sys
h = json.load(sys.stdin)
print(json.dumps({
    "silent_events": h["bus"]["silent_events"],
    "stale_events": [f["stale_events"] for f in h["fingers"]],
    "gaps": [f["gaps"] for f in h["fingers"]],
    "frames": [f["frames"] for f in h["fingers"]],
    "state": h["state"],
}))'
}

curl -sf -X POST "$handd_url/v1/hand/enable" >/dev/null
for _ in $(seq 1 50); do
    [ "$(hand | python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])')" = enabled ] && break
    sleep 0.1
done
sleep 1
before=$(figures)

cores=$(nproc)
echo "saturation: $cores busy loops beside the daemon for $seconds s"
for _ in $(seq 1 "$cores"); do
    ( while :; do :; done ) &
    loops+=("$!")
done
sleep "$seconds"
for p in "${loops[@]}"; do kill "$p" 2>/dev/null || true; done
for p in "${loops[@]}"; do wait "$p" 2>/dev/null || true; done
loops=()
after=$(figures)

python3 - "$before" "$after" "$seconds" <<'EOF'
import json, sys
b, a, seconds = json.loads(sys.argv[1]), json.loads(sys.argv[2]), float(sys.argv[3])
silent = a["silent_events"] - b["silent_events"]
stale = [x - y for x, y in zip(a["stale_events"], b["stale_events"])]
gaps = [x - y for x, y in zip(a["gaps"], b["gaps"])]
frames = [x - y for x, y in zip(a["frames"], b["frames"])]
print(f"saturation: over {seconds:.0f} s: frames per finger {frames} "
      f"({min(frames) / seconds:.0f}/s at the least), gaps {gaps}, stale events {stale}, "
      f"bus silent events {silent}, hand {b['state']} -> {a['state']}")
bad = []
if silent:
    bad.append(f"{silent} bus silent events")
if any(stale):
    bad.append(f"stale events {stale}")
if any(gaps):
    bad.append(f"gaps {gaps}")
if a["state"] != "enabled":
    bad.append(f"the hand is {a['state']} (a lapsed heartbeat faults it)")
if min(frames) < 0.99 * 1000 * seconds:
    bad.append(f"frames {frames}: fewer than 99 % of 1 kHz")
if bad:
    print("saturation: FAILED: " + "; ".join(bad))
    sys.exit(1)
print("saturation: OK")
EOF
