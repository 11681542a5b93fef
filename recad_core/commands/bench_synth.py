"""`recad bench synth`: models per second of `recad data synth`."""

from __future__ import annotations

import argparse
import os

from .. import defaults
from .shared import add_json_option, positive_int, write_json


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("synth", help="models per second of recad data synth")
    p.add_argument("--count", type=positive_int, default=defaults.BENCH_SYNTH_COUNT, metavar="N",
                   help=f"models (default {defaults.BENCH_SYNTH_COUNT})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S")
    p.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, metavar="W",
                   help="processes (default: all CPUs)")
    add_json_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.bench import bench_synth, format_bench_synth

    result = bench_synth(args.count, args.seed, args.workers)
    print(format_bench_synth(result), end="")
    write_json(args.json, result)
    return 0
