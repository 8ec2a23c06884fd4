#!/usr/bin/env bash
# Peer benchmark: the same hopper discharge in LIGGGHTS 3.8.0 and in hopper, from the same
# settled packing, on 1 and 2 cores, both scenes; interleaved runs, medians.
#
#   bash bench/peer.sh            # the table on stdout, raw numbers in bench/results/peer-DATE.json
#   bash bench/peer.sh --check    # also check that LIGGGHTS discharges: particle counts over 5000
#                                 # steps in LIGGGHTS and in hopper, side by side
#
# Environment (defaults): REPEAT=3 runs per cell, STEPS=1000 timed steps (after 50 warm-up steps,
# as `hopper bench`), SCENES="small paper", CORES="1 2", MPI_BIND=none (mpirun --bind-to).
# Throughput = steps x particles / loop time: LIGGGHTS's own "Loop time" of the timed run, and
# hopper's timed loop (`hopper bench`, its particle_steps_per_s). Progress goes to stderr.
# Needs root for apt-get when LIGGGHTS, mpirun or h5py are missing. See bench/liggghts/README.md.
set -euo pipefail
cd "$(dirname "$0")/.."

repeat=${REPEAT:-3}
steps=${STEPS:-1000}
warm=50
read -r -a scenes <<<"${SCENES:-small paper}"
read -r -a cores <<<"${CORES:-1 2}"
bind=${MPI_BIND:-none}
check=0
case "${1:-}" in
  "") ;;
  --check) check=1 ;;
  *) echo "usage: bash bench/peer.sh [--check]" >&2; exit 2 ;;
esac
here=bench/liggghts
log() { echo "peer: $*" >&2; }

