"""`recad data import-fusion360`: the Fusion 360 Gallery build123d scripts to *.recad.json,
split by design, each part checked against Fusion's volume, with a skip report."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .. import defaults
from ..errors import ValidationError
from ..extras import require
from ..part.recad_json import read_json
from .shared import UsageError, output_dir, positive_int, split_fractions


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("import-fusion360",
                            help="convert Fusion 360 Gallery build123d scripts to *.recad.json (read as data)")
    p.add_argument("src", metavar="SRC", help="a batch script or a folder of them; they are parsed, never run")
    p.add_argument("--out", required=True, metavar="DIR", help="writes DIR/<split>/<id>.recad.json and DIR/import_report.json")
    split = p.add_mutually_exclusive_group()
    split.add_argument("--split", metavar="FILE",
                       help='explicit split table, JSON {"train": [...], "val": [...], "test": [...]} of ids or designs')
    split.add_argument("--split-fractions", type=split_fractions, default=defaults.FUSION_SPLIT_FRACTIONS, metavar="TRAIN/VAL/TEST",
                       help="split each design by a hash of its name with these fractions (default "
                            + "/".join(f"{f:g}" for f in defaults.FUSION_SPLIT_FRACTIONS) + ")")
    p.add_argument("--workers", type=positive_int, default=defaults.FUSION_WORKERS, metavar="W",
                   help=f"processes (default {defaults.FUSION_WORKERS})")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    src = Path(args.src)
    if not src.exists():
        raise UsageError(f"{src}: no such file or directory")
    table = read_json(Path(args.split), "--split ") if args.split else None
    out = output_dir(args.out)
    require("fusion360", "the Fusion 360 importer")
    from ..data.fusion360 import import_fusion360

    start = time.perf_counter()
    try:
        report = import_fusion360(src, out, split_table=table, fractions=args.split_fractions,
                                  workers=args.workers, progress=True)
    except ValidationError as exc:  # the split table names a design in two splits, or is malformed
        raise UsageError(f"--split {args.split}: {exc}") from None
    seconds = time.perf_counter() - start
    print(f"imported {report['imported']} of {report['total']} models into {out} in {seconds:.0f} s "
          f"({', '.join(f'{k} {v}' for k, v in report['split_counts'].items())})")
    skipped = report["skipped"]
    if skipped:
        print(f"skipped {sum(skipped.values())}:")
        for reason, n in skipped.items():
            print(f"  {n:>7}  {reason}")
    check = report["check"]
    if check["imported"]:
        print(f"within 1% of Fusion: volume {100 * check['volume_within_1pct']:.1f}%, "
              f"area {100 * check['area_within_1pct']:.1f}% of the imported models")
    for bad in report["unreadable_files"]:
        print(f"unreadable file {bad['file']}: {bad['reason']} ({bad['detail']})")
    print(f"report: {out / 'import_report.json'}")
    return 0
