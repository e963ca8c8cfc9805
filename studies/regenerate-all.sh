#!/usr/bin/env bash
# Regenerates every committed file under results/, part by part, in this order:
#
#   sweeps      results/paper/sweep-1pair, sweep-2pair, sweep-2pair/1mm   (README "Sweeps")
#   optimize    results/paper/optimize/{max-freq,controllability,residual-vibration}
#                                                                         (README "Optimisation")
#   simulate    results/paper/simulate/        studies/regenerate-simulate.sh
#   brake       results/paper-brake/           FINE2=1 studies/regenerate-brake.sh (the
#                                              1 mm two-pair sweep in it is long)
#   rig         results/paper-rig/             studies/regenerate-rig.sh --all
#   study       results/paper/study/           (README "Results")
#   arms        results/steel-long/study, results/alu-hub/study           (README "Your own arm")
#   methods     results/paper/optimize-methods/methods.md   studies/optimize-methods.sh  (long)
#   many-pairs  results/paper/sweep-3pair/1mm, sweep-4pair/1mm (40 shards, merged)   (long)
#
#   studies/regenerate-all.sh                     # everything
#   studies/regenerate-all.sh --quick             # without the long parts: no methods, no
#                                                 # many-pairs, brake without FINE2 (its 1 mm
#                                                 # folder and that line of timing.txt stay)
#   studies/regenerate-all.sh --only brake,rig    # the named parts only
#   studies/regenerate-all.sh --list              # the parts, in order
#
# It builds once (cargo build --release) and runs target/release/sfm-place quietly (-q);
# the scripts it calls reuse that build. Each part prints its wall time, and a table of all
# of them closes the run. Files a command writes but the repository does not keep (the 1 mm
# two-pair CSV, optimiser journals, sweep digests) are deleted, as the README blocks say.
# The summary.txt files of the three- and four-pair sweeps are notes written by hand around
# the sweep's output (command, wall time, load): they are not rewritten.
# `git diff --stat results/` afterwards shows what changed.
set -euo pipefail
cd "$(dirname "$0")/.."

parts=(sweeps optimize simulate brake rig study arms methods many-pairs)
long_parts=(methods many-pairs)
fine2=1 # the brake part's 1 mm two-pair sweep; --quick leaves it out

usage() {
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'
}

quick=0
wanted=("${parts[@]}")
while [[ $# -gt 0 ]]; do
    case $1 in
        --quick) quick=1 ;;
        --only)
            [[ $# -ge 2 ]] || {
                echo "regenerate-all.sh: --only needs a list of parts, e.g. --only sweeps,brake" >&2
                exit 2
            }
            IFS=, read -r -a wanted <<<"$2"
            for w in "${wanted[@]}"; do
                [[ " ${parts[*]} " == *" $w "* ]] || {
                    echo "regenerate-all.sh: unknown part '$w' in --only; valid parts: ${parts[*]}" >&2
                    exit 2
                }
            done
            shift
            ;;
        --list)
            printf '%s\n' "${parts[@]}"
            exit 0
            ;;
        -h | --help)
            usage
            exit 0
            ;;
        *)
            echo "regenerate-all.sh: unknown option '$1'; valid: --quick, --only PART[,PART...], --list, --help" >&2
            exit 2
            ;;
    esac
    shift
done

# The selection in the documented order; --quick drops the long parts and FINE2.
selected=()
for p in "${parts[@]}"; do
    [[ " ${wanted[*]} " == *" $p "* ]] || continue
    [[ $quick == 1 && " ${long_parts[*]} " == *" $p "* ]] && continue
    selected+=("$p")
done
if [[ $quick == 1 ]]; then fine2=0; fi
if [[ ${#selected[@]} -eq 0 ]]; then
    echo "regenerate-all.sh: no part selected (--quick leaves out: ${long_parts[*]})" >&2
    exit 2
fi

cargo build --release --quiet
bin=target/release/sfm-place
export BIN=$bin

part_sweeps() {
    "$bin" -q --out results/paper/sweep-1pair sweep --pairs 1 --step 1mm --criteria max-freq
    "$bin" -q --out results/paper/sweep-2pair sweep --pairs 2 --criteria max-freq
    "$bin" -q --out results/paper/sweep-2pair/1mm sweep --pairs 2 --step 1mm --criteria max-freq
    rm results/paper/sweep-2pair/1mm/sweep.csv # 5.5 MB, not committed
}

part_optimize() {
    "$bin" -q --out results/paper/optimize/max-freq optimize --criterion max-freq
    "$bin" -q --study studies/paper-damped.toml --out results/paper/optimize/controllability \
        optimize --criterion controllability
    "$bin" -q --out results/paper/optimize/residual-vibration optimize --criterion residual-vibration
    rm results/paper/optimize/*/optimize.journal.csv # resume data, not committed
}

part_simulate() { studies/regenerate-simulate.sh >/dev/null; }

part_brake() { FINE2=$fine2 studies/regenerate-brake.sh >/dev/null; }

part_rig() { studies/regenerate-rig.sh --all; }

part_study() { "$bin" -q --out results/paper/study study; }

part_arms() {
    "$bin" -q --study studies/steel-long.toml --out results/steel-long/study study --quick
    "$bin" -q --study studies/alu-hub.toml --out results/alu-hub/study study --quick
}

part_methods() { studies/optimize-methods.sh >/dev/null; }

part_many_pairs() {
    local d3=results/paper/sweep-3pair/1mm d4=results/paper/sweep-4pair/1mm
    "$bin" -q --out "$d3" sweep --pairs 3 --step 1mm --criteria max-freq --keep best:100 \
        --method exact
    rm "$d3/sweep.digest.json" # 0.5 MB, not committed; the two CSVs are its content
    # Four pairs: 40 shards one after another (each resumable on its own), then the merge.
    local k
    for k in $(seq 1 40); do
        "$bin" -q --out "$d4" sweep --pairs 4 --step 1mm --criteria max-freq --keep best:100 \
            --method exact --shard "$k/40"
    done
    "$bin" -q --out "$d4" merge "$d4"/sweep.shard-*-of-40.digest.json
    rm "$d4"/sweep.shard-*-of-40.* "$d4/sweep.digest.json" # 0.7 MB, not committed
}

times=()
for p in "${selected[@]}"; do
    echo "== $p"
    t0=$(date +%s)
    "part_${p//-/_}"
    t=$(($(date +%s) - t0))
    times+=("$(printf '%-11s %6d s' "$p" "$t")")
    echo "== $p: $t s"
done
echo "== wall time per part:"
printf '   %s\n' "${times[@]}"
