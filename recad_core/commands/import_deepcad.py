"""`recad data import-deepcad`: DeepCAD JSON files to *.recad.json, with a skip report."""

from __future__ import annotations

import argparse
from pathlib import Path

from .shared import UsageError, output_dir


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("import-deepcad", help="convert DeepCAD JSON files to *.recad.json")
    p.add_argument("src", metavar="SRC", help="a DeepCAD JSON file or a directory of them")
    p.add_argument("--out", required=True, metavar="DIR", help="where the *.recad.json files go")
    p.add_argument("--split", metavar="FILE", help="DeepCAD train/validation/test split JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    src, split = Path(args.src), Path(args.split) if args.split else None
    if not src.exists():
        raise UsageError(f"{src}: no such file or directory")
    out = output_dir(args.out)
    from ..data.deepcad import import_deepcad

    report = import_deepcad(src, out, split)
    print(f"imported {report['imported']} of {report['total']} models into {out}")
    skipped = report["skipped"]
    if skipped:
        print(f"skipped {sum(skipped.values())}:")
        for reason, n in sorted(skipped.items(), key=lambda kv: (-kv[1], kv[0])):
            print(f"  {n:>7}  {reason}")
    print(f"report: {out / 'import_report.json'}")
    return 0
