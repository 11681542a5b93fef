"""`recad data stats`: counts and histograms of a dataset."""

from __future__ import annotations

import argparse
import json
import sys

from ..data.dataset import dataset_stats, format_stats
from ..part.recad_json import SUFFIX
from .shared import UsageError


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("stats", help="counts and histograms of a dataset")
    p.add_argument("dir", metavar="DIR", help="a directory of *.recad.json files (or one file)")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.set_defaults(run=run)


def stats_of(path: str) -> dict:
    """A dataset's statistics; a folder with no model files is the caller's mistake."""
    stats = dataset_stats(path)
    if not stats["models"] and not stats["unreadable"]:
        raise UsageError(f"no *{SUFFIX} files under {path}")
    return stats


def run(args: argparse.Namespace) -> int:
    stats = stats_of(args.dir)
    sys.stdout.write(json.dumps(stats, indent=2) + "\n" if args.json else format_stats(stats))
    return 0
