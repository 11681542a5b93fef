#!/usr/bin/env bash
# Train the bundled models from nothing, in one go, and install their weights into
# recad_core/weights/<name>/ (on the project's 2-core CPU: docs/model.md gives the time each
# stage took).
#   bash scripts/train_bundled.sh                      # both: procedural, then fusion360
#   bash scripts/train_bundled.sh fusion360            # one of them
#   FUSION360=DIR bash scripts/train_bundled.sh        # where the Fusion 360 Gallery parts are
#   DEVICE=cuda bash scripts/train_bundled.sh          # the same run on a GPU
# procedural trains on 20,000 synthesized parts (`recad data synth`); fusion360 on the train
# split of the Fusion 360 Gallery parts as build123d scripts (`recad data import-fusion360`,
# default FUSION360=../shared/data/fusion360_build123d; docs/fusion360.md says where the public
# data lives), with --one-piece-only, and --augment for every stage but the boxes (the box
# stage learns the orientations designers draw in: docs/model.md). The fusion360 weights are non-commercial
# research only, like the data (recad_core/weights/fusion360/LICENSE).
# The recipe (steps, batch sizes, learning rate, n_max) is `recad train`'s defaults
# (recad_core/defaults.py, TRAIN_*); VAE_STEPS, BOX_STEPS or SKETCH_STEPS override one stage.
# Every stage checkpoints and resumes: re-running after an interruption continues.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
DEVICE=${DEVICE:-cpu}
SEED=${SEED:-0}
COUNT=${COUNT:-20000}
FUSION360=${FUSION360:-../shared/data/fusion360_build123d}
recad=.venv/bin/recad
models=("$@")
[ ${#models[@]} -gt 0 ] || models=(procedural fusion360)

train_model() {  # NAME DATA SKETCH_FLAGS [recad train flags...]: SKETCH_FLAGS for all but boxes
    local name=$1 data=$2 run=data/bundled/$1 weights=recad_core/weights/$1 began
    local sketch=($3)
    shift 3
    began=$(date +%s)
    local common=(--data "$data" --out "$run" --seed "$SEED" --device "$DEVICE" "$@")
    $recad train vae "${common[@]}" "${sketch[@]}" ${VAE_STEPS:+--steps "$VAE_STEPS"}
    $recad train boxes "${common[@]}" ${BOX_STEPS:+--steps "$BOX_STEPS"}
    $recad train sketches "${common[@]}" "${sketch[@]}" ${SKETCH_STEPS:+--steps "$SKETCH_STEPS"}
    $recad train retrieval "${common[@]}" "${sketch[@]}"
    # the last stage wrote the pipeline index and the ONNX graphs: RUN is a complete pipeline
    # folder; the weights folder keeps its licence files
    mkdir -p "$weights"
    rm -rf "$weights"/{vae,box_denoiser,sketch_denoiser,scheduler,retrieval,onnx,recad_pipeline.json}
    cp -r "$run/vae" "$run/box_denoiser" "$run/sketch_denoiser" "$run/scheduler" "$run/retrieval" "$run/onnx" \
        "$run/recad_pipeline.json" "$weights/"
    echo "$name installed in $weights ($(du -sh "$weights" | cut -f1)); $(( $(date +%s) - began )) s of training"
}

for name in "${models[@]}"; do
    began=$(date +%s)
    case $name in
        procedural)
            [ -f data/synth/synth_report.json ] || \
                $recad data synth --count "$COUNT" --seed "$SEED" --out data/synth --workers 2
            # trained before contact maps, moving averages and item frames existed;
            # --no-contact-maps, --no-ema and --no-item-frames reproduce its weights
            train_model procedural data/synth "" --no-contact-maps --no-ema --no-item-frames ;;
        fusion360)
            if [ ! -f data/fusion360/import_report.json ]; then
                if [ ! -d "$FUSION360" ]; then
                    echo "no Fusion 360 Gallery parts at $FUSION360: set FUSION360=DIR (see docs/fusion360.md)" >&2
                    exit 2
                fi
                $recad data import-fusion360 "$FUSION360" --out data/fusion360 --workers 2
            fi
            train_model fusion360 data/fusion360/train "--augment" --one-piece-only ;;
        *) echo "unknown model $name: procedural or fusion360" >&2; exit 2 ;;
    esac
    echo "$name: $(( $(date +%s) - began )) s in all, data included"
done
