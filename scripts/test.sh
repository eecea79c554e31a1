#!/usr/bin/env bash
# Install everything the test suite needs, then run the whole suite.
# Works on a fresh machine with python3 and pip (and apt-get, as root, for the browser).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m pip install --quiet --disable-pip-version-check -e '.[test]'
# Debian's Chromium for the console's browser tests, iproute2 and nftables for the
# network-namespace test.
sh scripts/install-system-deps.sh >/dev/null
status=0
python3 -m pytest "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
fi
exit "$status"
