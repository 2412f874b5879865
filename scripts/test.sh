#!/usr/bin/env bash
# The project's one test command (README "Run the tests"). Installs what it
# needs on a fresh machine (a Python venv with numpy, cantools and
# schemathesis), then runs every test: the Rust unit, property and
# integration tests (among them the tour of docs/src/tour.md against the
# real daemon), and the interop checks against independent implementations (cantools on
# api/hand.dbc, numpy.linalg.lstsq on the calibration fit, the mcap package
# and python-can on recordings, urchin on the URDF export, schemathesis on openapi.yaml and the live
# daemon; jsonschema, websockets, the AsyncAPI
# parser and headless Chromium on the streams and their examples; the Python
# client package of clients/python against live daemons).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

echo "== python venv"
py=$(scripts/venv.sh)

log=$(mktemp)
trap 'rm -f "$log"' EXIT

echo "== module layers: src/lib.rs's order of the parts, no circle of imports"
"$py" scripts/module_layers.py --self-test

echo "== cargo test"
cargo test --workspace --all-targets --all-features --locked 2>&1 | tee "$log"

# Everything after the unit tests runs the one release build.
echo "== release build (every binary and example, all features)"
rel=$(scripts/release-build.sh)
export HANDD_BIN="$rel/handd"

echo "== handd-load smoke: 5 clients on the live stream for 3 s (scripts/load.sh is the full run)"
"$rel/handd-load" --spawn --clients 5 --seconds 3

echo "== api/hand.dbc against the code (cantools decodes the simulator's frames)"
"$rel/examples/dbc_frames" | "$py" scripts/dbc_check.py -

echo "== calibration against numpy.linalg.lstsq"
HANDD_CALIBRATION_FIT="$rel/examples/calibration_fit" "$py" scripts/calibration_vs_numpy.py --n 200000 --check

echo "== soak: load, jobs and injected faults (${HANDD_SOAK_S:-60} s)"
"$rel/handd-soak" --seconds "${HANDD_SOAK_S:-60}"

echo "== saturation: the daemon beside one busy loop per core (${HANDD_SATURATION_S:-60} s)"
scripts/saturation.sh "${HANDD_SATURATION_S:-60}"

echo "== dashboard in headless Chromium (playwright-core)"
scripts/dashboard.sh
echo "== /foxglove against the Foxglove reference client (@foxglove/ws-protocol)"
scripts/foxglove_interop.sh 500 60

echo "== recordings: MCAP read by the mcap package, candump by python-can"
scripts/recording_check.sh "$py" 3

echo "== sessions: a trace job's session replays exactly; its rosbag2 export read by rosbags and mcap-ros2-support"
scripts/session_check.sh "$py"

echo "== URDF export: urchin's forward kinematics against handd's (built-in and unlike model)"
"$py" scripts/urdf_check.py --handd "$HANDD_BIN" --fk "$rel/examples/urdf_fk" --samples 500

echo "== schemathesis: openapi.yaml against a live daemon (all checks)"
scripts/schemathesis.sh "$py" "${HANDD_ST_EXAMPLES:-10}"

scripts/asyncapi_check.sh "$py"   # api/asyncapi.yaml and api/schemas/ as documents
"$py" scripts/schema_sync.py --self-test --check   # openapi.yaml's copies of the payloads against api/schemas/payload/
scripts/stream_check.sh "$py"     # every stream message against api/schemas/, the estimate rate
scripts/examples.sh "$py"         # api/examples/ (Python, curl, browser) against a live daemon
scripts/python_client.sh "$py"    # clients/python: its tests and its example against live daemons

# One closing line over every test binary (cargo prints one per binary).
awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($i == "passed;") p += $(i-1); if ($i == "failed;") f += $(i-1) } }
     END { printf "tests: %d passed, %d failed\n", p, f }' "$log"
