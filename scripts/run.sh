#!/usr/bin/env bash
# The main job: set up, build, and start the service (`hopper serve`) with the bundled presets
# (scenes/), runs kept in ./runs. It prints the address to open ("open http://127.0.0.1:8080/");
# Ctrl-C stops every run cleanly. Extra arguments go to `hopper serve` (e.g. --port 8081,
# --max-concurrent 2, --threads 1).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
exec ./build/hopper serve --data runs "$@"
