#!/usr/bin/env bash
# Regenerates results/paper-brake/: where placement decides the closed loop (issue 8,
# README "When does placement matter in closed loop?").
#
#   cargo build --release && studies/regenerate-brake.sh
#
# For each controller C of smc, composite (Bryson preset), smc-pzt:
#   brake/sweep-1pair-C     sweep --pairs 1 --step 1mm --criteria residual-vibration,vibration-energy
#   brake/sweep-2pair-C     sweep --pairs 2 --step 5mm (STEP2) --criteria residual-vibration --no-mac
#   brake/optimize-1pair-C  optimize --criterion residual-vibration --pairs 1 --method pso --seed 0
#   brake/optimize-2pair-C  optimize --criterion residual-vibration --pairs 2 --method pso --seed 0
#   brake/simulate-C        simulate --placement 0,0.255 --controller C --rows 400 (smc-pzt:
#                           also --compare smc, with the figure), if the binary has simulate
# on studies/paper-brake.toml (the hub locks at t_e), and the same sweeps without the brake
# under no-brake/ on the reference study with the Bryson preset (paper-bryson.toml, written
# by this script: the embedded reference study with its published kappa pinned, as
# studies/paper.toml does, plus `[control.lqr] preset = "bryson"`; smc and smc-pzt
# do not use the LQR weights, so their no-brake results are those of studies/paper.toml).
# The two-pair frequency maps (sweep_f1.png, sweep_f2.png) are the same as in
# results/paper/sweep-2pair and are not kept here; see below for the other figures left out.
# With FINE2=1 it also runs the two-pair smc-pzt sweep on a 1 mm grid (≈ 50 000 layouts,
# minutes) into brake/sweep-2pair-smc-pzt/1mm, keeping only its sweep.json and J_res map. Each run prints its wall time to
# results/paper-brake/timing.txt.
#
# Settings through the environment: BIN (default target/release/sfm-place), OUT (default
# results/paper-brake), STEP1 (default 1mm), STEP2 (default 5mm), RAYON_NUM_THREADS.
set -euo pipefail

BIN=${BIN:-target/release/sfm-place}
OUT=${OUT:-results/paper-brake}
STEP1=${STEP1:-1mm}
STEP2=${STEP2:-5mm}
STUDY=studies/paper-brake.toml
CONTROLLERS=(smc composite smc-pzt)

mkdir -p "$OUT/brake" "$OUT/no-brake"
NOBRAKE="$OUT/no-brake/paper-bryson.toml"
cat > "$NOBRAKE" <<'EOF'
# The reference study (studies/paper.toml) with the Bryson preset of the fast LQR and no
# brake: the no-brake side of results/paper-brake (written by studies/regenerate-brake.sh).
name = "paper-bryson"
[actuator]
kappa_model = "paper"
[control.lqr]
preset = "bryson"
EOF

TIMING="$OUT/timing.txt"
: > "$TIMING"
run() { # run <label> <args…>: the command with its wall time appended to timing.txt
    local label=$1
    shift
    local t0 t1
    t0=$(date +%s.%N)
    "$BIN" --quiet "$@"
    t1=$(date +%s.%N)
    printf '%-28s %8.2f s   %s\n' "$label" "$(echo "$t1 - $t0" | bc)" "$*" | tee -a "$TIMING"
}

for c in "${CONTROLLERS[@]}"; do
    for side in brake no-brake; do
        study=$STUDY
        [ "$side" = no-brake ] && study=$NOBRAKE
        run "$side/sweep-1pair-$c" --study "$study" --out "$OUT/$side/sweep-1pair-$c" \
            sweep --pairs 1 --step "$STEP1" --criteria residual-vibration,vibration-energy \
            --controller "$c"
        run "$side/sweep-2pair-$c" --study "$study" --out "$OUT/$side/sweep-2pair-$c" \
            sweep --pairs 2 --step "$STEP2" --criteria residual-vibration --controller "$c" \
            --no-mac
        rm -f "$OUT/$side/sweep-2pair-$c/sweep_f1.png" "$OUT/$side/sweep-2pair-$c/sweep_f2.png"
        # The one-pair figures of the no-brake side are left out (0.4 MB each; the CSVs
        # hold the curves, and the brake side's figures show the same f1, f2 panels).
        [ "$side" = no-brake ] && rm -f "$OUT/$side/sweep-1pair-$c/sweep.png"
    done
    for p in 1 2; do
        run "brake/optimize-${p}pair-$c" --study "$STUDY" --out "$OUT/brake/optimize-${p}pair-$c" \
            optimize --criterion residual-vibration --pairs "$p" --controller "$c" \
            --method pso --seed 0
        # The journal only serves --resume of an interrupted run; the convergence plot is
        # left out to keep the results small (optimize.json has the history), and the map
        # only kept for two pairs (for one pair it repeats the sweep's J_res panel).
        rm -f "$OUT/brake/optimize-${p}pair-$c/optimize.journal.csv" \
            "$OUT/brake/optimize-${p}pair-$c/optimize.png"
        [ "$p" = 1 ] && rm -f "$OUT/brake/optimize-${p}pair-$c/optimize_map.png"
    done
done

if [ "${FINE2:-0}" = 1 ]; then
    d="$OUT/brake/sweep-2pair-smc-pzt/1mm"
    run "brake/sweep-2pair-smc-pzt-1mm" --study "$STUDY" --out "$d" \
        sweep --pairs 2 --step 1mm --criteria residual-vibration --controller smc-pzt --no-mac
    rm -f "$d/sweep.csv" "$d/sweep_f1.png" "$d/sweep_f2.png"
fi

if "$BIN" simulate --help > /dev/null 2>&1; then
    for c in "${CONTROLLERS[@]}"; do
        # smc-pzt's figure overlays smc (dashed); the other two keep JSON and a CSV of
        # 400 rows only (the figure is 1 MB).
        compare=()
        [ "$c" = smc-pzt ] && compare=(--compare smc)
        run "brake/simulate-$c" --study "$STUDY" --out "$OUT/brake/simulate-$c" \
            simulate --placement 0,0.255 --controller "$c" --rows 400 "${compare[@]}"
        [ "$c" = smc-pzt ] || rm -f "$OUT/brake/simulate-$c/simulation.png"
    done
else
    echo "no simulate command in $BIN: simulate runs skipped" | tee -a "$TIMING"
fi
