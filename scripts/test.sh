#!/usr/bin/env bash
# The project's one test command (README "Run the tests"). Installs what it
# needs on a fresh machine (a Python venv with numpy, cantools and
# schemathesis), then runs every test: the Rust unit, property and
# integration tests (among them the README tour against the real daemon),
# and the interop checks against independent implementations (cantools on
# api/hand.dbc, numpy.linalg.lstsq on the calibration fit, schemathesis on
# openapi.yaml and the live daemon).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

echo "== python venv"
py=$(scripts/venv.sh)

log=$(mktemp)
trap 'rm -f "$log"' EXIT

echo "== cargo test"
cargo test --all-targets --all-features --locked 2>&1 | tee "$log"

echo "== api/hand.dbc against the code (cantools decodes the simulator's frames)"
cargo run -q --locked --example dbc_frames | "$py" scripts/dbc_check.py -

echo "== calibration against numpy.linalg.lstsq"
"$py" scripts/calibration_vs_numpy.py --n 200000 --check

echo "== recordings: MCAP read by the mcap package, candump by python-can"
scripts/recording_check.sh "$py" 3

echo "== schemathesis: openapi.yaml against a live daemon (all checks)"
scripts/schemathesis.sh "$py" "${HANDD_ST_EXAMPLES:-10}"

# One closing line over every test binary (cargo prints one per binary).
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($i == "passed;") p += $(i-1); if ($i == "failed;") f += $(i-1) } }
     END { printf "tests: %d passed, %d failed\n", p, f }' "$log"
