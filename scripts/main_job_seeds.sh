#!/usr/bin/env bash
# Does the main job's result hold on any machine? Its PPO (python -m eval.main: CRW, the paper's 2 M steps) trained
# with five training seeds and two torch thread counts (all CPUs and one: a different order of float operations,
# as on another CPU), each evaluated against the rule-based baseline on the main job's 100 CRW episodes (seeds
# 42..141) with the paired test: <OUT>/compare.md. Runs go to <RUNS>/s<seed>-threads<n>/ (a finished one is reused,
# a killed one resumed). Under another CPU's SIMD kernels: scripts/simd.sh avx2 scripts/main_job_seeds.sh.
#
#   OUT=results/main/seeds RUNS=runs/main-seeds bash scripts/main_job_seeds.sh   # the committed table
set -euo pipefail
cd "$(dirname "$0")/.."
PY=.venv/bin/python
OUT=${OUT:-outputs/main-seeds}
RUNS=${RUNS:-runs/main-seeds}
SEEDS=${SEEDS:-1 2 3 4 5}
THREADS=${THREADS:-0 1}
specs=()
for s in $SEEDS; do
  for t in $THREADS; do
    run=$RUNS/s$s-threads$t
    if [ -f "$run/summary.json" ]; then
      echo "main_job_seeds: reusing $run"
    elif [ -f "$run/config.json" ]; then
      $PY -m train.ppo --resume "$run" --no-progress
    else
      $PY -m train.ppo --behaviour crw --total-steps 2000000 --seed "$s" --threads "$t" --out "$run" --no-progress
    fi
    specs+=("s$s-threads$t=$run")
  done
done
$PY -m eval.evaluate --compare baseline "${specs[@]}" --preset paper-single --behaviour crw --episodes 100 \
  --out "$OUT"
