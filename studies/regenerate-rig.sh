#!/usr/bin/env bash
# The rig study (studies/paper-rig.toml) into results/paper-rig/:
#
#   simulate/<feedback>-<controller>/    full state against output feedback, each controller
#   simulate/realism/<step>/             composite: the cost of each realism step (paper κ,
#                                        block-force κ, end loss, estimator without noise,
#                                        with noise, with drive lags)
#   simulate/noise/<gauge-noise>/        composite under output feedback, gauge noise 0.1, 1, 10 µε
#   sweep-output/, sweep-state/          braked two-pair residual vibration (smc-pzt), 5 mm
#                                        (2145 layouts), output feedback and full state
#   optimize-output/, optimize-state/    J_res (smc-pzt, two pairs, PSO seed 0), both feedbacks
#   study/                               study --quick (output feedback): runs, ranks no closed-loop
#                                        stage (exit status 3, see below), keeps the rest
#
#   studies/regenerate-rig.sh            # simulate part: seconds
#   studies/regenerate-rig.sh --all      # also the sweeps, optimize and study --quick
#                                        # (minutes; wall times in results/paper-rig/timing.txt)
#
# The sweeps and the optimiser use smc-pzt: the composite law with the paper LQR weights
# misses limits.max_final_error with the brake on this study (0.017 rad at the lock) and
# its after-stop loop is marginal, so every composite row would be flagged.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/sfm-place
study=studies/paper-rig.toml
out=results/paper-rig
mkdir -p "$out/simulate"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

for fb in state output; do
    for c in smc smc-pzt composite; do
        "$bin" simulate -q --study "$study" --feedback "$fb" --controller "$c" \
            --out "$out/simulate/$fb-$c"
    done
done

# Realism steps (composite): each study differs from the previous by one change.
variant() { # name, sed expressions...
    local name=$1
    shift
    sed "$@" "$study" >"$tmp/$name.toml"
    "$bin" simulate -q --study "$tmp/$name.toml" --controller composite \
        --out "$out/simulate/realism/$name"
}
ideal=(-e 's/^motor_bandwidth = .*/motor_bandwidth = 0.0/'
       -e 's/^amplifier_bandwidth = .*/amplifier_bandwidth = 0.0/'
       -e 's/^slew_rate = .*/slew_rate = 0.0/')
exact=(-e 's/^encoder_counts = .*/encoder_counts = 0.0/'
       -e 's/^encoder_noise = .*/encoder_noise = 1e-6/'
       -e 's/^gauge_noise = .*/gauge_noise = 1e-7/')
no_loss=(-e 's/^end_loss = .*/end_loss = 0.0/')
variant 1-state-paper-kappa "${ideal[@]}" "${no_loss[@]}" -e 's/^feedback = .*/feedback = "state"/' \
    -e 's/^kappa_model = .*/kappa_model = "paper"/'
variant 2-state-block-kappa "${ideal[@]}" "${no_loss[@]}" -e 's/^feedback = .*/feedback = "state"/'
variant 2b-state-end-loss "${ideal[@]}" -e 's/^feedback = .*/feedback = "state"/'
variant 3-estimator-exact "${ideal[@]}" "${exact[@]}"
variant 4-estimator-noise "${ideal[@]}"
variant 5-drive-lags -e 's/^x = y//'

for g in 1e-7 1e-6 1e-5; do
    sed "${ideal[@]}" -e "s/^gauge_noise = .*/gauge_noise = $g/" "$study" >"$tmp/noise-$g.toml"
    "$bin" simulate -q --study "$tmp/noise-$g.toml" --controller composite \
        --out "$out/simulate/noise/$g"
done

if [[ "${1:-}" == "--all" ]]; then
    timing="$out/timing.txt"
    : >"$timing"
    run() { # run <label> <args…>: the command with its wall time appended to timing.txt
        local label=$1
        shift
        local t0 t1
        t0=$(date +%s.%N)
        "$bin" -q "$@"
        t1=$(date +%s.%N)
        printf '%-18s %8.1f s   %s\n' "$label" "$(echo "$t1 - $t0" | bc)" "$*" | tee -a "$timing"
    }
    echo "load before the runs: $(uptime)" >>"$timing"
    for fb in output state; do
        run "sweep-$fb" sweep --study "$study" --pairs 2 --step 0.005 --criteria j_res \
            --controller smc-pzt --feedback "$fb" --no-mac --out "$out/sweep-$fb"
        # The frequency maps are those of the reference study (results/paper/sweep-2pair).
        rm -f "$out/sweep-$fb/sweep_f1.png" "$out/sweep-$fb/sweep_f2.png"
        run "optimize-$fb" optimize --study "$study" --criterion residual-vibration --pairs 2 \
            --controller smc-pzt --method pso --seed 0 --feedback "$fb" --out "$out/optimize-$fb"
        rm -f "$out/optimize-$fb/optimize.journal.csv" "$out/optimize-$fb/optimize.png"
    done
    # study --quick: its two-pair closed-loop maps use the composite law (paper LQR
    # weights), which is flagged at every layout with the brake (after-stop radius
    # 1 + 3.4e-9, final error 0.017 rad > limits.max_final_error); the study carries on with
    # the stages that can rank, lists the others in report.md and summary.json, and exits 3.
    status=0
    run study study --study "$study" --quick --out "$out/study" || status=$?
    if [[ $status -ne 0 && $status -ne 3 ]]; then
        echo "study --quick: failed with exit status $status" >&2
        exit "$status"
    fi
    echo "load after the runs: $(uptime)" >>"$timing"
fi
