#!/usr/bin/env bash
# The dashboard's browser test (ctest label "browser"): installs playwright-core from the lock
# file when node_modules is missing, then runs the test against the hopper binary given
# (default: build/hopper).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
hopper="$(realpath "${1:-$here/../../build/hopper}")"
cd "$here"
[ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund
exec node dashboard.test.mjs "$hopper"
