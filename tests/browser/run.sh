#!/usr/bin/env bash
# The dashboard's browser tests (ctest label "browser"): installs playwright-core from the lock
# file when node_modules is missing, then runs a test (default dashboard.test.mjs; the second
# argument names another, e.g. plots.test.mjs) against the hopper binary given (default:
# build/hopper).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
hopper="$(realpath "${1:-$here/../../build/hopper}")"
cd "$here"
[ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund
# The dashboard's uPlot (scripts/setup.sh installs it too).
[ -f ../../web_static/node_modules/uplot/dist/uPlot.iife.min.js ] ||
  (cd ../../web_static && npm ci --no-audit --no-fund)
exec node "${2:-dashboard.test.mjs}" "$hopper"
