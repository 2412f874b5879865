#!/usr/bin/env bash
# Every message of the daemon's streams against api/schemas/, on a live
# daemon (the simulated hand) with a token: scripts/stream_check.py through
# /v1/stream and /v1/estimates/stream, and the estimate rate per finger
# (at least 990/s over 10 s, no seq gap). Exits non-zero on any failure.
# Usage: scripts/stream_check.sh [PYTHON] [SECONDS]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
seconds=${2:-10}
. scripts/handd-daemon.sh
token=stream-check-token-0123456789
start_handd --token "$token"
status=0
timeout 180 "$py" scripts/stream_check.py --url "$handd_url" --token "$token" --seconds "$seconds" || status=$?
kill -0 "$handd_pid" 2>/dev/null || { echo "stream_check.sh: handd died"; cat "$handd_dir/stderr"; status=1; }
exit $status