# ---------------------------------------------------------------- what it needs
py=/usr/bin/python3
pkgs=()
[ -x /usr/bin/liggghts ] || pkgs+=(liggghts)
command -v mpirun >/dev/null || pkgs+=(openmpi-bin)
{ [ -x "$py" ] && "$py" -c 'import h5py, numpy' 2>/dev/null; } || pkgs+=(python3 python3-h5py python3-numpy)
if [ ${#pkgs[@]} -gt 0 ]; then
  log "installing ${pkgs[*]}"
  [ "$(id -u)" = 0 ] || { echo "peer: need root to apt-get install ${pkgs[*]}" >&2; exit 1; }
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null
fi
[ -x build/hopper ] || bash scripts/build.sh
mpi=(mpirun --bind-to "$bind")
[ "$(id -u)" = 0 ] && mpi+=(--allow-run-as-root)

tmp=$(mktemp -d /tmp/peer.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
mkdir -p bench/data bench/results
# a private copy of the binary: a rebuild of ./build during the runs must not change what is timed
cp build/hopper "$tmp/hopper"
hopper=$tmp/hopper
hopper_built=$(date -r build/hopper +%Y-%m-%dT%H:%M:%S)
hopper_sha=$(sha256sum "$hopper" | cut -c1-16)

# ---------------------------------------------------------------- inputs per scene
# v SCENE NAME: one number from scene_vars.py's output for that scene.
v() { awk -v k="$2" '$1 == k { print $2; f = 1 } END { exit !f }' "$tmp/$1.vars"; }

for s in "${scenes[@]}"; do
  scene=scenes/hopper-$s.json
  settled=bench/data/settled-$s.h5
  [ -f "$scene" ] || { echo "peer: no scene $scene" >&2; exit 2; }
  if [ ! -f "$settled" ]; then
    log "making $settled (fill + settle)"
    "$hopper" bench "$scene" --steps 10 --repeat 1 --save-settled "$settled" >/dev/null
  fi
  "$hopper" validate "$scene" >"$tmp/$s.scene.json"
  "$py" $here/scene_vars.py "$tmp/$s.scene.json" "$settled" >"$tmp/$s.vars"
  "$py" $here/h5_to_data.py "$settled" "$tmp/$s.data" --density "$(v "$s" density)" \
    --box "$(v "$s" xlo)" "$(v "$s" xhi)" "$(v "$s" ylo)" "$(v "$s" yhi)" \
          "$(v "$s" zlo)" "$(v "$s" zhi)"
  "$py" $here/annulus_stl.py "$tmp/$s.stl" --inner "$(v "$s" R0)" --outer "$(v "$s" plate_outer)"
done

# liggghts_run SCENE NP STEPS THERMO LOG: the discharge in LIGGGHTS (warm-up, then STEPS).
liggghts_run() {
  local s=$1 np=$2 n=$3 thermo=$4 out=$5 args=() k
  for k in R E nu mu mu_wall e mu_r_pair mu_r_wall dt g; do args+=(-var "$k" "$(v "$s" "$k")"); done
  # (-screen none makes 3.8.0 crash reading the STL: keep the screen, send it to the file)
  if ! "${mpi[@]}" -np "$np" liggghts -in $here/hopper.in -log none -echo none \
       -var data "$tmp/$s.data" -var stl "$tmp/$s.stl" -var warm "$warm" -var steps "$n" \
       -var thermo "$thermo" "${args[@]}" >"$out" 2>&1; then
    tail -n 30 "$out" >&2
    echo "peer: LIGGGHTS failed ($s, $np ranks); log above" >&2
    exit 1
  fi
}

# ---------------------------------------------------------------- the measurement
# One line per run in results.tsv: scene code cores rep loop_s particles particle_steps_per_s
results=$tmp/results.tsv
: >"$results"
cmdline="REPEAT=$repeat STEPS=$steps SCENES='${scenes[*]}' CORES='${cores[*]}' MPI_BIND=$bind bash bench/peer.sh $*"
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
for rep in $(seq 1 "$repeat"); do
  for s in "${scenes[@]}"; do
    for k in "${cores[@]}"; do
      log "run $rep/$repeat  $s  $k core(s): LIGGGHTS"
      out=$tmp/L-$s-$k-$rep.log
      liggghts_run "$s" "$k" "$steps" "$steps" "$out"
      # the timed run is the second "Loop time of X on N procs for S steps with M atoms, ..."
      read -r nloops loop nsteps atoms < <(awk '/^Loop time of .* steps with .* atoms/ {
          n++; t = $4; st = $9; m = $12 } END { print n + 0, t, st, m }' "$out")
      if [ "$nloops" != 2 ] || [ "$nsteps" != "$steps" ]; then
        echo "peer: unexpected LIGGGHTS log $out" >&2; exit 1
      fi
      awk -v s="$s" -v k="$k" -v r="$rep" -v t="$loop" -v m="$atoms" -v n="$steps" \
        'BEGIN { printf "%s\tliggghts\t%s\t%s\t%.9g\t%d\t%.9g\n", s, k, r, t, m, n * m / t }' >>"$results"
      grep -h '^WARNING' "$out" >>"$tmp/warnings.txt" || true

      log "run $rep/$repeat  $s  $k core(s): hopper"
      "$hopper" bench "scenes/hopper-$s.json" --settled "bench/data/settled-$s.h5" \
        --steps "$steps" --repeat 1 --threads "$k" >"$tmp/H-$s-$k-$rep.json"
      "$py" - "$tmp/H-$s-$k-$rep.json" "$s" "$k" "$rep" >>"$results" <<'EOF'
import json, sys
j = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]}\thopper\t{sys.argv[3]}\t{sys.argv[4]}\t{j['wall_s']:.9g}\t{j['particles']}\t{j['particle_steps_per_s']:.9g}")
EOF
    done
  done
done
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

# ---------------------------------------------------------------- report
json=bench/results/peer-$(date +%Y%m%d-%H%M).json
for s in "${scenes[@]}"; do
  printf '%s\t%s\t%s\t%s\n' "$s" "$(v "$s" particles)" "$(v "$s" D)" "$(v "$s" D0)"
done >"$tmp/scenes.tsv"
touch "$tmp/warnings.txt"
"$py" - "$results" "$tmp/scenes.tsv" "$tmp/warnings.txt" "$json" <<EOF
import json, platform, statistics, subprocess, sys, time
res, sc, warn, out = sys.argv[1:5]
rows = [l.rstrip("\n").split("\t") for l in open(res) if l.strip()]
def sh(cmd):
    try: return subprocess.run(cmd, shell=True, capture_output=True, text=True).stdout.strip()
    except Exception: return ""
cpu = sh("lscpu | sed -n 's/^Model name: *//p'")
doc = {
    "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    "command": "$cmdline",
    "machine": {"cpu": cpu, "nproc": int(sh("nproc") or 0), "kernel": platform.release(),
                "loadavg_before": "$load_before", "loadavg_after": "$load_after"},
    "liggghts": sh("dpkg-query -W -f='\${Version}' liggghts"),
    "openmpi": sh("dpkg-query -W -f='\${Version}' openmpi-bin"),
    "hopper_commit": sh("git rev-parse --short HEAD 2>/dev/null"),
    "hopper_binary": {"built": "$hopper_built", "sha256_16": "$hopper_sha"},
    "mpirun_bind_to": "$bind",
    "warmup_steps": $warm, "timed_steps": $steps, "repeat": $repeat,
    "throughput": "steps x particles / loop time of the timed steps",
    "liggghts_warnings": sorted(set(l.strip() for l in open(warn) if l.strip())),
    "scenes": {},
}
for line in open(sc):
    s, n, D, D0 = line.split()
    cells = {}
    for code in ("liggghts", "hopper"):
        for r in rows:
            if r[0] == s and r[1] == code:
                c = cells.setdefault(r[2], {}).setdefault(code, {"loop_s": [], "particles": [], "particle_steps_per_s": []})
                c["loop_s"].append(float(r[4])); c["particles"].append(int(r[5]))
                c["particle_steps_per_s"].append(float(r[6]))
    for k, c in cells.items():
        for code in c.values():
            code["median_particle_steps_per_s"] = statistics.median(code["particle_steps_per_s"])
        c["ratio_hopper_over_liggghts"] = (c["hopper"]["median_particle_steps_per_s"] /
                                           c["liggghts"]["median_particle_steps_per_s"])
    doc["scenes"]["hopper-" + s] = {"particles": int(n), "diameter": float(D),
                                    "orifice_diameter": float(D0), "cores": cells}
json.dump(doc, open(out, "w"), indent=2)
print(f"Discharge of a settled packing, {$steps} steps after {$warm} warm-up; particle-steps per second,")
print(f"median of {$repeat} interleaved runs; LIGGGHTS {doc['liggghts']} (mpirun ranks) vs hopper (threads).")
print(f"CPU: {cpu}, {doc['machine']['nproc']} cores; load average before {doc['machine']['loadavg_before']}, after {doc['machine']['loadavg_after']}")
print()
print("| scene | particles | cores | LIGGGHTS | hopper | hopper/LIGGGHTS |")
print("|---|---:|---:|---:|---:|---:|")
for name, sdoc in doc["scenes"].items():
    for k, c in sorted(sdoc["cores"].items(), key=lambda kv: int(kv[0])):
        L = c["liggghts"]["median_particle_steps_per_s"]; H = c["hopper"]["median_particle_steps_per_s"]
        print(f"| {name} (D {sdoc['diameter']:g}, D0 {sdoc['orifice_diameter']:g}) | {sdoc['particles']:,} | {k} "
              f"| {L/1e6:.2f} M | {H/1e6:.2f} M | {H/L:.2f} |")
print()
for name, sdoc in doc["scenes"].items():
    for k, c in sorted(sdoc["cores"].items(), key=lambda kv: int(kv[0])):
        runs = lambda code: " ".join(f"{x/1e6:.2f}" for x in c[code]["particle_steps_per_s"])
        print(f"runs (M/s) {name} {k} core(s): LIGGGHTS {runs('liggghts')}; hopper {runs('hopper')}")
print(f"wrote {out}")
EOF

# ---------------------------------------------------------------- optional: does it discharge?
if [ "$check" = 1 ]; then
  nck=5000
  kmax=${cores[-1]}
  echo
  echo "Discharge check: particles left in the hopper over $nck steps (t = 0..$((nck / 1000)))"
  for s in "${scenes[@]}"; do
    log "check $s: LIGGGHTS $nck steps on $kmax rank(s)"
    liggghts_run "$s" "$kmax" "$nck" 500 "$tmp/check-$s.log"
    log "check $s: hopper $nck steps on $kmax thread(s)"
    "$hopper" run "scenes/hopper-$s.json" --out "$tmp/check-$s" --threads "$kmax" \
      --set "particles={\"file\":\"$PWD/bench/data/settled-$s.h5\"}" \
      --set "stages=[{\"name\":\"discharge\",\"open_orifice\":true,\"duration\":$((nck / 1000))}]" \
      --set output.series_interval=0.5 --set output.snapshot_interval=0 \
      --set averaging=null --set render=null 2>/dev/null >/dev/null
    "$py" - "$tmp/check-$s.log" "$tmp/check-$s/series.csv" "$s" "$warm" <<'EOF'
import csv, sys
lg, series, s, warm = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
lig, seen = {}, 0
for line in open(lg):
    f = line.split()
    if len(f) == 4 and f[0].isdigit() and f[1].isdigit():
        lig[int(f[0])] = (int(f[1]), float(f[2]) + float(f[3]))  # step: atoms, KE (trans + rot)
hop = {}
for r in csv.DictReader(open(series)):
    hop[round(float(r["time"]) * 1000)] = (int(r["particles"]), float(r["kinetic_energy"]))
print(f"hopper-{s}:  step   LIGGGHTS particles (KE)   hopper particles (KE)")
for step in sorted(k for k in lig if k % 500 == 0):
    l = lig[step]; h = hop.get(step)
    hs = f"{h[0]:>8} ({h[1]:9.3f})" if h else "       -"
    print(f"            {step:>5}   {l[0]:>8} ({l[1]:9.3f})      {hs}")
EOF
  done
fi
