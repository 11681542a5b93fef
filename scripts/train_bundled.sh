#!/usr/bin/env bash
# Train the bundled model from nothing, in one go (on the project's 2-core CPU: see
# docs/model.md for the time it took), and install its weights into recad_core/weights/.
#   bash scripts/train_bundled.sh              # CPU, the bundled recipe
#   DEVICE=cuda bash scripts/train_bundled.sh  # the same run on a GPU
# The recipe (steps, batch sizes, learning rate, n_max) is `recad train`'s defaults
# (recad_core/defaults.py, TRAIN_*); VAE_STEPS, BOX_STEPS or SKETCH_STEPS override one stage.
# Every stage checkpoints and resumes: re-running after an interruption continues.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
DEVICE=${DEVICE:-cpu}
DATA=${DATA:-data/synth}
RUN=${RUN:-data/bundled/run}
SEED=${SEED:-0}
COUNT=${COUNT:-20000}
WEIGHTS=${WEIGHTS:-recad_core/weights}
recad=.venv/bin/recad
common=(--data "$DATA" --out "$RUN" --seed "$SEED" --device "$DEVICE")
start=$(date +%s)
[ -f "$DATA/synth_report.json" ] || $recad data synth --count "$COUNT" --seed "$SEED" --out "$DATA" --workers 2
$recad train vae "${common[@]}" ${VAE_STEPS:+--steps "$VAE_STEPS"}
$recad train boxes "${common[@]}" ${BOX_STEPS:+--steps "$BOX_STEPS"}
$recad train sketches "${common[@]}" ${SKETCH_STEPS:+--steps "$SKETCH_STEPS"}
$recad train retrieval "${common[@]}"
# the last stage wrote the pipeline index: RUN is a complete pipeline folder
rm -rf "$WEIGHTS"
mkdir -p "$WEIGHTS"
cp -r "$RUN/vae" "$RUN/box_denoiser" "$RUN/sketch_denoiser" "$RUN/scheduler" "$RUN/retrieval" \
    "$RUN/recad_pipeline.json" "$WEIGHTS/"
echo "model installed in $WEIGHTS ($(du -sh "$WEIGHTS" | cut -f1)); $(( $(date +%s) - start )) s in all"
