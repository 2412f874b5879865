#!/usr/bin/env bash
# Records both kinds for 3 s from a live daemon with the simulated hand (a
# tare job runs meanwhile, so /job has events), downloads the files and
# checks them with independent readers: the MCAP with the `mcap` package
# (scripts/mcap_check.py), the candump log with python-can
# (scripts/candump_check.py). The daemon listens on a free loopback port
# and is stopped by its PID.
# Usage: scripts/recording_check.sh [PYTHON] [SECONDS]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
seconds=${2:-3}
# HANDD_BIN: a handd binary to use instead of building one.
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
[ -n "$url" ] || { echo "recording_check.sh: handd did not start"; cat "$data/stderr"; exit 1; }
echo "recording ${seconds} s from $url (handd pid $pid)"
json() { "$py" -c "import json,sys; print(json.load(sys.stdin)$1)"; }
start() {
    curl -fsS -X POST "$url/v1/recordings" -H 'Content-Type: application/json' \
        -d "{\"kind\":\"$1\",\"duration_s\":$seconds}" | json '["id"]'
}
mcap_id=$(start mcap)
candump_id=$(start candump)
curl -fsS -X POST "$url/v1/jobs" -H 'Content-Type: application/json' \
    -d '{"kind":"tare","duration_s":0.5}' >/dev/null
for id in "$mcap_id" "$candump_id"; do
    for _ in $(seq 1 200); do
        status=$(curl -fsS "$url/v1/recordings/$id" | json '["status"]')
        [ "$status" != recording ] && break
        sleep 0.1
    done
    rec=$(curl -fsS "$url/v1/recordings/$id")
    echo "  $rec"
    [ "$(echo "$rec" | json '["status"]')" = finished ] || { echo "recording_check.sh: recording $id did not finish"; exit 1; }
done
curl -fsS -o "$data/rec.mcap" "$url/v1/recordings/$mcap_id/file"
curl -fsS -o "$data/rec.log" "$url/v1/recordings/$candump_id/file"
status=0
"$py" scripts/mcap_check.py "$data/rec.mcap" --seconds "$seconds" --tolerance 0.1 --min-job-messages 2 || status=1
"$py" scripts/candump_check.py "$data/rec.log" --seconds "$seconds" --tolerance 0.1 || status=1
# The session recomputes to its recorded estimates, byte for byte.
"$bin" replay "$data/rec.mcap" --check || status=1
kill -0 $pid || { echo "recording_check.sh: handd died"; status=1; }
exit $status
