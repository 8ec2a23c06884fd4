#!/usr/bin/env bash
# Throughput of several hopper binaries (builds of other commits or with other flags) on the
# same settled packing, interleaved so that the machine's load falls on all alike: for each
# round, each binary runs `hopper bench --settled ... --steps STEPS --repeat 1` on each thread
# count; medians over ROUNDS rounds, ratios to the first binary, and each one's state_hash
# (equal hashes: the same results to the bit).
#
#   bash bench/builds.sh NAME=BINARY [NAME=BINARY ...]
#   env: SCENE (scenes/hopper-paper.json), SETTLED (bench/data/settled-paper.h5, made if
#        missing), STEPS (1000), ROUNDS (5), THREADS ("1 2")
# Writes bench/results/builds-DATE.jsonl (every run) and prints a table.
set -euo pipefail
cd "$(dirname "$0")/.."
scene=${SCENE:-scenes/hopper-paper.json}
settled=${SETTLED:-bench/data/settled-paper.h5}
steps=${STEPS:-1000}
rounds=${ROUNDS:-5}
read -r -a threads <<<"${THREADS:-1 2}"
[ $# -ge 1 ] || { echo "usage: bash bench/builds.sh NAME=BINARY ..." >&2; exit 2; }
names=(); bins=()
for a in "$@"; do names+=("${a%%=*}"); bins+=("${a#*=}"); done
if [ ! -f "$settled" ]; then
  mkdir -p "$(dirname "$settled")"
  "${bins[0]}" bench "$scene" --steps 10 --repeat 1 --save-settled "$settled" >/dev/null
fi
out=bench/results/builds-$(date +%Y%m%d-%H%M).jsonl
echo "# $(date -u +%FT%TZ) $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg): bash bench/builds.sh $*" >&2
for ((r = 1; r <= rounds; r++)); do
  for t in "${threads[@]}"; do
    for k in "${!bins[@]}"; do
      j=$("${bins[$k]}" bench "$scene" --settled "$settled" --steps "$steps" --repeat 1 --threads "$t" 2>/dev/null)
      echo "{\"build\": \"${names[$k]}\", \"round\": $r, \"threads\": $t, \"bench\": $j}" >>"$out"
      echo "round $r, $t threads, ${names[$k]}: $(echo "$j" | /usr/bin/python3 -c 'import json,sys; print("%.3g particle-steps/s" % json.load(sys.stdin)["particle_steps_per_s"])')" >&2
    done
  done
done
/usr/bin/python3 - "$out" "${names[@]}" <<'PY'
import json, statistics, sys
out, names = sys.argv[1], sys.argv[2:]
rows = [json.loads(l) for l in open(out)]
threads = sorted({r["threads"] for r in rows})
print(f"| build | " + " | ".join(f"{t} thread{'s' if t > 1 else ''}: median particle-steps/s (ratio)" for t in threads) + " | state_hash |")
print("|---|" + "---|" * len(threads) + "---|")
base = {}
for n in names:
    cells, hashes = [], set()
    for t in threads:
        v = [r["bench"]["particle_steps_per_s"] for r in rows if r["build"] == n and r["threads"] == t]
        hashes |= {r["bench"].get("state_hash", "-") for r in rows if r["build"] == n and r["threads"] == t}
        m = statistics.median(v)
        base.setdefault(t, m)
        cells.append(f"{m / 1e6:.2f} M ({m / base[t]:.3f})")
    print(f"| {n} | " + " | ".join(cells) + f" | {', '.join(sorted(hashes))} |")
print(f"\n{out}")
PY
