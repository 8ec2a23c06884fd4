#!/usr/bin/env bash
# The paper's section 3, reproduced from one run (docs/paper.md):
#
#     bash docs/paper/reproduce.sh [OUT_DIR]        (default OUT_DIR: paper-out)
#
# 1. runs scenes/hopper-paper.json once, storing a snapshot with contacts every 0.5 time units
#    (the averaging's sample interval, so that replays can use them), into OUT_DIR/run; the run
#    draws Figs. 1-3 and 7-10 itself (the scene's `render` section) and Fig. 4;
# 2. replays the averaging over those snapshots (`hopper average`, never the simulation) for
#    Figs. 5-6 (one grid row at z = 12, several L_t and L_p) and for the settled bed at t = 0,
#    and reads them with `hopper probe`;
# 3. measures every claim of the table (docs/paper/claims.py: OUT_DIR/claims.md, claims.json)
#    and draws Figs. 5-6 with `hopper chart`;
# 4. copies the figures to OUT_DIR/figs (COMMIT_FIGS=1: also to docs/paper/, as committed).
#
# It uses build/hopper (HOPPER=... to use another binary) and builds it first only when it is
# missing (cmake Release in build/). THREADS (default 1: best on a shared machine) is the run's
# --threads. REUSE_RUN=1 keeps a finished OUT_DIR/run and redoes steps 2-4 only. SCENE and
# EXTRA_SETS only serve to try the script on a small scene (docs/paper.md, "Trying it small").
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
HOPPER="${HOPPER:-$ROOT/build/hopper}"
OUT="${1:-paper-out}"
THREADS="${THREADS:-1}"
SCENE="${SCENE:-scenes/hopper-paper.json}"
# Only to try the script on a smaller scene: more --set words for the run (no spaces inside).
read -r -a EXTRA_SETS <<<"${EXTRA_SETS:-}"
PY=/usr/bin/python3   # the system python: h5py and numpy
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
RUN="$OUT/run"
REPLAY="$OUT/replay"
FIGS="$OUT/figs"
LOG="$OUT/reproduce.log"

note() { echo "[$(date -u +%H:%M:%S)] $*" | tee -a "$LOG" >&2; }

if [ ! -x "$HOPPER" ]; then
  note "no $HOPPER: building it (cmake Release in $ROOT/build)"
  cmake -S "$ROOT" -B "$ROOT/build" -DCMAKE_BUILD_TYPE=Release >>"$LOG"
  cmake --build "$ROOT/build" -j2 --target hopper >>"$LOG"
  HOPPER="$ROOT/build/hopper"
fi

started=$(date +%s)
note "start; $(uptime)"

# ---- 1. the run ------------------------------------------------------------------------------
finished() { [ -f "$RUN/status.json" ] && grep -q '"state": *"finished"' "$RUN/status.json"; }
if [ "${REUSE_RUN:-0}" = 1 ] && finished; then
  note "reusing the finished run in $RUN"
else
  rm -rf "$RUN"
  # Fig. 4 is drawn by the run too (one more image kind); the rest is the scene as it is.
  IMAGES='["particles","velocity_vectors","force_network","weighting_function","density","velocity_field","stress_zz","stress_rr","stress_rz","couple_stress_rtheta","couple_stress_ztheta"]'
  note "run: $HOPPER run $SCENE --out $RUN --set output.snapshot_interval=0.5 --set render.images=... --threads $THREADS ${EXTRA_SETS[*]:-}"
  (cd "$ROOT" && "$HOPPER" run "$SCENE" --out "$RUN" \
      --set output.snapshot_interval=0.5 --set "render.images=$IMAGES" --threads "$THREADS" \
      "${EXTRA_SETS[@]}") 2>>"$LOG"
fi
run_done=$(date +%s)
note "run done ($((run_done - started)) s); $(uptime)"

# ---- 2. replays over the stored snapshots ----------------------------------------------------
# The grid rows z = 12 (the paper's probe height) and 12.5 (z_max must be > z_min):
# density, velocity and stress only.
ROW=(--set averaging.grid.z_min=12 --set averaging.grid.z_max=12.5
     --set 'averaging.fields=["density","velocity","stress"]')
