#!/usr/bin/env bash
# The closed-loop design study of issue 4 on the reference arm (pairs at 0 and 0.255 m,
# default scenario of docs/simulation.md#scenario): smc, smc-pzt, and composite for each LQR
# preset (paper, bryson) and fast design (decoupled, coupled), with the plant simulated on 2
# and on 3 modes (the controller always uses 2). Regenerates results/paper/simulate/:
#
#   plant<N>/<variant>/simulation.{csv,json}, study.resolved.toml   one run each (CSV cut
#                                                                    to 200 rows by --rows)
#   figure/   composite (bryson, coupled) against smc, 2 plant modes: simulation.png,
#             simulation.csv, simulation_compare.csv, simulation.json
#   summary.md  the metrics table (Markdown), built from the simulation.json files
#
# and the same runs (plant<N>/ and summary.md, no figure) with the block-force κ into
# results/paper/simulate-block-kappa/: studies/paper.toml with kappa_model = "block-force"
# and no rate_gain (so the derived 3000 κ_paper/κ = 1374 V s/rad, the published loop gain).
#
#   studies/regenerate-simulate.sh        # a few seconds
#
# Needs bash and python3 (for the table only).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/sfm-place
out=results/paper/simulate
block=results/paper/simulate-block-kappa
rm -rf "$out" "$block"
mkdir -p "$out" "$block"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed -e 's/^kappa_model = .*/kappa_model = "block-force"/' -e '/^rate_gain = /d' \
    studies/paper.toml >"$tmp/paper-block-kappa.toml"

variants=(
    "smc"
    "smc-pzt"
    "composite paper decoupled"
    "composite paper coupled"
    "composite bryson decoupled"
    "composite bryson coupled"
)
for run_set in "studies/paper.toml $out" "$tmp/paper-block-kappa.toml $block"; do
read -r study dir <<<"$run_set"
for n in 2 3; do
    for v in "${variants[@]}"; do
        read -r controller preset design <<<"$v"
        name=$controller
        flags=(--controller "$controller" --plant-modes "$n" --rows 200)
        if [[ -n ${preset:-} ]]; then
            name="$controller-$preset-$design"
            flags+=(--preset "$preset" --fast-design "$design")
        fi
        "$bin" --study "$study" --out "$dir/plant$n/$name" -q simulate "${flags[@]}"
        rm "$dir/plant$n/$name/simulation.png"
    done
done
done
"$bin" --study studies/paper.toml --out "$out/figure" -q simulate --controller composite \
    --preset bryson --fast-design coupled --compare smc --rows 500

summary() {
python3 - "$1" <<'EOF'
import json, os, sys
out = sys.argv[1]
order = ["smc", "smc-pzt", "composite-paper-decoupled", "composite-paper-coupled",
         "composite-bryson-decoupled", "composite-bryson-coupled"]
print("| plant modes | controller | final error (mrad) | RMS error (mrad) | chatter (%) "
      "| saturation (%) | J_vib (J s) | J_res (J s) | J_res / smc | residual tip (mm) "
      "| settling (s) | peak τ (N m) | peak U (V) | loop spectral radius |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for n in (2, 3):
    runs = {v: json.load(open(os.path.join(out, f"plant{n}", v, "simulation.json")))
            for v in order}
    smc = runs["smc"]["metrics"]["j_res"]
    for v in order:
        d = runs[v]
        m = d["metrics"]
        name = v if d["controller"] != "composite" else \
            f"composite ({d['preset']}, {d['fast_design']})"
        print(f"| {n} | {name} | {1e3 * m['final_error_rad']:.3g} "
              f"| {1e3 * m['rms_error_rad']:.3g} | {100 * m['chatter_fraction']:.1f} "
              f"| {100 * m['saturation_fraction']:.1f} | {m['j_vib']:.3e} "
              f"| {m['j_res']:.3e} | {m['j_res'] / smc:.2f} "
              f"| {1e3 * m['residual_tip_m']:.2f} | {m['settling_time_s']:.3f} "
              f"| {m['peak_torque_nm']:.3f} | {m['peak_voltage_v']:.3g} "
              f"| {d['loop_spectral_radius']:.5f} |")
EOF
}
summary "$out" >"$out/summary.md"
summary "$block" >"$block/summary.md"
echo "wrote $out and $block (tables in summary.md)"
