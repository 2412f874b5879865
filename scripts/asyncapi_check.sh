#!/usr/bin/env bash
# Checks api/asyncapi.yaml and api/schemas/ as documents: the Python checks
# (draft 2020-12 meta-schema, every $ref resolves, coverage, examples and
# hand-made messages, scripts/asyncapi_check.py), then the AsyncAPI
# reference parser (@asyncapi/parser from npm, tests/asyncapi/).
# Usage: scripts/asyncapi_check.sh [PYTHON]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${1:-$(scripts/venv.sh)}
"$py" scripts/asyncapi_check.py
cd tests/asyncapi
# Lock file exact; no install scripts (the parser's tree has a telemetry one).
[ -d node_modules/@asyncapi/parser ] || npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
node check.cjs ../../api/asyncapi.yaml
