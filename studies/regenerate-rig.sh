#!/usr/bin/env bash
# The rig study (studies/paper-rig.toml) into results/paper-rig/:
#
#   simulate/<feedback>-<controller>/    full state against output feedback, each controller
#   simulate/realism/<step>/             composite: the cost of each realism step (paper κ,
#                                        block-force κ, estimator without noise, with noise,
#                                        with drive lags)
#   simulate/noise/<gauge-noise>/        composite under output feedback, gauge noise 0.1, 1, 10 µε
#   sweep/                               braked two-pair residual vibration, output feedback, 5 mm
#   optimize/                            J_res under output feedback
#   study/                               study --quick
#
#   studies/regenerate-rig.sh            # simulate part: seconds
#   studies/regenerate-rig.sh --all      # also sweep, optimize and study --quick (long)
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
variant 1-state-paper-kappa "${ideal[@]}" -e 's/^feedback = .*/feedback = "state"/' \
    -e 's/^kappa_model = .*/kappa_model = "paper"/' -e 's/^rate_gain = .*/rate_gain = 3000.0/'
variant 2-state-block-kappa "${ideal[@]}" -e 's/^feedback = .*/feedback = "state"/'
variant 3-estimator-exact "${ideal[@]}" "${exact[@]}"
variant 4-estimator-noise "${ideal[@]}"
variant 5-drive-lags -e 's/^x = y//'

for g in 1e-7 1e-6 1e-5; do
    variant "noise-$g" "${ideal[@]}" -e "s/^gauge_noise = .*/gauge_noise = $g/"
done

if [[ "${1:-}" == "--all" ]]; then
    "$bin" sweep -q --study "$study" --pairs 2 --step 0.005 --criteria j_res \
        --feedback output --out "$out/sweep"
    "$bin" optimize -q --study "$study" --feedback output --out "$out/optimize"
    "$bin" study -q --study "$study" --quick --out "$out/study"
fi
