#!/usr/bin/env bash
# The dashboard's browser test (ctest label "browser"): installs playwright-core from the lock
# file when node_modules is missing, then runs the test against the hopper binary given.
set -euo pipefail
cd "$(dirname "$0")"
[ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund
exec node dashboard.test.mjs "$@"
