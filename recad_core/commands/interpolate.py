"""`recad interpolate`: frames between two models' sketches in latent space (see
`batch.interpolate`)."""

from __future__ import annotations

import argparse

from .. import defaults
from ..options import Mode
from .shared import add_model_options, load_pipeline, output_dir, positive_int


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("interpolate", help="frames between two models' sketches in latent space")
    p.add_argument("a", metavar="A", help="the model whose sketch is replaced (*.recad.json)")
    p.add_argument("b", metavar="B", help="the model the frames go towards (*.recad.json)")
    p.add_argument("--out", required=True, metavar="DIR", help="where <k>.png, <k>.recad.json and strip.png go")
    p.add_argument("--steps", type=positive_int, default=defaults.INTERPOLATE_FRAMES, metavar="N",
                   help=f"frames, ends included ({defaults.INTERPOLATE_FRAMES})")
    p.add_argument("--extrusion", type=int, nargs=2, default=[0, 0], metavar=("I", "J"),
                   help="interpolate A's sketch I to B's sketch J (0 0)")
    p.add_argument("--mode", choices=[m.value for m in Mode], default=defaults.INTERPOLATE_MODE,
                   help=f"frame sketches from the decoded raster's contours, or the nearest training sketch "
                        f"({defaults.INTERPOLATE_MODE})")
    add_model_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..batch.interpolate import run_interpolate
    from ..part.recad_json import load

    out = output_dir(args.out)
    a, b = load(args.a), load(args.b)
    result = run_interpolate(load_pipeline(args), a, b, out, frames=args.steps, extrusion=tuple(args.extrusion),
                             mode=Mode(args.mode))
    empty = len(result["frames"]) - result["written"]
    print(f"interpolated sketch {args.extrusion[0]} of {args.a} to sketch {args.extrusion[1]} of {args.b}: "
          f"{len(result['frames'])} frames in {out} ({result['written']} models, {result['buildable']} buildable"
          + (f", {empty} empty sketches" if empty else "") + f"); strip: {out / 'strip.png'}")
    return 0
