"""`recad data compare`: two datasets' statistics side by side, per bin."""

from __future__ import annotations

import argparse
import json
import sys

from .. import defaults
from ..data.dataset import compare_stats, format_comparison
from .stats import stats_of


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("compare", help="two datasets' statistics side by side, per bin")
    p.add_argument("reference", metavar="REFERENCE", help="the reference dataset (e.g. imported DeepCAD)")
    p.add_argument("other", metavar="OTHER", help="the dataset to compare with it (e.g. synthetic)")
    p.add_argument("--tolerance", type=float, default=defaults.COMPARE_TOLERANCE,
                   help=f"allowed absolute share difference ({defaults.COMPARE_TOLERANCE:.2f})")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    comparison = compare_stats(stats_of(args.reference), stats_of(args.other), args.tolerance)
    sys.stdout.write(json.dumps(comparison, indent=2) + "\n" if args.json else format_comparison(comparison))
    return 0
