#!/usr/bin/env bash
# Real animal tracks: ingest the two public Movebank datasets (data/README.md says where to get them), fit the four
# movement models to each, evaluate the rule-based baseline on replayed held-out tracks, and time the pipeline.
# Writes results/data/ and results/bench/data.json (the README's "Real animal tracks" numbers); processed episodes
# go to data/processed/. MOVEBANK=FOLDER names the folder holding the two CSVs (default ../shared/data/movebank,
# beside the checkout): MOVEBANK=~/movebank bash scripts/real_tracks.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export OMP_NUM_THREADS=1
PY=.venv/bin/python
MB=${MOVEBANK:-../shared/data/movebank}
if [ ! -f "$MB/pigeons_nagy2010_1hz.csv.gz" ] || [ ! -f "$MB/bats_omara2021_cc0.csv.gz" ]; then
  echo "real_tracks: the two Movebank CSVs are not in $MB: set MOVEBANK to their folder (data/README.md)" >&2
  exit 2
fi

# Pigeons: 1 Hz flights 'ff1_A' = flight ff1 of bird A; the bird is the individual of the train/test split.
# Perched fixes are dropped by the data README's rule (landed: moved less than 50 m within 10 s on either side).
$PY -m wildsim.data.ingest "$MB/pigeons_nagy2010_1hz.csv.gz" --out data/processed/pigeons --individual-regex '_(.+)$' \
  --set drop_stationary_m=50 drop_stationary_s=10
cp data/processed/pigeons/summary.md results/data/pigeons/summary.md
$PY -m wildsim.data.fit data/processed/pigeons --out wildsim/species/pigeon_fitted.json \
  --report results/data/pigeons/fit.md --compare pigeon
$PY -m eval.evaluate --policy baseline --animals replay:data/processed/pigeons:test --episodes 100 \
  --out results/data/pigeons/baseline_replay_test

# Bats: ~30 s fixes, so gaps are split at 45 s (1.5 sampling intervals) and POIs are clustered within 100 m.
$PY -m wildsim.data.ingest "$MB/bats_omara2021_cc0.csv.gz" --out data/processed/bats --set max_gap_s=45
cp data/processed/bats/summary.md results/data/bats/summary.md
$PY -m wildsim.data.fit data/processed/bats --out results/data/bats/bat_fitted.json --report results/data/bats/fit.md \
  --set poi_eps_m=100
$PY -m eval.evaluate --policy baseline --animals replay:data/processed/bats:test --episodes 100 \
  --out results/data/bats/baseline_replay_test

# Timings: ingest + segment the 480,820-row pigeon file (median of 3), fit + score all four models.
$PY -m wildsim.data.bench "$MB/pigeons_nagy2010_1hz.csv.gz" --individual-regex '_(.+)$' \
  --set drop_stationary_m=50 drop_stationary_s=10 --out results/bench/data.json
