#!/usr/bin/env bash
# Measures `handd replay` against real time on a session of the simulated
# hand with four fingers streaming and finger 0 tracing the default scene's
# cylinder: calibrates finger 0's two joints (calibration jobs, 10 s each),
# records an MCAP session during a one-pass trace job, then replays it
# with --check (every recomputed estimate must equal the recorded one) and
# prints the session's span, the replay's wall time and their ratio.
# The daemon listens on a free loopback port and is stopped by its PID.
# Usage: scripts/replay_speed.sh   (HANDD_BIN: a handd binary to use; else
# a release build)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
if [ -n "${HANDD_BIN:-}" ]; then
    bin=$HANDD_BIN
else
    cargo build -q --locked --release --all-features --bin handd
    bin="${CARGO_TARGET_DIR:-target}/release/handd"
fi
data=$(mktemp -d)
out="$data/stdout"
"$bin" --listen 127.0.0.1:0 --data-dir "$data/handd" >"$out" 2>"$data/stderr" &
pid=$!
trap 'kill $pid 2>/dev/null || true; wait $pid 2>/dev/null || true; rm -rf "$data"' EXIT
url=
for _ in $(seq 1 100); do
    url=$(sed -n 's/^handd listening on //p' "$out")
    [ -n "$url" ] && break
    sleep 0.1
done
[ -n "$url" ] || { echo "replay_speed.sh: handd did not start"; cat "$data/stderr"; exit 1; }
field() { python3 -c "import json,sys; print(json.load(sys.stdin)$1)"; }
job() {
    local id status
    id=$(curl -fsS -X POST "$url/v1/jobs" -H 'Content-Type: application/json' -d "$1" | field '["id"]')
    for _ in $(seq 1 600); do
        status=$(curl -fsS "$url/v1/jobs/$id" | field '["status"]')
        case $status in succeeded) return 0 ;; failed|cancelled) echo "job $1: $status"; exit 1 ;; esac
        sleep 0.2
    done
    echo "replay_speed.sh: job $1 did not end"; exit 1
}
curl -fsS -X POST "$url/v1/hand/enable" >/dev/null
for joint in 0 1; do
    job "{\"kind\":\"calibration\",\"finger\":0,\"joint\":$joint,\"duration_s\":10,\"activate\":true}"
done
rec=$(curl -fsS -X POST "$url/v1/recordings" -H 'Content-Type: application/json' -d '{"kind":"mcap"}' | field '["id"]')
job '{"kind":"trace","finger":0,"passes":1,"target":{"kind":"cylinder","center":[0.30,0.0,0.10],"axis":[0,0,1],"radius":0.0635}}'
curl -fsS -X POST "$url/v1/recordings/$rec/stop" | python3 -c \
    "import json,sys; r=json.load(sys.stdin); print('session:', {k: r[k] for k in ('status','messages','bytes','lost')})"
curl -fsS -o "$data/session.mcap" "$url/v1/recordings/$rec/file"
kill $pid; wait $pid 2>/dev/null || true
# SESSION_OUT: keep a copy of the session.
[ -n "${SESSION_OUT:-}" ] && cp "$data/session.mcap" "$SESSION_OUT"
for run in 1 2 3; do
    "$bin" replay "$data/session.mcap" --out "$data/out.jsonl" --check --json 2>"$data/summary"
    python3 - "$data/summary" <<'PY'
import json, sys
s = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
print(f"replay: {s['events']} events, {s['estimates']} estimates ({s['identical']} identical, "
      f"{s['differing']} differ) of {s['span_s']:.2f} s in {s['elapsed_s']:.3f} s: "
      f"{s['span_s'] / s['elapsed_s']:.0f}x real time")
PY
done
