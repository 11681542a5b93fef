#!/usr/bin/env bash
# Reproduces docs/results.md: both bundled models, each in both sketch modes, against all of
# the held-out Fusion 360 test parts (the main reference) and the DeepCAD samples, with the
# resample and random-boxes baselines built from the Fusion 360 train split; then the sampler
# comparison on the validation split, the box layouts, every benchmark, and the diagnostics of
# docs/results.md#where-the-gap-is.
#   FUSION360=DIR bash scripts/results.sh     # where the Fusion 360 Gallery parts are
# Outputs go under out/results/. Every step that already has its output is kept (generation
# resumes), so a rerun only redoes what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
R=.venv/bin/recad
OUT=out/results
FUSION360=${FUSION360:-../shared/data/fusion360_build123d}
COUNT=${COUNT:-5700}   # generated parts per row, so that each run draws its own PER_RUN of them:
PER_RUN=${PER_RUN:-1900}  # at least 3x the 633 test parts (one seed's 1,900 alone hide the spread between sets)
# STEPS: sketch PNDM steps of the table's rows (unset: recad's default; the sampler table compares them)
steps=(${STEPS:+--steps "$STEPS"})
BREP=${BREP:-300}      # Valid (B-rep) from the first BREP parts of each row (about 0.1 s a part)
mkdir -p "$OUT"
[ -f data/fusion360/import_report.json ] || "$R" data import-fusion360 "$FUSION360" --out data/fusion360 --workers 2
refs=(--reference "Fusion 360 test=data/fusion360/test")
if [ -d ../shared/data/deepcad_samples ]; then
    [ -d data/deepcad ] || "$R" data import-deepcad ../shared/data/deepcad_samples --out data/deepcad
    refs+=(--reference "DeepCAD samples=data/deepcad")
fi
rows=()
for model in fusion360 procedural; do
    for mode in retrieval contour; do
        "$R" generate --model "$model" --mode "$mode" --count "$COUNT" --seed 0 "${steps[@]}" \
            --format json --out "$OUT/$model-$mode" --resume
        rows+=(--generated "$model, $mode=$OUT/$model-$mode")
    done
done
# the one-piece share without the rule
"$R" generate --model fusion360 --allow-pieces --count "$COUNT" --seed 0 "${steps[@]}" --format json \
    --out "$OUT/fusion360-pieces" --resume
rows+=(--generated "fusion360, retrieval, --allow-pieces=$OUT/fusion360-pieces")
"$R" evaluate "${rows[@]}" "${refs[@]}" --train data/fusion360/train --baselines --n-gen "$PER_RUN" \
    --brep-limit "$BREP" --json "$OUT/table.json" | tee "$OUT/table.txt"
"$R" bench samplers --model fusion360 --reference data/fusion360/val --count 128 --runs 2 \
    --json "$OUT/samplers.json" --markdown "$OUT/samplers.md" | tee "$OUT/samplers.txt"
for layout in table chair shelf; do
    "$R" generate --model fusion360 --boxes "examples/${layout}_boxes.json" --count 16 --seed 0 --format json --out "$OUT/$layout" --resume
done
"$R" bench all --json "$OUT/bench.json" | tee "$OUT/bench.txt"
.venv/bin/python scripts/diagnose_stages.py pieces --count 400 | tee "$OUT/pieces-causes.txt"
[ -f "$OUT/real-boxes/001899.recad.json" ] || \
    .venv/bin/python scripts/diagnose_stages.py real-boxes --train data/fusion360/train --out "$OUT/real-boxes" --count 1900
"$R" evaluate --generated "real boxes, fusion360 sketches=$OUT/real-boxes" --reference "Fusion 360 test=data/fusion360/test" \
    --brep-limit "$BREP" --json "$OUT/real-boxes.json" | tee "$OUT/real-boxes.txt"
for turn in "" --rotate; do  # completing the first box of each validation part, as drawn and turned
    [ -d "$OUT/completion$turn/completed" ] || \
        .venv/bin/python scripts/diagnose_stages.py completion --reference data/fusion360/val --out "$OUT/completion$turn" $turn
    "$R" evaluate --generated "completed${turn:+, turned}=$OUT/completion$turn/completed" --reference "val${turn:+, turned}=$OUT/completion$turn/reference" \
        --brep-limit 1 | tee "$OUT/completion$turn.txt"
done
"$R" preview "$OUT/fusion360-retrieval" --out docs/results-gallery.png --count 24 --columns 12 --size 128 --seed 1
