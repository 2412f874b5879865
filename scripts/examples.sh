#!/usr/bin/env bash
# The stream client examples of api/examples/, each against a live daemon
# (the simulated hand, with a token):
# - stream.py (Python, websockets): --count 10 must print 10 lines of four
#   fingers; then, started with --seconds, it must live through a restart
#   of the daemon (reconnect) and print lines after it;
# - sse.sh (curl): run under a timeout, its output must hold the latest
#   estimates and Server-Sent Events of finger 0;
# - browser.html (plain JavaScript): opened as a file:// URL with
#   ?url=ws://127.0.0.1:PORT/v1/stream&token=… in headless Chromium
#   (Debian's, installed here when missing; playwright-core from npm,
#   tests/browser/).
# Usage: scripts/examples.sh [PYTHON]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
token=examples-token-0123456789
# A fixed free port, so the restarted daemon answers at the same address.
port=$("$py" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
. scripts/handd-daemon.sh
handd_listen=127.0.0.1:$port
start_handd --token "$token"
out=$handd_dir/out
fail=0
bad() { echo "FAIL $*"; fail=1; }

echo "== api/examples/stream.py --count 10"
if timeout 60 "$py" api/examples/stream.py --url "$handd_url" --token "$token" --count 10 >"$out" 2>&1; then
    lines=$(grep -cE '^t=[0-9.]+( +f[0-9] +(-|[0-9.]+ N)){4}$' "$out" || true)
    [ "$lines" -eq 10 ] || bad "stream.py printed $lines force lines, not 10"
    head -n 3 "$out"
else
    bad "stream.py --count 10 exited non-zero"; cat "$out"
fi
timeout 10 "$py" api/examples/stream.py --url "$handd_url" --token wrong-token --count 1 >"$out" 2>&1 &&
    bad "stream.py with a wrong token exited 0"
grep -q "refused the token" "$out" || bad "stream.py with a wrong token: $(cat "$out")"

echo "== api/examples/stream.py --seconds 12 across a daemon restart"
timeout 60 "$py" api/examples/stream.py --url "$handd_url" --token "$token" --seconds 12 >"$out" 2>&1 &
client=$!
sleep 3
kill "$handd_pid"; wait "$handd_pid" 2>/dev/null || true
before=$(grep -c '^t=' "$out" || true)
sleep 1
: >"$handd_dir/stdout"
"$(handd_bin)" --listen "127.0.0.1:$port" --data-dir "$handd_dir/data" --token "$token" \
    >"$handd_dir/stdout" 2>"$handd_dir/stderr" &
handd_pid=$!
status=0
wait "$client" || status=$?
after=$(grep -c '^t=' "$out" || true)
[ "$status" -eq 0 ] || bad "stream.py --seconds exited $status"
grep -q "reconnecting" "$out" || bad "stream.py did not say it reconnects"
[ "$before" -gt 5 ] && [ "$after" -gt $((before + 20)) ] ||
    bad "stream.py printed $before lines before the restart and $after in all"
echo "$before lines before the restart, $after in all; $(grep -c reconnecting "$out") reconnect attempts"

echo "== api/examples/sse.sh"
status=0
HANDD_TOKEN=$token RATE_HZ=10 timeout 3 api/examples/sse.sh "$handd_url" >"$out" 2>&1 || status=$?
[ "$status" -eq 124 ] || bad "sse.sh ended with $status before the timeout: $(tail -n 3 "$out")"
"$py" - "$out" <<'PY' || fail=1
import json, sys
text = open(sys.argv[1]).read().splitlines()
latest = json.loads(text[1])
assert len(latest["estimates"]) == 4 and all(e and "force_magnitude" in e for e in latest["estimates"]), latest
events = [json.loads(l[6:]) for l in text if l.startswith("data: ")]
names = [l for l in text if l.startswith("event: ")]
assert 15 <= len(events) <= 35, f"{len(events)} events in about 3 s at 10 Hz"
assert all(e["topic"] == "estimate" and e["finger"] == 0 for e in events), events[:2]
assert set(names) == {"event: estimate"}, set(names)
print(f"sse.sh: latest of {len(latest['estimates'])} fingers, then {len(events)} events")
PY

echo "== api/examples/browser.html in headless Chromium"
if [ ! -x /usr/bin/chromium ]; then
    echo "installing Debian's chromium"
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null
fi
(cd tests/browser && { [ -d node_modules/playwright-core ] || npm ci --ignore-scripts --no-audit --no-fund --loglevel=error; })
HANDD_URL=$handd_url HANDD_TOKEN=$token SCREENSHOT=${HANDD_SCREENSHOT:-} \
    timeout 120 node --test tests/browser/ || fail=1

kill -0 "$handd_pid" 2>/dev/null || bad "handd died"
[ "$fail" -eq 0 ] && echo "examples: ok" || echo "examples: FAILED"
exit $fail
