"""`recad mesh`: build models and write the valid ones as mesh files (see `batch.mesh`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..geometry.formats import Front
from ..geometry.solid import LoopSource
from .shared import add_format_option, model_paths, output_dir


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("mesh", help="build models and write mesh (or STEP) files")
    p.add_argument("input", metavar="INPUT", help="a *.recad.json file or a dataset directory")
    p.add_argument("--out", required=True, metavar="DIR", help="where <id>.<format> and summary.json go")
    add_format_option(p, Front.MESH, required=True)
    p.add_argument("--denormalize", action="store_true",
                   help="write in source units (the model's normalization) instead of [-1, 1]")
    p.add_argument("--source", choices=[s.value for s in LoopSource], default=LoopSource.AUTO.value,
                   help="auto: vector profiles where present; contour: always from the rasters")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..batch.mesh import format_summary, run_mesh

    paths = model_paths(args.input)
    out = output_dir(args.out)
    summary = run_mesh(paths, out, fmt=args.format, source=LoopSource(args.source), denormalize=args.denormalize,
                       progress=Path(args.input).is_dir(), described_input=str(args.input))
    sys.stdout.write(format_summary(summary, out))
    return 0
