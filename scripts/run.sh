#!/usr/bin/env bash
# The main job: set up, build, and start the service (`hopper serve`) with the bundled presets
# (scenes/), runs kept in ./runs; on a first start it also starts a run of hopper-small. It
# prints the address to open ("open http://127.0.0.1:8080/"); Ctrl-C stops every run cleanly.
# Extra arguments go to `hopper serve` (e.g. --port 8081, --max-concurrent 2, --threads 1).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
# A first run of the default scene when there is none yet, so the dashboard has one to show.
start=()
if [ -z "$(ls -A runs 2>/dev/null)" ]; then start=(--start hopper-small); fi
exec ./build/hopper serve --data runs "${start[@]}" "$@"
