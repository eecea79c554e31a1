#!/usr/bin/env bash
# Install everything the test suite needs, then run the whole suite.
# Works on a fresh machine with a stock python3 (3.10 or later): it installs into
# .venv (scripts/venv.sh), and, as root with apt-get, Debian's packages for the browser.
set -euo pipefail
cd "$(dirname "$0")/.."
py="$(sh scripts/venv.sh)"
"$py" -m pip install --quiet --disable-pip-version-check -e '.[test]'
# Debian's Chromium for the console's browser tests, iproute2 and nftables for the
# network-namespace test.
sh scripts/install-system-deps.sh >/dev/null
status=0
"$py" -m pytest "$@" || status=$?
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing" >&2
  exit 1
fi
exit "$status"
