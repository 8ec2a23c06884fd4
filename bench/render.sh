#!/usr/bin/env bash
# Time of each image kind and VTU file on the paper's hopper (24,000 settled spheres, the orifice
# opened and 300 steps run so that the bed moves and has contacts) at the scene's 1024 x 768, the
# drawing alone (median of 3); no DISPLAY. Writes bench/results/render-DATE.json and keeps the
# images in /tmp/hopper-render-bench/images/ for a look. BUILD_DIR picks the build (default build).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
[ -x "$build/hopper_render_bench" ] || cmake --build "$build" --target hopper_render_bench -j2
settled=bench/data/settled-paper.h5
if [ ! -f "$settled" ]; then
  "$build/hopper" bench scenes/hopper-paper.json --steps 10 --repeat 1 --save-settled "$settled"
fi
out=bench/results/render-$(date +%Y%m%d-%H%M).json
cmd=(env -u DISPLAY "$build/hopper_render_bench" --scene scenes/hopper-paper.json --settled "$settled"
     --steps 300 --repeat 3 --out /tmp/hopper-render-bench)
line=$("${cmd[@]}")
load=$(cut -d' ' -f1-3 /proc/loadavg)
printf '{"command": "%s", "load_average": "%s", "result": %s}\n' "${cmd[*]}" "$load" "$line" | tee "$out"
echo "wrote $out"
