#!/usr/bin/env bash
# A session end to end with the simulated hand, checked by independent
# readers: calibrates finger 0's two joints (calibration jobs), records an
# MCAP session over the API during a one-pass trace job of the default
# scene's cylinder, then
# - `handd replay --check`: every recomputed estimate equals the recorded one;
# - `handd export rosbag2`: the bag reads with rosbags and mcap-ros2-support
#   and its values equal the session's estimates (scripts/rosbag2_check.py).
# The daemon listens on a free loopback port and is stopped by its PID.
# Usage: scripts/session_check.sh [PYTHON]   (HANDD_BIN: a handd binary to
# use instead of building one; SESSION_OUT: keep a copy of the session)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
if [ -n "${HANDD_BIN:-}" ]; then
    bin=$HANDD_BIN
else
    cargo build -q --locked --all-features --bin handd
    bin="${CARGO_TARGET_DIR:-target}/debug/handd"
fi
data=$(mktemp -d)
out="$data/stdout"
: >"$out"   # before the daemon: the wait below reads it at once
"$bin" --listen 127.0.0.1:0 --data-dir "$data/handd" >"$out" 2>"$data/stderr" &
pid=$!
trap 'kill $pid 2>/dev/null || true; wait $pid 2>/dev/null || true; rm -rf "$data"' EXIT
url=
for _ in $(seq 1 100); do
    url=$(sed -n 's/^handd listening on //p' "$out")
    [ -n "$url" ] && break
    sleep 0.1
done
[ -n "$url" ] || { echo "session_check.sh: handd did not start"; cat "$data/stderr"; exit 1; }
field() { "$py" -c "import json,sys; print(json.load(sys.stdin)$1)"; }
job() {
    local id status
    id=$(curl -fsS -X POST "$url/v1/jobs" -H 'Content-Type: application/json' -d "$1" | field '["id"]')
    for _ in $(seq 1 900); do
        status=$(curl -fsS "$url/v1/jobs/$id" | field '["status"]')
        case $status in succeeded) return 0 ;; failed|cancelled) echo "session_check.sh: job $1: $status"; exit 1 ;; esac
        sleep 0.2
    done
    echo "session_check.sh: job $1 did not end"; exit 1
}
curl -fsS -X POST "$url/v1/hand/enable" >/dev/null
for joint in 0 1; do
    job "{\"kind\":\"calibration\",\"finger\":0,\"joint\":$joint,\"duration_s\":10,\"activate\":true}"
done
rec=$(curl -fsS -X POST "$url/v1/recordings" -H 'Content-Type: application/json' -d '{"kind":"mcap"}' | field '["id"]')
job '{"kind":"trace","finger":0,"passes":1,"target":{"kind":"cylinder","center":[0.30,0.0,0.10],"axis":[0,0,1],"radius":0.0635}}'
curl -fsS -X POST "$url/v1/recordings/$rec/stop" | "$py" -c \
    "import json,sys; r=json.load(sys.stdin); print('session:', {k: r[k] for k in ('status','messages','bytes','lost')})"
curl -fsS -o "$data/session.mcap" "$url/v1/recordings/$rec/file"
kill $pid; wait $pid 2>/dev/null || true
[ -n "${SESSION_OUT:-}" ] && cp "$data/session.mcap" "$SESSION_OUT"
status=0
"$bin" replay "$data/session.mcap" --check || status=1
"$bin" export rosbag2 "$data/session.mcap" "$data/bag" || status=1
"$py" scripts/rosbag2_check.py "$data/session.mcap" "$data/bag" || status=1
exit $status
