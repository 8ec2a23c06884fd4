#!/usr/bin/env bash
# Set up, build, and run every test: the unit tests (with the service's), the physics
# validations, then the dashboard in a headless browser.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
cd build
ctest --output-on-failure -L unit -j2 --timeout 600
ctest --output-on-failure -L physics --timeout 1200
ctest --output-on-failure -L browser --timeout 600
