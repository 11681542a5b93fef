"""Measure STEP export on a folder of *.recad.json models (docs/benchmarks.md#step-export):
per part, the mesh check (`validity.check_part`), the STEP file on top of it
(`step.step_of_checked`: B-rep, write, read back, analyzer, volumes) and the peers' check
(`step.check_brep`), in CPU seconds; the (STEP - solid) / solid volume spread, and what is
left of it beyond the polygonization's share. One JSON line per part goes to --rows.

    .venv/bin/python scripts/bench_step.py DIR [--denormalize] [--rows OUT.jsonl] [--limit N] [--no-brep-valid]
    .venv/bin/python scripts/bench_step.py --report ROWS.jsonl [ROWS.jsonl ...]   # rows measured before
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np

from recad_core.data.dataset import iter_model_paths, load_models
from recad_core.part.model import CADModel
from recad_core.geometry.step import StepChecked, check_brep, step_of_checked
from recad_core.geometry.validity import check_part


def measure(model: CADModel, denormalize: bool, peers: bool = True) -> dict:
    clock = time.process_time()
    checked = check_part(model, denormalize=denormalize)
    mesh_s = time.process_time() - clock
    clock = time.process_time()
    stepped = step_of_checked(model, checked, denormalize=denormalize) if checked.valid else \
        StepChecked(checked, reason=checked.reason, detail=checked.detail)
    step_s = time.process_time() - clock
    clock = time.process_time()
    peers = check_brep(model).valid if peers else None
    brep_s = time.process_time() - clock if peers is not None else None
    measured = bool(stepped.solid_volume)
    return {"id": model.id, "extrusions": len(model), "mesh_valid": checked.valid, "step_valid": stepped.valid,
            "reason": stepped.reason, "detail": stepped.detail, "brep_valid": peers,
            "difference": stepped.volume_difference if measured else None,
            "gap": stepped.polygon_gap / stepped.solid_volume if measured else None,
            "bytes": len(stepped.data) if stepped.data else 0,
            "mesh_seconds": mesh_s, "step_seconds": step_s, "brep_seconds": brep_s}


def report(rows: list[dict]) -> str:
    d = np.array([r["difference"] for r in rows if r["difference"] is not None])
    left = np.array([abs(r["difference"]) - r["gap"] for r in rows if r["difference"] is not None])
    peers = [r["brep_valid"] for r in rows if r["brep_valid"] is not None]
    lines = [f"{len(rows)} models: mesh valid {sum(r['mesh_valid'] for r in rows)}, STEP written and read back "
             f"{sum(r['step_valid'] for r in rows)}, Valid (B-rep) "
             f"{f'{sum(peers)} of {len(peers)}' if peers else 'not measured'}",
             f"reasons: {dict(Counter(r['reason'] for r in rows if r['reason']))}"]
    if len(d):
        lines += [f"(STEP - solid) / solid: min {100 * d.min():+.4f}%, median {100 * np.median(d):+.5f}%, "
                  f"max {100 * d.max():+.4f}%, mean |.| {100 * np.abs(d).mean():.4f}%, beyond 0.5%: "
                  f"{int((np.abs(d) > 0.005).sum())}",
                  f"beyond the polygonization's share: max {100 * left.max():+.5f}%"]
    for key in ("mesh_seconds", "step_seconds", "brep_seconds"):
        v = np.array([r[key] for r in rows if r["mesh_valid"] and r[key] is not None])
        if len(v):
            lines.append(f"{key} (CPU): median {np.median(v):.3f}, mean {v.mean():.3f}, max {v.max():.2f}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, nargs="?")
    parser.add_argument("--denormalize", action="store_true", help="in source units, as recad mesh --denormalize")
    parser.add_argument("--rows", type=Path, help="one JSON line per part")
    parser.add_argument("--limit", type=int, help="the first N models only")
    parser.add_argument("--no-brep-valid", action="store_true",
                        help="leave out the peers' check (it builds every B-rep a second time)")
    parser.add_argument("--report", type=Path, nargs="+", metavar="ROWS",
                        help="report on rows written by earlier runs' --rows (e.g. parts of one folder measured "
                             "in parallel) instead of measuring")
    args = parser.parse_args()
    if args.report:
        print(report([json.loads(line) for path in args.report for line in path.read_text().splitlines()]))
        return
    if args.folder is None:
        parser.error("a folder of *.recad.json models, or --report ROWS")
    paths = sorted(iter_model_paths(args.folder))[: args.limit]
    rows = []
    out = args.rows.open("w") if args.rows else None
    for _, model in load_models(paths):
        if isinstance(model, CADModel):
            rows.append(measure(model, args.denormalize, peers=not args.no_brep_valid))
            if out:
                out.write(json.dumps(rows[-1]) + "\n")
                out.flush()
    print(report(rows))


if __name__ == "__main__":
    main()
