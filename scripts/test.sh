#!/usr/bin/env bash
# The project's one test command (README "Run the tests"). Installs what it
# needs on a fresh machine (a Python venv with numpy and cantools), then runs
# every test: the Rust unit, property and integration tests, and the interop
# checks against independent implementations (cantools on api/hand.dbc,
# numpy.linalg.lstsq on the calibration fit).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

echo "== python venv"
py=$(scripts/venv.sh)

log=$(mktemp)
trap 'rm -f "$log"' EXIT

echo "== cargo test"
cargo test --all-targets --locked 2>&1 | tee "$log"

echo "== api/hand.dbc against the code (cantools decodes the simulator's frames)"
cargo run -q --locked --example dbc_frames | "$py" scripts/dbc_check.py -

echo "== calibration against numpy.linalg.lstsq"
"$py" scripts/calibration_vs_numpy.py --n 200000 --check

# One closing line over every test binary (cargo prints one per binary).
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($i == "passed;") p += $(i-1); if ($i == "failed;") f += $(i-1) } }
     END { printf "tests: %d passed, %d failed\n", p, f }' "$log"
