#!/usr/bin/env bash
# The main job: set up, build, and run the bundled default scene (hopper-small) to the end.
# Extra arguments go to `hopper run` (e.g. --set particles.fill.count=1000).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
exec ./build/hopper run scenes/hopper-small.json --out runs/hopper-small "$@"
