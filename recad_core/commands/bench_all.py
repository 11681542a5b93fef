"""`recad bench all`: the geometry, synth, generate and evaluate benchmarks in one run, one JSON."""

from __future__ import annotations

import argparse

from .. import defaults
from .evaluate import add_protocol_options, protocol_of
from .shared import add_model_options, load_pipeline, positive_int, write_json


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("all", help="geometry, synth, generate and evaluate benchmarks in one run")
    p.add_argument("--eval-count", type=positive_int, default=defaults.BENCH_EVALUATE_COUNT, metavar="N",
                   help=f"generated models of the evaluation benchmark ({defaults.BENCH_EVALUATE_COUNT})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S",
                   help=f"the evaluation's sets and samples ({defaults.SEED})")
    add_protocol_options(p)
    add_model_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Every stage with its defaults (the evaluation at --eval-count)."""
    from ..evaluation.bench import bench_all

    result = bench_all(load_pipeline(args), protocol_of(args), eval_count=args.eval_count, seed=args.seed)
    write_json(args.json, result)
    return 0
