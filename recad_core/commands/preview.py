"""`recad preview`: a PNG grid of rendered models picked from a dataset."""

from __future__ import annotations

import argparse

from .. import defaults
from .shared import UsageError, model_paths, positive_int


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("preview", help="a PNG grid of rendered models from a dataset")
    p.add_argument("input", metavar="INPUT", help="a *.recad.json file or a dataset directory")
    p.add_argument("--out", required=True, metavar="PNG")
    p.add_argument("--count", type=positive_int, default=defaults.PREVIEW_COUNT, metavar="N",
                   help=f"models, picked at random ({defaults.PREVIEW_COUNT})")
    p.add_argument("--columns", type=positive_int, default=defaults.PREVIEW_COLUMNS, metavar="C")
    p.add_argument("--size", type=positive_int, default=defaults.PREVIEW_SIZE, metavar="PX",
                   help=f"pixels per model ({defaults.PREVIEW_SIZE})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S", help="which models are picked")
    p.add_argument("--labels", action="store_true", help="write each model's id under it")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..data.dataset import load_models
    from ..errors import RecadFileError
    from ..geometry.preview import PALETTE, grid, render, save_png
    from ..geometry.validity import check_part

    paths = model_paths(args.input)
    pick = np.random.default_rng(args.seed).permutation(len(paths))[: args.count]
    images, labels = [], []
    for _, item in load_models([paths[i] for i in sorted(pick)]):
        checked = None if isinstance(item, RecadFileError) else check_part(item)
        if checked is None or not checked.valid:
            continue
        images.append(render(checked.solid.manifold, args.size, PALETTE[len(images) % len(PALETTE)]))
        labels.append(item.id)
    if not images:
        raise UsageError(f"no valid models to show among {len(pick)} picked under {args.input}")
    save_png(grid(images, args.columns, labels=labels if args.labels else None), args.out)
    print(f"preview of {len(images)} models: {args.out}")
    return 0
