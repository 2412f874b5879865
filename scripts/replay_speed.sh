#!/usr/bin/env bash
# Measures `handd replay` against real time on a session of the simulated
# hand with four fingers streaming and finger 0 tracing the default scene's
# cylinder (recorded and checked by scripts/session_check.sh), replayed
# three times with --check (every recomputed estimate must equal the
# recorded one): prints the session's span, the replay's wall time and
# their ratio.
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
trap 'rm -rf "$data"' EXIT
HANDD_BIN=$bin SESSION_OUT="$data/session.mcap" scripts/session_check.sh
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
