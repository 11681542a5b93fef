"""`recad train vae|boxes|sketches|retrieval`: the training stages from the command line.
Their defaults are the recipe the bundled model was trained with (`defaults.TRAIN_*`).

The same command runs as is under `torchrun --nproc_per_node=K -m recad_core train ...`
(DDP; see `training.loop`). torch loads only when the command runs, so `recad --help` stays fast.
Options a stage has no use for (--steps, --lr, ... for retrieval) are ignored.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from .. import defaults
from ..extras import require
from ..generation.encoding import BOX_SPACES
from ..hardware import DEVICES
from ..training import STAGES


def _count(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer of at least `minimum`."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer of at least {minimum}, got {text!r}")
        return value
    return parse


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _per_stage(values: dict[str, int]) -> str:
    return ", ".join(f"{stage} {n}" for stage, n in values.items())


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Add `train` to a subparsers object; the parsed namespace's `run(args)` runs it."""
    p = commands.add_parser("train", help="train the sketch VAE, the two denoisers, or build the retrieval database",
                            description="Stages in order: vae, then boxes and sketches, then retrieval (sketches "
                                        "and retrieval need OUT/vae). A rerun resumes from OUT/checkpoints.")
    p.add_argument("stage", choices=STAGES, help="what to train")
    p.add_argument("--data", required=True, metavar="DIR", help="a directory of *.recad.json files (recursive)")
    p.add_argument("--out", required=True, metavar="DIR", help="where models, checkpoints and logs go")
    p.add_argument("--steps", type=_count(1), metavar="N",
                   help=f"optimizer steps (default per stage: {_per_stage(defaults.TRAIN_STEPS)})")
    p.add_argument("--batch-size", type=_count(1), metavar="B",
                   help=f"global batch size (default per stage: {_per_stage(defaults.TRAIN_BATCH)})")
    p.add_argument("--lr", type=_positive_float, default=defaults.TRAIN_LR, metavar="LR",
                   help=f"AdamW learning rate (default {defaults.TRAIN_LR:g})")
    p.add_argument("--seed", type=_count(0), default=defaults.SEED, metavar="S",
                   help=f"seed (default {defaults.SEED}); same seed, same weights")
    p.add_argument("--device", choices=DEVICES, default=defaults.DEVICE)
    p.add_argument("--n-max", type=_count(1), default=defaults.N_MAX, metavar="K",
                   help=f"extrusion slots per model (default {defaults.N_MAX}); models with more are skipped")
    p.add_argument("--checkpoint-every", type=_count(1), default=defaults.CHECKPOINT_EVERY, metavar="K",
                   help=f"steps between checkpoints (default {defaults.CHECKPOINT_EVERY})")
    p.add_argument("--max-entries", type=_count(1), default=defaults.RETRIEVAL_MAX_ENTRIES, metavar="M",
                   help=f"retrieval: most sketches in the database (default {defaults.RETRIEVAL_MAX_ENTRIES})")
    p.add_argument("--augment", action="store_true",
                   help="show every part under the 24 axis relabellings and mirror flips that keep it an "
                        "axis-aligned part (the fusion360 recipe; pass it to every stage of a run)")
    p.add_argument("--one-piece-only", action="store_true",
                   help="train only on parts whose solid is one connected piece (the fusion360 recipe)")
    p.add_argument("--contact-maps", action=argparse.BooleanOptionalAction, default=defaults.TRAIN_CONTACT_MAPS,
                   help="sketches: let each frame see where the other boxes meet its face (default: "
                        f"{'on' if defaults.TRAIN_CONTACT_MAPS else 'off'}; the procedural model was trained without)")
    p.add_argument("--item-frames", action=argparse.BooleanOptionalAction, default=defaults.TRAIN_ITEM_FRAMES,
                   help="sketches: one frame per extrusion rather than N_max slots with padding copies (default: "
                        f"{'on' if defaults.TRAIN_ITEM_FRAMES else 'off'}; the procedural model was trained without)")
    p.add_argument("--box-space", choices=BOX_SPACES, default=defaults.TRAIN_BOX_SPACE,
                   help="boxes: the coordinates the denoiser works in: corners (the paper's min and max), or each "
                        "box's centre and its half-sizes or their logarithms, standardized on the training boxes "
                        f"(default: {defaults.TRAIN_BOX_SPACE})")
    p.add_argument("--local-frames", action=argparse.BooleanOptionalAction, default=defaults.TRAIN_LOCAL_FRAMES,
                   help="boxes: give the denoiser each box in its sketch frame (u, v, then the extrusion "
                        f"direction) rather than world x, y, z (default: {'on' if defaults.TRAIN_LOCAL_FRAMES else 'off'})")
    p.add_argument("--ema", action=argparse.BooleanOptionalAction, default=None,
                   help="save a moving average of the weights rather than the last step's (default per stage: "
                        f"{_per_stage({k: 'on' if v else 'off' for k, v in defaults.TRAIN_EMA.items()})})")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    require("torch", "recad train")
    from ..training import stages
    from ..training.loop import process_rank

    common = {"seed": args.seed, "device": args.device, "n_max": args.n_max, "augment": args.augment,
              "one_piece_only": args.one_piece_only}
    if args.stage == "retrieval":
        s = stages.train_retrieval(args.data, args.out, max_entries=args.max_entries, **common)
        line = (f"retrieval: {s['entries']} sketches ({s['with_profiles']} with vector profiles) "
                f"in {s['seconds']:.0f} s")
    else:
        train = {"vae": stages.train_vae, "boxes": stages.train_boxes, "sketches": stages.train_sketches}[args.stage]
        # options left unset keep the stage's own default
        given = {k: v for k, v in (("steps", args.steps), ("batch_size", args.batch_size), ("ema", args.ema))
                 if v is not None}
        if args.stage == "boxes":
            given.update(box_space=args.box_space, local_frames=args.local_frames)
        if args.stage == "sketches":
            given["network"] = {"contact_maps": args.contact_maps, "item_frames": args.item_frames}
        s = train(args.data, args.out, lr=args.lr, checkpoint_every=args.checkpoint_every, **given, **common)
        resumed = f", resumed at step {s['resumed_from']}" if s["resumed_from"] else ""
        line = (f"{s['stage']}: {s['steps']} steps{resumed} in {s['seconds']:.0f} s on {s['world_size']} "
                f"process(es), final loss {s['final_loss']:.4g}")
    if process_rank()[0] == 0:
        print(f"{line}\n  data: {s['models']} models, {s['unique_rasters']} unique rasters; skipped "
              f"{s['skipped_unreadable']} unreadable, {s['skipped_over_n_max']} over --n-max, "
              f"{s['skipped_in_pieces']} in pieces{' (augmented)' if s['augmented'] else ''}\n  output: {s['model']}")
    return 0
