#!/bin/sh
# Install the headless browser the console's browser tests drive (tests/test_console_browser.py):
# Debian's Chromium at /usr/bin/chromium, driven by Playwright for Python.  Never runs
# `playwright install` (that downloads a browser build from the Internet).
# Usage: scripts/install-browser.sh      (as root, or with sudo available)
set -eu
if command -v chromium >/dev/null 2>&1; then
    echo "chromium already installed: $(command -v chromium)"
    exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends chromium
command -v chromium
