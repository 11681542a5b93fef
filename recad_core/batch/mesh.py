"""Batch meshing behind `recad mesh`: every model file checked by `validity.check_part`
(and, for STEP, by `step.check_step`), the valid ones written as `OUT/<id>.<format>`, the rest counted by reason in
`OUT/summary.json`. One unreadable or invalid file never ends the run; an invalid model
leaves no mesh (a stale one from an earlier run is removed)."""

from __future__ import annotations

import json
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from .. import defaults
from ..data.dataset import load_models
from ..errors import RecadFileError
from ..fileio import write_atomic
from ..geometry.formats import STEP
from ..geometry.solid import LoopSource
from ..geometry.step import check_file, require_ocp
from ..part.recad_json import model_id

SUMMARY_FILE = "summary.json"


def safe_id(model_id: str) -> bool:
    """An id usable as a file name inside the output folder (no separators, no hidden or parent names)."""
    return bool(model_id) and not model_id.startswith(".") and not any(c in model_id for c in "/\\\0")


def run_mesh(paths: Sequence[Path], out: Path, *, fmt: str = defaults.MESH_FORMAT,
             source: LoopSource = LoopSource.AUTO, denormalize: bool = False, progress: bool = False,
             described_input: str = "") -> dict:
    """Mesh the model files at `paths` into `out`; returns the summary (also OUT/summary.json).
    `described_input` is what the summary names as the input (the folder or file given)."""
    if fmt == STEP:
        require_ocp()  # before anything is written
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    failures, seen = [], {}
    items = tqdm(load_models(paths), total=len(paths), unit="model", desc="mesh", file=sys.stderr,
                 disable=not progress)
    for path, item in items:
        if isinstance(item, RecadFileError):
            failures.append({"id": model_id(path), "path": str(path), "reason": "unreadable file",
                             "detail": str(item)})
            continue
        if not safe_id(item.id):
            failure = ("unsafe id", f"id {item.id!r} cannot be a file name")
        elif item.id in seen:
            failure = ("duplicate id", f"already meshed from {seen[item.id]}")
        else:
            seen[item.id] = path
            target = out / f"{item.id}.{fmt}"
            checked = check_file(item, fmt=fmt, denormalize=denormalize, source=source)
            if checked.valid:
                write_atomic(target, checked.data)
                failure = None
            else:
                target.unlink(missing_ok=True)  # no stale mesh from an earlier run may stand for an invalid model
                failure = (checked.reason, checked.detail)
        if failure:
            failures.append({"id": item.id, "path": str(path), "reason": failure[0], "detail": failure[1]})
    invalid = Counter(f["reason"] for f in failures)
    summary = {"input": described_input, "format": fmt, "source": source.value, "denormalized": denormalize,
               "total": len(paths), "valid": len(paths) - len(failures), "invalid": dict(sorted(invalid.items())),
               "failures": failures}
    write_atomic(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


def format_summary(summary: dict, out: Path) -> str:
    lines = [f"meshed {summary['valid']} of {summary['total']} models into {out} ({summary['format']})"]
    lines += [f"  invalid {n:>6}  {reason}" for reason, n in Counter(summary["invalid"]).most_common()]
    lines.append(f"summary: {Path(out) / SUMMARY_FILE}")
    return "\n".join(lines) + "\n"
