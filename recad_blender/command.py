"""The batch command: `blender --background [layout.blend] --command recad generate ...`.

Blender's `-c` dispatch is C code, so the same `main(argv)` is what `python -m recad_blender`
and the tests call. It generates into the open scene (from noise, or into its box empties),
then writes one mesh per model, a .blend with the results, `summary.json` and a preview
picture."""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from pathlib import Path

import bpy
import numpy as np

from ..recad_core.generation import bundled
from ..recad_core.errors import RecadError, ValidationError
from . import deps
from .preferences import SKETCH_MODES
from .preferences import settings as read_settings

FORMATS = ("stl", "obj", "glb", "blend")
log = logging.getLogger("recad")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="blender --background [layout.blend] --command recad",
                                     description="RECAD batch generation inside Blender")
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="generate models into the scene and write them out")
    gen.add_argument("--count", type=int, default=1, help="number of models (variants with --from-boxes)")
    gen.add_argument("--out", type=Path, required=True, help="output folder")
    gen.add_argument("--from-boxes", action="store_true", help="fill the scene's RECAD box empties")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--format", choices=FORMATS, default="stl", help="mesh format (blend: the .blend only)")
    gen.add_argument("--blend", type=Path, help="open this .blend first (the box layout)")
    gen.add_argument("--boxes", type=Path, help="add box empties from a JSON list of {min, max, direction, op} "
                     "(world units) to the scene first; implies --from-boxes")
    gen.add_argument("--model", choices=bundled.NAMES,
                     help="the bundled model, instead of the preferences' Model or Weights. "
                          + bundled.choosing_help().replace("%", "%%"))
    gen.add_argument("--steps", type=int, help="sampling steps (default: the preferences' value)")
    gen.add_argument("--mode", choices=[m.lower() for m, *_ in SKETCH_MODES], help="sketch mode (default: preferences)")
    gen.add_argument("--guidance", default="", help="kinds of extrusions, e.g. z:union,z:subtract")
    gen.add_argument("--extrusions", type=int, default=0, help="number of extrusions (0: as trained)")
    gen.add_argument("--threads", type=int, help="CPU threads for the model (0: all cores; default: preferences)")
    gen.add_argument("--allow-pieces", action="store_true", default=None,
                     help="keep parts that fall into several pieces (default: the preferences' value)")
    gen.add_argument("--no-preview", action="store_true", help="skip the preview picture")
    return parser


def add_boxes_from_json(context, path: Path) -> list:
    """Box empties for a JSON box layout, checked by the rules `recad generate --boxes` applies."""
    from ..recad_core.data.normalize import normalized_boxes
    from ..recad_core.part.recad_json import read_json
    from .box_empties import add_box_empty

    boxes = read_json(path, "boxes file ")
    try:
        normalized_boxes(boxes)
    except ValidationError as exc:
        raise ValidationError(f"boxes file {path}: {exc}") from None
    made = []
    for box in boxes:
        lo, hi = np.asarray(box["min"], float), np.asarray(box["max"], float)
        made.append(add_box_empty(context, (lo + hi) / 2, hi - lo, str(box["direction"]).upper(),
                                  str(box["op"]).upper()))
    return made


def generate(args: argparse.Namespace) -> dict:
    from ..recad_core.fileio import write_atomic
    from . import render_preview
    from .box_empties import scene_boxes
    from .generation import export_result, generate_from_boxes, generate_random

    if args.blend is not None:
        if not args.blend.is_file():
            raise FileNotFoundError(f"{args.blend}: no such .blend file")
        bpy.ops.wm.open_mainfile(filepath=str(args.blend))
    context = bpy.context
    if args.boxes is not None:
        add_boxes_from_json(context, args.boxes)
    chosen = read_settings(context)
    if args.model is not None:  # named here, a bundled model replaces the preferences' Weights folder too
        chosen = dataclasses.replace(chosen, model=args.model, weights="")
    chosen = dataclasses.replace(chosen, steps=args.steps or chosen.steps, mode=args.mode or chosen.mode,
                                 threads=chosen.threads if args.threads is None else args.threads,
                                 allow_pieces=args.allow_pieces or chosen.allow_pieces)
    clock = time.perf_counter()
    if args.from_boxes or args.boxes is not None:
        outcome = generate_from_boxes(context, chosen, scene_boxes(context, selected_only=False), args.count,
                                      args.seed)
    else:
        outcome = generate_random(context, chosen, args.count, args.seed, args.guidance, args.extrusions)
    seconds = time.perf_counter() - clock
    args.out.mkdir(parents=True, exist_ok=True)
    files = []
    if args.format != "blend":
        files = [str(export_result(r, args.out / f"{i}.{args.format}")) for i, r in enumerate(outcome.results)]
    blend = args.out / "results.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend.resolve()), copy=True)
    preview = None
    if not args.no_preview:
        preview = str(render_preview.render(outcome.results, args.out / "preview.png"))
    summary = {"command": "generate", "count": args.count, "made": len(outcome.results),
               "dropped": dict(outcome.dropped), "from_boxes": args.from_boxes or args.boxes is not None,
               "seed": args.seed, "weights": chosen.weights or f"bundled:{chosen.model}",
               "steps": chosen.steps, "mode": chosen.mode, "device": chosen.device,
               "allow_pieces": chosen.allow_pieces,
               "generate_seconds": round(seconds, 3), "files": files, "blend": str(blend), "preview": preview,
               "results": [r.name for r in outcome.results]}
    write_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")  # last: marks a finished run
    print(outcome.describe(f"recad generate -> {args.out}"))
    return summary


def main(argv: list[str]) -> int:
    """The `recad` command's handler: an exit status, never a traceback for user errors (a
    RECAD bug is logged with its traceback and is exit status 1 too)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help or a usage error, already printed
        return int(exc.code or 0)
    missing = deps.missing()
    if missing:
        print(f"error: {deps.message(missing)}", file=sys.stderr)
        return 1
    try:
        generate(args)
    except (RecadError, OSError, RuntimeError) as exc:  # RuntimeError: what bpy raises for a bad .blend
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # the command's boundary: a RECAD bug, logged with its traceback
        log.exception("recad generate failed")
        print(f"error: RECAD internal error ({type(exc).__name__}: {exc}); the traceback is above", file=sys.stderr)
        return 1
    return 0
