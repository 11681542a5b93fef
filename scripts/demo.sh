#!/usr/bin/env bash
# The main job, on the bundled model: builds the Blender extension zips (one per platform), then
# - in Blender (the bpy module, through the extension's batch command): 20 parts from noise
#   and 4 tables filling the box layout examples/table_boxes.json (centimetres), each with
#   meshes, a .blend of the results, summary.json and a Workbench preview picture;
# - with the core alone (`recad`): 24 parts and 8 tables, meshes and CPU previews.
# Everything goes under out/demo/ (and the zip under dist/).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
rm -rf out/demo
.venv/bin/python scripts/build_extension.py --out dist
.venv/bin/python -m recad_blender generate --count 20 --seed 0 --out out/demo/blender_random
.venv/bin/python -m recad_blender generate --boxes examples/table_boxes.json --count 4 --seed 0 \
    --out out/demo/blender_tables
.venv/bin/recad generate --count 24 --seed 0 --out out/demo/random --format stl
.venv/bin/recad preview out/demo/random --out out/demo/random.png --count 24 --columns 6
.venv/bin/recad generate --count 8 --seed 0 --boxes examples/table_boxes.json --out out/demo/tables --format stl
.venv/bin/recad preview out/demo/tables --out out/demo/tables.png --count 8 --columns 4
echo "previews: out/demo/blender_random/preview.png out/demo/blender_tables/preview.png" \
     "out/demo/random.png out/demo/tables.png"
