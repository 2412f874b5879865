#!/usr/bin/env bash
# The dashboard's browser test (tests/browser/dashboard.mjs): headless
# Chromium (Debian's, installed when missing) driven by playwright-core from
# npm, against two daemons with the simulated hand (one open, one with a
# token). Screenshots go to target/dashboard-screenshots/ (CI artifacts).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
if [ ! -x /usr/bin/chromium ]; then
    echo "dashboard.sh: installing Debian's chromium"
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null
fi
if [ ! -d tests/browser/node_modules/playwright-core ]; then
    (cd tests/browser && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error)
fi
handd=${HANDD_BIN:-target/debug/handd}
[ -x "$handd" ] || cargo build --locked --all-features --bin handd
tmp=$(mktemp -d)
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done
    rm -rf "$tmp"
}
trap cleanup EXIT
# Starts a daemon in the background (in this shell, so that its PID is
# kept for the clean-up) and sets $url when it listens.
start() { # name, extra args...
    local name=$1; shift
    mkdir -p "$tmp/$name"
    : >"$tmp/$name.out"   # before the daemon: the wait below reads it at once
    "$handd" --listen 127.0.0.1:0 --data-dir "$tmp/$name" "$@" >"$tmp/$name.out" 2>"$tmp/$name.err" &
    pids+=($!)
    url=
    for _ in $(seq 1 100); do
        url=$(sed -n 's/^handd listening on //p' "$tmp/$name.out")
        [ -n "$url" ] && return
        sleep 0.1
    done
    echo "dashboard.sh: handd ($name) did not start" >&2; cat "$tmp/$name.err" >&2; exit 1
}
start open
open_url=$url
token="dashboard-test-token-$RANDOM$RANDOM"
start token --token "$token"
token_url=$url
shots="$root/target/dashboard-screenshots"
echo "dashboard test: $open_url/ and $token_url/ (token); screenshots in $shots"
node tests/browser/dashboard.mjs "$open_url/" "$token_url/" "$token" "$shots"
