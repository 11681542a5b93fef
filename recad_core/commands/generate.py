"""`recad generate`: sample models with the learned pipeline into a folder (see
`batch.generate` for the files, resume and summary)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import defaults
from ..errors import RecadError, RecadFileError, ValidationError
from ..geometry.formats import Front
from ..options import Conditioning, Guidance, parse_guidance, sampling_of
from .shared import (
    CORE_DEFAULTS,
    DefaultsFrom,
    add_format_option,
    add_model_options,
    add_sampling_options,
    load_pipeline,
    output_dir,
    positive_int,
    weights_info,
)


def _guidance(text: str) -> Guidance:
    try:
        return parse_guidance(text)
    except RecadError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_generation_options(p: argparse.ArgumentParser, *, front: Front, writes: str,
                           elsewhere: DefaultsFrom = CORE_DEFAULTS) -> argparse._MutuallyExclusiveGroup:
    """The options of `recad generate` that the Blender batch command shares, with the same
    names and defaults: --count, --seed, --out (where `writes` go), --format (what `front`
    offers), the sampling and model options (those in `elsewhere` default to the caller's
    own source), and one of --guidance, --boxes or --extrusions. Returns that group, for the
    caller's other ways of choosing the extrusions."""
    p.add_argument("--count", type=positive_int, default=defaults.COUNT, metavar="N",
                   help=f"models to generate; for a box layout, its variants ({defaults.COUNT})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S",
                   help=f"seed ({defaults.SEED}); same seed, same files")
    p.add_argument("--out", required=True, metavar="DIR", help=f"where {writes} go")
    add_format_option(p, front)
    add_sampling_options(p, elsewhere=elsewhere)
    given = p.add_mutually_exclusive_group()
    given.add_argument("--guidance", type=_guidance, metavar="D:OP,...",
                       help="the extrusions' directions and ops, e.g. z:union,z:subtract,x:union")
    given.add_argument("--boxes", metavar="FILE", help='JSON list of {"min", "max", "direction", "op"} boxes '
                                                       "in your units: only the sketches are generated")
    given.add_argument("--extrusions", type=positive_int, metavar="K",
                       help="only the number of extrusions (their kinds are drawn from training parts with K)")
    add_model_options(p, elsewhere=elsewhere)
    return given


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("generate", help="sample new models with the learned pipeline")
    given = add_generation_options(p, front=Front.GENERATE, writes="<n>.recad.json, <n>.<format> and summary.json")
    given.add_argument("--complete", metavar="FILE", help="a partial *.recad.json to add extrusions to")
    p.add_argument("--resume", action="store_true", help="keep the models already in --out, make the rest")
    p.set_defaults(run=run)


def read_boxes(path: str | Path) -> Conditioning:
    """A JSON list of {"min", "max", "direction", "op"} boxes in the user's units -> the
    normalized boxes and the normalization back to those units."""
    from ..data.normalize import normalized_boxes
    from ..part.recad_json import read_json

    data = read_json(path, "boxes file ")
    try:
        boxes, normalization = normalized_boxes(data)
        return Conditioning(boxes=tuple(boxes), normalization=normalization)
    except ValidationError as exc:
        raise RecadFileError(f"boxes file {path}: {exc}") from None


def conditioning_of(args: argparse.Namespace) -> Conditioning:
    if args.boxes:
        return read_boxes(args.boxes)
    if args.complete:
        from ..part.recad_json import load

        return Conditioning(complete=load(args.complete))
    return Conditioning(extrusions=args.extrusions)


def run(args: argparse.Namespace) -> int:
    from ..batch.generate import format_summary, run_generate

    out = output_dir(args.out)
    conditioning = conditioning_of(args)
    sampling = sampling_of(args)
    pipeline = load_pipeline(args)
    summary = run_generate(pipeline, out, count=args.count, seed=args.seed, fmt=args.format, sampling=sampling,
                           conditioning=conditioning, resume=args.resume, progress=True,
                           info=weights_info(args))
    sys.stdout.write(format_summary(summary))
    return 0
