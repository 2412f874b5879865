#!/usr/bin/env bash
# The Python client package (clients/python, `handd-client`): installs it
# with pytest and matplotlib into the venv, runs its tests (unit tests, and
# the integration tests against a daemon they start from HANDD_BIN), then
# runs its example against a live daemon (the simulated hand, with a token):
# calibrate finger 0, trace the default scene's cylinder, plot to a PNG in a
# temporary directory; the printed diameter must be the cylinder's
# (127 mm, within 3 mm) and the PNG a real image. Then, on one daemon,
# press_and_rock.py --check on each pad of finger 0: the live contact point
# of a rocked press on a knob within 3 mm of the simulator's truth.
# Usage: scripts/python_client.sh [PYTHON]
#   HANDD_PY_EXAMPLE_DURATION  calibration length per joint, s (default 4)
#   HANDD_PY_PNG               where to keep the PNG (default: removed at exit)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
. scripts/handd-daemon.sh
if [ -z "${HANDD_BIN:-}" ]; then
    cargo build -q --locked --all-features --bin handd
    export HANDD_BIN="$(handd_bin)"
fi

echo "== pip install ./clients/python pytest matplotlib"
"$py" -m pip install -q --disable-pip-version-check ./clients/python "pytest>=7" "matplotlib>=3.5" \
    "pyyaml>=6" "jsonschema>=4.18"

echo "== clients/python tests (unit, and integration against $HANDD_BIN)"
# From the package's own directory, so the tests import the installed package.
(cd clients/python && HANDD_REQUIRE_DAEMON=1 timeout 240 "$py" -m pytest -q -p no:cacheprovider tests)

echo "== clients/python/examples/calibrate_and_trace.py"
token=python-example-token-0123456789
start_handd --token "$token"
png=${HANDD_PY_PNG:-$handd_dir/calibrate_and_trace.png}
out=$handd_dir/example.out
MPLCONFIGDIR=$handd_dir/mpl timeout 180 "$py" clients/python/examples/calibrate_and_trace.py \
    --url "$handd_url" --token "$token" --out "$png" \
    --duration "${HANDD_PY_EXAMPLE_DURATION:-4}" --passes 2 | tee "$out"
"$py" - "$out" "$png" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
m = re.search(r"traced (\d+) points: diameter ([0-9.]+) mm", text)
assert m, f"no diameter line in the example's output:\n{text}"
n, d = int(m.group(1)), float(m.group(2))
assert n >= 100, f"only {n} traced points"
assert abs(d - 127.0) < 3.0, f"diameter {d} mm, the scene's cylinder is 127 mm"
import matplotlib.image
img = matplotlib.image.imread(sys.argv[2])
assert img.shape[0] >= 400 and img.shape[1] >= 400, img.shape
assert img[..., :3].std() > 0.05, "the PNG is blank"
print(f"example: {n} points, diameter {d} mm, PNG {img.shape[1]}x{img.shape[0]}")
PY
handd_alive
stop_handd

# The live contact point through the daemon, on each pad: a daemon on
# scenes/knob.toml calibrates finger 0 with its own job (in the first run),
# presses the pad on the knob with the simulated arm and rocks the hand,
# then brings the hand back for the next pad; --check holds the live point
# to 3 mm (median) with 90 % of its errors within 2 sigma.
start_handd --scene scenes/knob.toml
calibrate=()
for pad in distal proximal; do
    echo "== clients/python/examples/press_and_rock.py --pad $pad ${calibrate[*]+${calibrate[*]}}"
    if ! timeout 180 "$py" clients/python/examples/press_and_rock.py --url "$handd_url" --pad "$pad" \
        --duration "${HANDD_PY_EXAMPLE_DURATION:-4}" --check ${calibrate[@]+"${calibrate[@]}"}; then
        echo "python_client.sh: press_and_rock.py --pad $pad failed; the daemon's log:"
        tail -n 50 "$handd_dir/stderr"
        exit 1
    fi
    handd_alive
    calibrate=(--skip-calibration)
done
stop_handd
echo "python client: ok"
