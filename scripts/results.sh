#!/usr/bin/env bash
# Reproduces the README's Results section on the bundled model: the held-out reference set,
# 10,000 models in each sketch mode, the Table-1-style evaluation (with the two baselines,
# against the held-out synthetic parts and, when ../shared has them, the real DeepCAD
# samples), every benchmark, and the gallery picture. Outputs go under out/results/.
# Every step that already has its output is kept (generation resumes), so a rerun only
# redoes what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
R=.venv/bin/recad
OUT=out/results
mkdir -p "$OUT"
[ -d data/synth ] || "$R" data synth --count 20000 --seed 0 --out data/synth --workers 2   # the training set
[ -d data/reference ] || "$R" data synth --count 2500 --seed 1 --out data/reference --workers 2
refs=(--reference "synthetic held-out=data/reference")
if [ -d ../shared/data/deepcad_samples ]; then
    [ -d data/deepcad ] || "$R" data import-deepcad ../shared/data/deepcad_samples --out data/deepcad
    refs+=(--reference "DeepCAD samples=data/deepcad")
fi
"$R" generate --count 10000 --seed 0 --steps 10 --format json --out "$OUT/recad" --resume
"$R" generate --count 10000 --seed 0 --steps 10 --mode contour --format json --out "$OUT/recad-contour" --resume
"$R" evaluate --generated "RECAD retrieval=$OUT/recad" --generated "RECAD contour=$OUT/recad-contour" \
    "${refs[@]}" --train data/synth --baselines --json "$OUT/table.json" | tee "$OUT/table.txt"
"$R" evaluate --generated "RECAD retrieval=$OUT/recad" --reference "synthetic held-out=data/reference" \
    --n-gen 1000 --n-ref 500 --runs 1 --exact --json "$OUT/agreement-exact.json"
"$R" evaluate --generated "RECAD retrieval=$OUT/recad" --reference "synthetic held-out=data/reference" \
    --n-gen 1000 --n-ref 500 --runs 1 --json "$OUT/agreement-default.json"
"$R" bench all --json "$OUT/bench.json" | tee "$OUT/bench.txt"
"$R" preview "$OUT/recad" --out docs/results-gallery.png --count 24 --columns 12 --size 128 --seed 1
