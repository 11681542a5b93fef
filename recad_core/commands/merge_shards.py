"""`recad merge-shards DIR`: the whole run's summary.json from the shards of a `recad generate
--shard K/N` run copied into one folder from the machines that ran them (a shard that finishes
beside all the others merges them itself; see `batch.generate`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .shared import UsageError


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("merge-shards", help="merge the summaries of recad generate --shard runs in one folder")
    p.add_argument("out", metavar="DIR", help="the folder all N shards wrote (or were copied) into")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..batch.generate import SUMMARY_FILE, merge_shards, shards_in

    out = Path(args.out)
    if not out.is_dir():
        raise UsageError(f"{out}: no such directory")
    of = shards_in(out)
    summary = merge_shards(out, of)
    print(f"merged {of} shards: {summary['valid']} of {summary['total']} models valid; "
          f"summary: {out / SUMMARY_FILE}")
    return 0
