"""`recad bench evaluate`: seconds of the evaluation protocol on procedural parts."""

from __future__ import annotations

import argparse

from .. import defaults
from ..hardware import DEVICES
from .evaluate import add_protocol_options, protocol_of
from .shared import positive_int, write_json


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("evaluate", help="seconds of the evaluation protocol on procedural parts")
    p.add_argument("--count", type=positive_int, default=defaults.BENCH_EVALUATE_COUNT, metavar="N",
                   help=f"generated models ({defaults.BENCH_EVALUATE_COUNT})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S")
    add_protocol_options(p)
    p.add_argument("--device", choices=DEVICES, default=defaults.DEVICE)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.bench import bench_evaluate, format_bench_evaluate

    result = bench_evaluate(protocol_of(args), count=args.count, seed=args.seed)
    print(format_bench_evaluate(result), end="")
    write_json(args.json, result)
    return 0
