#!/bin/sh
# Make sure .venv (or $COLLABTASK_VENV) is a Python virtual environment with pip,
# then print its python.  Stock Debian and Ubuntu refuse `pip install` into the
# system Python (PEP 668) and ship `venv` without `ensurepip` unless the
# python3-venv package is installed; this works either way:
#   1. python3 -m venv                       (macOS, Fedora, Debian with python3-venv)
#   2. python3 -m venv --without-pip, then the system pip installs pip into it
#      (pip >= 22.3's --python option: Debian 12, Ubuntu 22.04 and later)
#   3. as root with apt-get: install python3-venv, then 1.
# Needs Python 3.10 or later.
set -eu
cd "$(dirname "$0")/.."
VENV="${COLLABTASK_VENV:-.venv}"
PY="${PYTHON:-python3}"
say() { echo "venv: $*" >&2; }
"$PY" -c 'import sys; sys.exit(sys.version_info < (3, 10))' || {
    say "collabtask needs Python 3.10 or later; $PY is $("$PY" -V 2>&1)"
    exit 1
}
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -m pip --version >/dev/null 2>&1; then
    echo "$VENV/bin/python"
    exit 0
fi
rm -rf "$VENV"
if "$PY" -m venv "$VENV" >/dev/null 2>&1; then
    say "created $VENV"
elif "$PY" -m venv --without-pip "$VENV" >/dev/null 2>&1 \
    && "$PY" -m pip --python "$VENV/bin/python" install --quiet --disable-pip-version-check pip >/dev/null 2>&1; then
    say "created $VENV (pip installed into it by the system's pip)"
elif [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing Debian's python3-venv"
    rm -rf "$VENV"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update >/dev/null && apt-get install -y --no-install-recommends python3-venv >/dev/null
    "$PY" -m venv "$VENV"
else
    rm -rf "$VENV"
    say "cannot create a virtual environment with $PY: install your system's venv package"
    say "(Debian/Ubuntu: sudo apt-get install python3-venv) and run this again"
    exit 1
fi
echo "$VENV/bin/python"
