#!/usr/bin/env bash
# /foxglove against the Foxglove WebSocket protocol's reference client
# (@foxglove/ws-protocol, tests/interop/foxglove/client.mjs): installs the
# npm packages when missing, starts target/debug/handd on a free loopback
# port with a fresh data directory, runs the client, stops the daemon.
#
#   scripts/foxglove_interop.sh [min_messages] [timeout_s]
#
# Needs node (v18 or later) and npm; builds nothing (run cargo build first;
# HANDD_BIN names another binary).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir="$root/tests/interop/foxglove"
min=${1:-500}
timeout_s=${2:-30}
bin="${HANDD_BIN:-${CARGO_TARGET_DIR:-$root/target}/debug/handd}"

if [ ! -x "$bin" ]; then
    echo "foxglove interop: $bin is missing; run cargo build first" >&2
    exit 1
fi
if [ ! -d "$dir/node_modules/@foxglove/ws-protocol" ] || [ ! -d "$dir/node_modules/ws" ]; then
    (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
fi

tmp=$(mktemp -d)
pid=""
cleanup() {
    if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
        kill "$pid"
        wait "$pid" 2>/dev/null || true
    fi
    rm -rf "$tmp"
}
trap cleanup EXIT

# Port 0: the kernel picks a free port; the daemon prints the one it got.
: >"$tmp/out"   # before the daemon: the wait below reads it at once
RUST_LOG=warn "$bin" --listen 127.0.0.1:0 --data-dir "$tmp/data" >"$tmp/out" 2>"$tmp/err" &
pid=$!
url=""
for _ in $(seq 1 300); do
    url=$(sed -n 's/^handd listening on http:\/\/\(.*\)$/\1/p' "$tmp/out" | head -n 1)
    [ -n "$url" ] && break
    if ! kill -0 "$pid" 2>/dev/null; then
        echo "foxglove interop: handd exited before listening:" >&2
        cat "$tmp/err" >&2
        exit 1
    fi
    sleep 0.1
done
if [ -z "$url" ]; then
    echo "foxglove interop: handd did not start within 30 s" >&2
    exit 1
fi

node "$dir/client.mjs" "ws://$url/foxglove" "$min" "$timeout_s"
