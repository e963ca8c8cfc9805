#!/usr/bin/env bash
# Every search method on every criterion, for one and two pairs, against the best point of
# the exhaustive 1 mm grid sweep. Writes results/paper/optimize-methods/methods.md (a
# Markdown table) and keeps each run's outputs under $WORK (default: a temporary folder).
#
#   studies/optimize-methods.sh            # ≈ 15 min on 2 cores (the closed-loop 1 mm
#                                          # two-pair grids are most of it)
#   WORK=/tmp/om studies/optimize-methods.sh   # keep the runs; a rerun reuses the grids
#   SEED=7 STARTS=8 studies/optimize-methods.sh
set -euo pipefail
cd "$(dirname "$0")/.."
# BIN: a built sfm-place to use instead of building this checkout's.
if [[ -z ${BIN:-} ]]; then
    cargo build --release --quiet
fi
bin=${BIN:-target/release/sfm-place}
seed=${SEED:-0}
starts=${STARTS:-4}
work=${WORK:-$(mktemp -d)}
out=results/paper/optimize-methods
mkdir -p "$out"
table=$(mktemp)

# study of a criterion: the Gramian criterion needs damping, the others use the reference.
study_of() { [[ $1 == controllability ]] && echo studies/paper-damped.toml || echo studies/paper.toml; }
column_of() {
    case $1 in
        max-freq) echo max_freq ;; controllability) echo controllability ;;
        vibration-energy) echo j_vib ;; residual-vibration) echo j_res ;;
    esac
}

{
    echo "| P | criterion | method | best value | layout (m) | evaluations | grid best (1 mm) | grid layout (m) | grid evaluations |"
    echo "|---|---|---|---|---|---|---|---|---|"
} >"$table"

for pairs in 1 2; do
    for crit in max-freq controllability vibration-energy residual-vibration; do
        study=$(study_of "$crit")
        col=$(column_of "$crit")
        grid_dir="$work/grid-p$pairs-$crit"
        # The grid sweeps are the slow part: kept in $WORK and reused by a rerun.
        if [[ ! -s $grid_dir/summary.txt ]]; then
            mkdir -p "$grid_dir"
            "$bin" --study "$study" --out "$grid_dir" sweep --pairs "$pairs" --step 1mm \
                --criteria "$crit" --no-mac >"$grid_dir/summary.tmp"
            mv "$grid_dir/summary.tmp" "$grid_dir/summary.txt"
        fi
        grid_line=$(grep -m1 -E "^  $col +(max|min) " "$grid_dir/summary.txt")
        grid_value=$(awk '{print $3}' <<<"$grid_line")
        grid_layout=$(sed -E 's/.* at a = \(?([^)]*)\)? m$/\1/' <<<"$grid_line")
        grid_count=$(sed -E 's/^([0-9]+) layouts.*/\1/;q' <(sed -n 2p "$grid_dir/summary.txt"))
        for method in grid nelder-mead pso anneal; do
            dir="$work/opt-p$pairs-$crit-$method"
            extra=()
            [[ $method == grid ]] && extra=(--step 5mm)
            "$bin" --study "$study" --out "$dir" optimize --criterion "$crit" --pairs "$pairs" \
                --method "$method" --seed "$seed" --starts "$starts" "${extra[@]}" >"$dir.txt"
            value=$(awk -v c="$col" '$1 == c {print $2; exit}' "$dir.txt")
            layout=$(sed -nE 's/^  best layout +a = (.*) m$/\1/p' "$dir.txt")
            evals=$(sed -nE 's/^  ([0-9]+) evaluations.*/\1/p' "$dir.txt")
            echo "| $pairs | $crit | $method | $value | $layout | $evals | $grid_value | $grid_layout | $grid_count |" >>"$table"
        done
    done
done
mv "$table" "$out/methods.md"
echo "wrote $out/methods.md (runs in $work)"
