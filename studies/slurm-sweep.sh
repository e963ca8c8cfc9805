#!/usr/bin/env bash
# A placement sweep split over a Slurm job array, then merged.
#
# Each array task runs one slice (shard) of the candidate layouts:
#     sfm-place sweep ... --shard K/N      (K = SLURM_ARRAY_TASK_ID + 1, N = SLURM_ARRAY_TASK_COUNT)
# and writes sweep.shard-K-of-N.csv/.json into OUT. A dependent job joins them with
#     sfm-place merge OUT/sweep.shard-*-of-N.csv --out OUT
# into the sweep.csv an unsharded run writes (byte-identical), sweep.json and the plots.
#
# Submit from the project folder (the script submits the merge step itself):
#     sbatch --array=0-7 studies/slurm-sweep.sh
# Settings through the environment (sbatch --export=ALL,PAIRS=2,STEP=1mm ...):
#     STUDY   study file            (default: the embedded reference study)
#     OUT     output folder         (default: results/<study file name or paper>/sweep-slurm)
#     PAIRS   pairs per layout      (default 2)
#     STEP    grid step             (default 1mm)
#     KEEP    `all` or `best:K`: with best:K every task keeps the digest (K best layouts
#             per column, statistics, best per pair position) in
#             sweep.shard-K-of-N.digest.json instead of the full CSV, and the merge joins
#             the digests (default: empty, the sweep's own default: the full CSV up to
#             1,000,000 layouts on the grid, the best:100 digest above, e.g. three and
#             four pairs at 1 mm)
#     EXTRA   further sweep flags   (e.g. "--criteria max-freq,controllability")
#     BIN     the binary            (default target/release/sfm-place)
# A task that was killed (time limit, pre-emption) is rerun with --resume: it keeps its
# finished rows. Every task uses the CPUs Slurm gives it (rayon, SLURM_CPUS_PER_TASK).
#SBATCH --job-name=sfm-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=01:00:00
#SBATCH --output=sfm-sweep-%A_%a.log
set -euo pipefail

: "${SLURM_ARRAY_TASK_ID:?submit as a job array: sbatch --array=0-(N-1) studies/slurm-sweep.sh}"
: "${SLURM_ARRAY_TASK_COUNT:?submit as a job array}"
PAIRS=${PAIRS:-2}
STEP=${STEP:-1mm}
EXTRA=${EXTRA:-}
BIN=${BIN:-target/release/sfm-place}
# Slurm runs a spooled copy of this file; the merge step is submitted from the project's.
SCRIPT=${SCRIPT:-studies/slurm-sweep.sh}
study_args=()
name=paper
if [[ -n "${STUDY:-}" ]]; then
    study_args=(--study "$STUDY")
    name=$(basename "$STUDY" .toml)
fi
OUT=${OUT:-results/$name/sweep-slurm}
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
KEEP=${KEEP:-}
keep_args=()
if [[ -n "$KEEP" ]]; then
    keep_args=(--keep "$KEEP")
fi

if [[ "${1:-}" == "merge" ]]; then
    n=$SLURM_ARRAY_TASK_COUNT
    # The tasks wrote digests (best:K, or the default above 1,000,000 layouts) or CSVs.
    shopt -s nullglob
    files=("$OUT"/sweep.shard-*-of-"$n".digest.json)
    if [[ ${#files[@]} -eq 0 ]]; then
        files=("$OUT"/sweep.shard-*-of-"$n".csv)
    fi
    "$BIN" "${study_args[@]}" --out "$OUT" merge "${files[@]}"
    exit 0
fi

[[ -x "$BIN" ]] || { echo "build first: cargo build --release" >&2; exit 1; }
k=$((SLURM_ARRAY_TASK_ID + 1))
n=$SLURM_ARRAY_TASK_COUNT
# shellcheck disable=SC2086 # EXTRA is a list of flags
"$BIN" "${study_args[@]}" --out "$OUT" --quiet sweep --pairs "$PAIRS" --step "$STEP" \
    --shard "$k/$n" --resume "${keep_args[@]}" $EXTRA

# The first task submits the merge, to run once every task of the array has succeeded.
if [[ "$SLURM_ARRAY_TASK_ID" == "0" ]]; then
    sbatch --dependency="afterok:${SLURM_ARRAY_JOB_ID}" --job-name=sfm-sweep-merge \
        --export=ALL,SLURM_ARRAY_TASK_ID=0,SLURM_ARRAY_TASK_COUNT="$n" \
        --cpus-per-task=1 "$SCRIPT" merge
fi
