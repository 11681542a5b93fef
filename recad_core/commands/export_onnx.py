"""`recad export onnx`: a pipeline folder's networks as the ONNX graphs the onnx backend runs
(`generation.networks.onnx_export`), written into its `onnx/` and listed in its index with
the checksums of the weights they came from. Needs torch (it reads the safetensors)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..extras import require
from ..generation import bundled
from .shared import UsageError, add_model_choice, model_name


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("onnx", help="write the ONNX graphs the onnx backend runs into the pipeline folder's "
                                         "onnx/ (the same torch writes the same bytes)")
    add_model_choice(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    require("torch", "recad export onnx")
    from ..generation.networks.onnx_export import export_onnx

    name = model_name(args)
    root = bundled.model(name).folder if name is not None else Path(args.weights)
    if not root.is_dir():
        raise UsageError(f"{root}: no such pipeline folder")
    for graph, entry in export_onnx(root).items():
        size = (root / entry["file"]).stat().st_size
        print(f"{graph}: {root / entry['file']} ({size / 2**20:.2f} MiB) from {entry['source']}")
    print(f"listed in {root / bundled.INDEX_FILE}")
    return 0
