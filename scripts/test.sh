#!/usr/bin/env bash
# The project's one test command (README "Run the tests"). Installs what it
# needs on a fresh machine (a Python venv with numpy), then runs every test:
# the Rust unit, property and integration tests, and the interop checks
# against independent implementations.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

echo "== python venv"
py=$(scripts/venv.sh)

echo "== cargo test"
cargo test --all-targets --locked

echo "== doc tests"
cargo test --doc --locked

echo "== calibration against numpy.linalg.lstsq"
"$py" scripts/calibration_vs_numpy.py --n 200000 --check

echo "== all tests passed"