average() {  # average NAME SETS...
  local name=$1; shift
  rm -rf "${REPLAY:?}/$name"
  mkdir -p "$REPLAY/$name"
  "$HOPPER" average "$RUN" "$@" --out "$REPLAY/$name" 2>>"$LOG"
}
probe() {  # probe NAME R Z: hopper probe's JSON into REPLAY/NAME/probe_rR_zZ.json
  "$HOPPER" probe "$REPLAY/$1" --r "$2" --z "$3" >"$REPLAY/$1/probe_r$2_z$3.json"
}
# Figs. 5a, 6a: v_z and tr(T) at r = 0, z = 12 against time, L_p = 4, several L_t (the grid:
# r = 0 and 0.5, as r_max must be > 0); a frame every 2 time units of the discharge.
for lt in 1 2 4 6; do
  note "replay lt$lt"
  average "lt$lt" "${ROW[@]}" --set averaging.grid.r_max=0.5 --set averaging.spatial_width=4 \
    --set averaging.temporal_width=$lt --set 'averaging.times=[]' --set averaging.every=2
  probe "lt$lt" 0 12
done
# Figs. 5b, 6b: against r at z = 12, t = 50, L_t = 4, several L_p; probed every 0.5 d (the
# grid's spacing) from the axis to the wall.
NR=$("$PY" -c "import json; print(int(round(json.load(open('$RUN/scene.json'))['hopper']['diameter'])))")
for lp in 1 2 4 6; do
  note "replay lp$lp"
  average "lp$lp" "${ROW[@]}" --set averaging.spatial_width=$lp --set averaging.temporal_width=4 \
    --set 'averaging.times=[50]'
  for i in $(seq 0 "$NR"); do probe "lp$lp" "$(awk "BEGIN{print $i*0.5}")" 12; done
done
# The settled bed when the orifice opens: the reference for dilatancy and the static Janssen
# profile. L_t = 0.5 with samples 0.5 apart weights one sample, the stored snapshot nearest
# t = 0 (L_t = 0, one instant, finds none: the snapshots fall between the opening's time).
note "replay t0"
average t0 --set averaging.temporal_width=0.5 --set 'averaging.times=[0]' \
  --set 'averaging.fields=["density","velocity","stress"]'
replays_done=$(date +%s)
note "replays done ($((replays_done - run_done)) s); $(uptime)"

# ---- 3. claims and line charts ---------------------------------------------------------------
mkdir -p "$FIGS"
"$PY" "$ROOT/docs/paper/claims.py" "$OUT" | tee -a "$LOG"
for fig in fig5 fig6; do
  "$HOPPER" chart "$OUT/charts/$fig.json" --out "$FIGS/$fig.png" --width 1200 --height 520
done

# ---- 4. the figures --------------------------------------------------------------------------
for t in 60 120 180 240; do
  cp "$RUN/images/particles_$t.png" "$FIGS/fig1_t$t.png"
  cp "$RUN/images/velocity_vectors_$t.png" "$FIGS/fig2_t$t.png"
  cp "$RUN/images/force_network_$t.png" "$FIGS/fig3_t$t.png"
done
cp "$RUN/images/weighting_function_60.png" "$FIGS/fig4.png"
for t in 60 120 180; do
  cp "$RUN/images/density_$t.png" "$FIGS/fig7_t$t.png"
  cp "$RUN/images/velocity_field_$t.png" "$FIGS/fig8_t$t.png"
  cp "$RUN/images/stress_zz_$t.png" "$FIGS/fig9a_t$t.png"
  cp "$RUN/images/stress_rr_$t.png" "$FIGS/fig9b_t$t.png"
  cp "$RUN/images/stress_rz_$t.png" "$FIGS/fig9c_t$t.png"
  cp "$RUN/images/couple_stress_rtheta_$t.png" "$FIGS/fig10a_t$t.png"
  cp "$RUN/images/couple_stress_ztheta_$t.png" "$FIGS/fig10b_t$t.png"
done
ended=$(date +%s)
note "done: run $((run_done - started)) s, replays $((replays_done - run_done)) s, total $((ended - started)) s; $(uptime)"
echo "{\"started\": $started, \"run_done\": $run_done, \"replays_done\": $replays_done, \"ended\": $ended}" >"$OUT/timing.json"
if [ "${COMMIT_FIGS:-0}" = 1 ]; then cp "$FIGS"/*.png "$ROOT/docs/paper/"; fi
