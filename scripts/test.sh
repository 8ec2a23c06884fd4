#!/usr/bin/env bash
# Set up, build, and run every test: the unit tests, then the physics validations.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
ctest --output-on-failure -L unit -j2 --timeout 600
ctest --output-on-failure -L physics --timeout 1200
