"""Every default value in one place: argparse, the Blender preferences and the functions'
keyword defaults all read them from here, so a default is changed once."""

from __future__ import annotations

# --- sampling (recad generate / interpolate / evaluate --generate, Blender preferences) ------
STEPS = 25
SAMPLER = "pndm"
MODE = "retrieval"
BATCH_SIZE = 256
DEVICE = "cpu"
SEED = 0

# --- output ----------------------------------------------------------------------------------
MESH_FORMAT = "stl"
