"""`recad data synth`: procedural mechanical parts as *.recad.json."""

from __future__ import annotations

import argparse

from .. import defaults
from .shared import output_dir, positive_int, split_fractions


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("synth", help="generate procedural mechanical parts as *.recad.json")
    p.add_argument("--count", type=positive_int, required=True, metavar="N", help="unique models to write")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S",
                   help=f"seed (default {defaults.SEED}); same seed, same files")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--max-extrusions", type=positive_int, default=defaults.SYNTH_MAX_EXTRUSIONS, metavar="K",
                   help=f"most extrusions per model (default {defaults.SYNTH_MAX_EXTRUSIONS})")
    p.add_argument("--workers", type=positive_int, default=defaults.SYNTH_WORKERS, metavar="W",
                   help=f"processes (default {defaults.SYNTH_WORKERS})")
    p.add_argument("--split", type=split_fractions, metavar="TRAIN/VAL/TEST",
                   help="write OUT/train, OUT/val, OUT/test with these fractions, e.g. 0.9/0.05/0.05")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..data.synth.generate import synthesize

    out = output_dir(args.out)
    report = synthesize(args.count, args.seed, out, max_extrusions=args.max_extrusions, workers=args.workers,
                        split=args.split)
    print(f"wrote {report['count']} models (seed {args.seed}) to {out}; "
          f"{report['duplicates_dropped']} duplicates dropped of {report['drawn']} drawn")
    if "splits" in report:
        print("splits: " + ", ".join(f"{k} {v}" for k, v in report["splits"].items()))
    return 0
