#!/usr/bin/env bash
# Runs schemathesis (all checks) against openapi.yaml and a live daemon with
# the simulated hand, with a token (so the auth checks have something to
# check). Exits non-zero on any server error, any response that violates
# the document, or any request the document forbids that the server accepts.
# One check is left out: positive_data_acceptance expects every
# schema-valid request to succeed, but the API refuses (400, with the
# reason) requests whose faults JSON Schema cannot express — quaternions of
# norm 0, a rotation vector count that differs from the model's link count,
# timestamps that do not increase, a calibration for the wrong number of
# sensors.
# Usage: scripts/schemathesis.sh [PYTHON] [MAX_EXAMPLES]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
examples=${2:-25}
st="$(dirname "$py")/st"
# HANDD_BIN: a handd binary to use instead of building one.
bin=${HANDD_BIN:-}
if [ -z "$bin" ]; then
    cargo build -q --locked --all-features --bin handd
    bin="${CARGO_TARGET_DIR:-target}/debug/handd"
fi
data=$(mktemp -d)
out=$(mktemp)
token=schemathesis-token-0123456789
: >"$out"   # before the daemon: the wait below reads it at once
"$bin" --listen 127.0.0.1:0 --data-dir "$data" --token "$token" >"$out" 2>"$data/stderr" &
pid=$!
trap 'kill $pid 2>/dev/null || true; wait $pid 2>/dev/null || true; rm -rf "$data" "$out"' EXIT
for _ in $(seq 1 100); do
    url=$(sed -n 's/^handd listening on //p' "$out")
    [ -n "$url" ] && break
    sleep 0.1
done
[ -n "$url" ] || { echo "schemathesis.sh: handd did not start"; cat "$data/stderr"; exit 1; }
echo "schemathesis against $url (handd pid $pid), $examples examples per operation"
status=0
# The WebSocket stream is not for schemathesis (tests/stream.rs covers it);
# the SSE stream is, a few events per request (scripts/schemathesis.toml).
"$st" --config-file scripts/schemathesis.toml run openapi.yaml --url "$url" --checks all \
    --exclude-checks positive_data_acceptance --exclude-operation-id stream \
    -H "Authorization: Bearer $token" \
    --max-examples "$examples" --request-timeout 30 --max-time "${HANDD_ST_MAX_TIME:-240}" \
    --generation-deterministic || status=$?
# The daemon must still be up and healthy after everything schemathesis sent.
curl -fsS "$url/v1/health" >/dev/null || { echo "schemathesis.sh: handd stopped answering"; status=1; }
kill -0 $pid || { echo "schemathesis.sh: handd died"; status=1; }
exit $status
