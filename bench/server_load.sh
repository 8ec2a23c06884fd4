#!/usr/bin/env bash
# The service under a polling load (bench/server_load.cpp): latency percentiles of
# GET /api/runs/{id} from N concurrent clients (a new connection per request, as the worst case)
# and the speed of the run being polled, with and without the load. Two loads: 32 clients
# polling as fast as they can (every 5 ms) and 32 dashboards (every 250 ms). A run of the
# hopper-small preset (2,500 spheres) on 1 thread. Writes bench/results/server-load-DATE.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${HOPPER_BUILD:-build}  # another build directory: HOPPER_BUILD=DIR
[ -x "$build/hopper_server_load" ] || bash scripts/build.sh
export GOMP_SPINCOUNT=10000
out=bench/results/server-load-$(date +%Y%m%d-%H%M).jsonl
for interval in 5 250; do
  for rep in 1 2; do
    "$build/hopper_server_load" --clients 32 --seconds 5 --particles 2500 --threads 1 \
      --interval "$interval" | tee -a "$out"
  done
done
echo "wrote $out"
