#!/usr/bin/env bash
# Creates (or refreshes) the project's Python venv at .venv with the tools the
# interop tests use, and prints its python path. Idempotent: reinstalls only
# when scripts/requirements.txt changes.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/.venv"
req="$root/scripts/requirements.txt"
stamp="$venv/.requirements.sha256"
want=$(sha256sum "$req" | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv" >&2 || {
        echo "venv.sh: python3 -m venv failed; installing python3-venv" >&2
        apt-get update -qq >&2 && apt-get install -y -qq python3-venv >&2
        python3 -m venv "$venv" >&2
    }
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    "$venv/bin/pip" install -q --disable-pip-version-check -r "$req" >&2
    echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
