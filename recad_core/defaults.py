"""Every default value in one place: argparse, the Blender preferences and the functions'
keyword defaults all read them from here, so a default is changed once."""

from __future__ import annotations

# --- sampling (recad generate / interpolate / evaluate --generate, Blender preferences) ------
#: The sketch stage's PNDM steps: 10 matched 25 within the run-to-run spread on the Fusion 360
#: validation split (docs/benchmarks.md#samplers), and 8 matched 10 there with a lower MMD on
#: two generated sets, for a fifth fewer sketch network calls (docs/results.md#sketch-sampling-steps).
STEPS = 8
#: The box stage's own steps: at 10 its layouts were measurably further from real ones than at
#: 30, which takes about 15% longer per part from noise than 10 (docs/results.md#box-sampling-steps,
#: docs/benchmarks.md#generation).
BOX_STEPS = 30
SAMPLER = "pndm"
MODE = "retrieval"
BATCH_SIZE = 256
DEVICE = "cpu"
#: What runs the networks (generation/backend.py): auto is ONNX Runtime on the CPU, which needs
#: no torch and gives the same parts (the bundled models ship their ONNX graphs), and torch on CUDA.
BACKEND = "auto"
SEED = 0
#: Candidates drawn for one model before it counts as invalid with its last reason (the
#: one-piece rule draws again when a candidate falls into pieces or leaves its box unfilled).
MAX_CANDIDATES = 8
#: The rule is on unless a run allows pieces (recad generate --allow-pieces).
ALLOW_PIECES = False
#: How far, per sampling step, the box stage pulls union boxes that do not touch towards each
#: other (recad_core/connect.py; above 0 a part in pieces may also take other near
#: sketches; 0 turns both off). All the way: on the Fusion 360 validation split it
#: drops fewer candidates in pieces at the same MMD (docs/results.md).
CONNECT = 1.0
#: Sampled boxes within this of a larger box's axis (normalized units) are moved onto it
#: (recad_core/generation/align.py; 0 turns it off). 0.05: on the Fusion 360 validation split
#: the coaxial share rose from 28% to 46% of multi-extrusion parts (real: 61%), JSD fell and MMD
#: held (docs/results.md); 0.1 moved MMD the wrong way.
ALIGN = 0.05

#: Without --workers, `recad generate` on the CPU samples a run of at least this many models in
#: one worker process per CPU (recad_core/batch/processes.py; no more than it has batches), and
#: a smaller one in its own process, where starting the workers would cost more than they save.
PARALLEL_FROM = 512

# --- the bundled model (recad generate --model, the Blender Model preference; recad_core/bundled.py) ---
MODEL = "fusion360"
#: Why MODEL is the default, said in `recad generate --help`, `recad models`, the README and
#: the Blender preference: one sentence.
MODEL_REASON = ("it measures better than procedural against the held-out Fusion 360 test parts "
                "(docs/results.md)")

# --- output ----------------------------------------------------------------------------------
#: Models a generate command makes (recad generate, the Blender batch command) unless --count says.
COUNT = 1
MESH_FORMAT = "stl"

# --- recad interpolate -----------------------------------------------------------------------
INTERPOLATE_FRAMES = 8
#: Frames show the decoded rasters' own contours (retrieval would snap to training sketches).
INTERPOLATE_MODE = "contour"

# --- recad data synth / stats / compare, recad preview ---------------------------------------
SYNTH_MAX_EXTRUSIONS = 6
SYNTH_WORKERS = 1
COMPARE_TOLERANCE = 0.10
PREVIEW_COUNT = 16
PREVIEW_COLUMNS = 8
PREVIEW_SIZE = 160

# --- recad data import-fusion360 -------------------------------------------------------------
FUSION_SPLIT_FRACTIONS = (0.8, 0.1, 0.1)
FUSION_WORKERS = 2

# --- recad evaluate (HNC-CAD's eval_cad.py protocol) -----------------------------------------
EVAL_POINTS = 2000
EVAL_N_REF = 2500
EVAL_RUNS = 3
#: Exact Chamfer pairs per row and column of the estimate search (the CPU default).
EVAL_CANDIDATES = 4
EVAL_GENERATE_OUT = "out/evaluate-generated"

# --- recad bench -----------------------------------------------------------------------------
BENCH_GEOMETRY_COUNT = 100
BENCH_SYNTH_COUNT = 2000
BENCH_GENERATE_COUNT = 256
#: PNDM step counts of the speed/quality table.
BENCH_STEPS = (10, 25, 50)
BENCH_EVALUATE_COUNT = 10000

# --- recad train: the recipe the bundled model was trained with (scripts/train_bundled.sh) ---
TRAIN_STEPS = {"vae": 1200, "boxes": 4000, "sketches": 2000}
TRAIN_BATCH = {"vae": 64, "boxes": 256, "sketches": 64}
TRAIN_LR = 5e-4  # AdamW, the paper's
TRAIN_KL_WEIGHT = 1e-6
#: Which stages save a moving average of their weights (training/loop.py), and its shape:
#: warm-up power 3/4 (diffusers' advice for runs of under 10k steps), at most 0.999.
TRAIN_EMA = {"vae": False, "boxes": True, "sketches": True}
TRAIN_EMA_POWER = 0.75
TRAIN_EMA_MAX_DECAY = 0.999
#: New sketch denoisers see where the other boxes meet their face (models/contact_maps.py).
TRAIN_CONTACT_MAPS = True
#: New sketch denoisers see one frame per extrusion, not N_max slots with padding copies, so a
#: part pays for the extrusions it has (models/sketch_denoiser.py).
TRAIN_ITEM_FRAMES = True
#: The coordinates new box denoisers denoise (generation/encoding.py, BOX_SPACES).
TRAIN_BOX_SPACE = "corners"
#: Whether new box denoisers see each box in its sketch frame (u, v, normal) or in world axes.
TRAIN_LOCAL_FRAMES = False
N_MAX = 6
CHECKPOINT_EVERY = 500
RETRIEVAL_MAX_ENTRIES = 8192
