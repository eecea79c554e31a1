#!/bin/sh
# Install collabtask into .venv (see scripts/venv.sh) and fly the paper's demo.
# Arguments go to `collabtask demo` (e.g. --json).
set -eu
cd "$(dirname "$0")/.."
py="$(sh scripts/venv.sh)"
"$py" -m pip install --quiet --disable-pip-version-check .
exec "$py" -m collabtask demo "$@"
