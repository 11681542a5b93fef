"""`recad bench geometry`: models per second from CADModel to a checked mesh."""

from __future__ import annotations

import argparse

from .. import defaults
from .shared import UsageError, add_json_option, model_paths, positive_int, write_json


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("geometry", help="models per second from CADModel to a checked mesh")
    origin = p.add_mutually_exclusive_group()
    origin.add_argument("--data", metavar="DIR", help="time this dataset instead of the procedural set")
    origin.add_argument("--seed", type=int, metavar="S", help=f"synthetic models' seed (default {defaults.SEED})")
    p.add_argument("--count", type=positive_int, metavar="N",
                   help=f"models to time (default: {defaults.BENCH_GEOMETRY_COUNT} synthetic, or the whole dataset)")
    add_json_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..data.dataset import load_models
    from ..evaluation.bench import bench_geometry, format_bench, synthetic_models
    from ..part.model import CADModel

    if args.data:
        loaded = [item for _, item in load_models(model_paths(args.data)[: args.count])]
        models = [m for m in loaded if isinstance(m, CADModel)]
        if not models:
            raise UsageError(f"no readable models under {args.data}")
        origin = {"data": str(args.data), "unreadable": len(loaded) - len(models)}
        described = f"from {args.data}, {origin['unreadable']} unreadable skipped"
    else:
        seed = defaults.SEED if args.seed is None else args.seed
        models = synthetic_models(args.count or defaults.BENCH_GEOMETRY_COUNT, seed)
        origin = {"synthetic": True, "seed": seed}
        described = f"synthetic, seed {seed}"
    result = {"models": {**origin, "count": len(models)}, **bench_geometry(models)}
    print(f"geometry throughput: {len(models)} models ({described})")
    print(format_bench(result), end="")
    write_json(args.json, result)
    return 0
