#!/bin/sh
# System packages the test suite uses beyond Python's, from Debian's repositories:
#   chromium          the console's browser tests (driven by Playwright; never `playwright install`)
#   iproute2 nftables the network-namespace test of collabtask.net (veth pairs, random loss)
# Does nothing for what is already installed; needs root (or sudo) to install the rest.
set -eu
missing=""
command -v chromium >/dev/null 2>&1 || missing="$missing chromium"
command -v ip >/dev/null 2>&1 || missing="$missing iproute2"
command -v nft >/dev/null 2>&1 || missing="$missing nftables"
if [ -z "$missing" ]; then
    exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
# shellcheck disable=SC2086
$SUDO apt-get install -y --no-install-recommends $missing
