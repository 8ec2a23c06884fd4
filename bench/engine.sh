#!/usr/bin/env bash
# Engine throughput on the paper's hopper (24,000 settled spheres, discharge phase), on 1 and 2
# threads, and the cost of each effect of the model. Writes bench/results/engine-DATE.jsonl.
# The settled packing is made once (fill + settle, a few minutes) and kept in bench/data/.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x build/hopper ] || bash scripts/build.sh
settled=bench/data/settled-paper.h5
if [ ! -f "$settled" ]; then
  ./build/hopper bench scenes/hopper-paper.json --steps 10 --repeat 1 --save-settled "$settled"
fi
out=bench/results/engine-$(date +%Y%m%d-%H%M).jsonl
for t in 1 2; do
  ./build/hopper bench scenes/hopper-paper.json --settled "$settled" --steps 1000 --repeat 5 \
    --threads "$t" --effects | tee -a "$out"
done
echo "wrote $out"
