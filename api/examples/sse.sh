#!/usr/bin/env bash
# handd's estimates with curl alone: the newest estimate of every finger
# (one GET), then the live stream as Server-Sent Events until Ctrl-C.
#
#   api/examples/sse.sh                          # http://127.0.0.1:7400
#   api/examples/sse.sh http://127.0.0.1:7400
#   HANDD_TOKEN=SECRET api/examples/sse.sh       # a daemon with a token
#   FINGERS=0,2 RATE_HZ=5 TOPICS=estimate,joints api/examples/sse.sh
#
# Each event is three lines and a blank one:
#   event: estimate
#   id: 17
#   data: {"topic":"estimate","finger":0,"seq":17,"t":…,"data":{…}}
set -euo pipefail
url=${1:-http://127.0.0.1:7400}
auth=()
[ -n "${HANDD_TOKEN:-}" ] && auth=(-H "Authorization: Bearer $HANDD_TOKEN")

echo "# GET $url/v1/estimates/latest"
curl -fsS "${auth[@]}" "$url/v1/estimates/latest"
echo

query="fingers=${FINGERS:-0}&rate_hz=${RATE_HZ:-10}&topics=${TOPICS:-estimate}"
echo "# GET $url/v1/estimates/stream?$query"
# -N: no buffering, print each event as it comes.
exec curl -fsSN "${auth[@]}" -H 'Accept: text/event-stream' "$url/v1/estimates/stream?$query"
