"""The batch command: `blender --background [layout.blend] --command recad generate ...`.

Blender's `-c` dispatch is C code, so the same `main(argv)` is what `python -m recad_blender`
and the tests call. It generates into the open scene (from noise, or into its box empties),
then writes one file per model (`<n>.<format>`, n its index in the run), a .blend with the
results, `summary.json` and a preview picture; with `--shard K/N`, only shard K's models
(the batches `recad generate --shard` makes) and `results.K-of-N.blend`, `summary.K-of-N.json`
and `preview.K-of-N.png`, so shards can share a folder. Its options are `recad generate`'s,
with the same names and defaults (`commands.generate.add_generation_options`), except that
the RECAD preferences supply those they hold; and its exit status is `recad`'s: 2 for a user
error, 1 for a bug (or for missing packages, before any option is read)."""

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

from ..recad_core.errors import RecadError, ValidationError
from . import deps
from .preferences import Settings
from .preferences import settings as read_settings

log = logging.getLogger("recad")
#: The options whose defaults are the preferences' values (the model: their Model or Weights).
PREFERRED = ("steps", "box_steps", "mode", "allow_pieces", "device", "model")


def _parser() -> argparse.ArgumentParser:
    """Built on call: the core's option definitions import the geometry packages."""
    from ..recad_core.commands.generate import add_generation_options
    from ..recad_core.commands.shared import DefaultsFrom
    from ..recad_core.geometry.formats import Front

    parser = argparse.ArgumentParser(prog="blender --background [layout.blend] --command recad",
                                     description="RECAD batch generation inside Blender")
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="generate models into the scene and write them out")
    given = add_generation_options(gen, front=Front.BLENDER_BATCH,
                                   writes="<n>.<format>, results.blend, summary.json and preview.png (with "
                                          "--shard K/N: results.K-of-N.blend, ...)",
                                   elsewhere=DefaultsFrom(PREFERRED, "the RECAD preferences"))
    given.add_argument("--from-boxes", action="store_true",
                       help="fill the scene's RECAD box empties (--boxes adds them from a file first)")
    gen.add_argument("--blend", type=Path, help="open this .blend first (the box layout)")
    gen.add_argument("--threads", type=int, help="CPU threads for the model (0: all cores; default: the RECAD "
                                                 "preferences)")
    gen.add_argument("--no-preview", action="store_true", help="skip the preview picture")
    return parser


def settings_of(args: argparse.Namespace, preferred: Settings) -> Settings:
    """The preferences with the options given in their place; --model or --weights replaces
    both the preferences' Model and Weights."""
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(Settings)
             if getattr(args, f.name, None) is not None}
    if args.model is not None or args.weights is not None:
        given["weights"] = str(Path(args.weights).resolve()) if args.weights is not None else ""
    return dataclasses.replace(preferred, **given)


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
    from ..recad_core.geometry.formats import BLEND
    from . import render_preview
    from .box_empties import scene_boxes
    from .generation import export_result, generate_from_boxes, generate_random

    if args.blend is not None:
        if not args.blend.is_file():
            raise FileNotFoundError(f"{args.blend}: no such .blend file")
        bpy.ops.wm.open_mainfile(filepath=str(args.blend))
    context = bpy.context
    if args.boxes is not None:
        add_boxes_from_json(context, Path(args.boxes))
    chosen = settings_of(args, read_settings(context))
    from_boxes = args.from_boxes or args.boxes is not None
    clock = time.perf_counter()
    if from_boxes:
        outcome = generate_from_boxes(context, chosen, scene_boxes(context, selected_only=False), count=args.count,
                                      seed=args.seed, shard=args.shard)
    else:
        outcome = generate_random(context, chosen, count=args.count, seed=args.seed, guidance=args.guidance,
                                  extrusions=args.extrusions, shard=args.shard)
    seconds = time.perf_counter() - clock
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    if args.format != BLEND:
        files = [str(export_result(r, out / f"{i}.{args.format}")) for i, r in zip(outcome.indices, outcome.results)]
    blend = out / args.shard.file("results.blend")
    bpy.ops.wm.save_as_mainfile(filepath=str(blend.resolve()), copy=True)
    preview = None
    if not args.no_preview:
        preview = str(render_preview.render(outcome.results, out / args.shard.file("preview.png")))
    summary = {"command": "generate", "count": args.count, "shard": str(args.shard), "made": len(outcome.results),
               "dropped": dict(outcome.dropped), "from_boxes": from_boxes, "format": args.format,
               "seed": args.seed, "weights": chosen.weights or f"bundled:{chosen.model}",
               "steps": chosen.steps, "box_steps": chosen.box_steps, "sampler": chosen.sampler, "mode": chosen.mode,
               "device": chosen.device,
               "allow_pieces": chosen.allow_pieces, "max_candidates": chosen.max_candidates,
               "connect": chosen.connect, "align": chosen.align, "generate_seconds": round(seconds, 3),
               "files": files,
               "blend": str(blend), "preview": preview, "results": [r.name for r in outcome.results]}
    write_atomic(out / args.shard.file("summary.json"), json.dumps(summary, indent=2) + "\n")  # last: marks it finished
    print(outcome.describe(f"recad generate -> {out}"))
    return summary


def main(argv: list[str]) -> int:
    """The `recad` command's handler: an exit status, never a traceback for user errors (a
    RECAD bug is logged with its traceback and is exit status 1)."""
    missing = deps.missing()
    if missing:  # nothing below imports without them, the options included
        print(f"error: {deps.message(missing)}", file=sys.stderr)
        return 1
    from ..recad_core.commands.shared import EXIT_USAGE

    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2, as `recad`'s), already printed
        return int(exc.code or 0)
    try:
        generate(args)
    except (RecadError, OSError, RuntimeError) as exc:  # RuntimeError: what bpy raises for a bad .blend
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # the command's boundary: a RECAD bug, logged with its traceback
        log.exception("recad generate failed")
        print(f"error: RECAD internal error ({type(exc).__name__}: {exc}); the traceback is above", file=sys.stderr)
        return 1
    return 0
