"""What several `recad` commands share: the user-error type, argparse value types, the
model and sampling options with the values they build, and writing a --json result.

Everything here stays light (no torch): it runs while the parser is built."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .. import defaults
from ..data.dataset import iter_model_paths
from ..data.splits import check_fractions
from ..errors import RecadError, RecadFileError, ValidationError
from ..fileio import write_atomic
from ..generation import bundled
from ..hardware import DEVICES
from ..options import Mode, Sampler, Sampling
from ..part.recad_json import SUFFIX

#: The exit code of a user error (and of argparse's own).
EXIT_USAGE = 2


class UsageError(RecadError):
    """A mistake in how the command was called; main prints it as one line."""


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def split_fractions(text: str) -> tuple[float, float, float]:
    """TRAIN/VAL/TEST fractions, e.g. 0.8/0.1/0.1."""
    try:
        return check_fractions(text.split("/"))
    except ValidationError:
        raise argparse.ArgumentTypeError(f"expected train/val/test fractions summing to 1, like 0.8/0.1/0.1, "
                                         f"got {text!r}") from None


def output_dir(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a directory")
    return out


def model_paths(path: str) -> list[Path]:
    paths = list(iter_model_paths(path))
    if not paths:
        raise UsageError(f"no *{SUFFIX} files under {path}")
    return paths


def write_json(path: str | None, result: dict) -> None:
    if path:
        write_atomic(Path(path), json.dumps(result, indent=2) + "\n")
        print(f"json: {path}")


def add_json_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON here")


# --- the learned pipeline ----------------------------------------------------------------

def model_help() -> str:
    """--model's help: the names, the default and why, and each model's terms of use."""
    text = f"a bundled model, {' or '.join(bundled.NAMES)}. {bundled.choosing_help()} `recad models` lists them"
    return text.replace("%", "%%")  # argparse formats help with %


def add_model_options(p: argparse.ArgumentParser) -> None:
    """--model NAME or --weights DIR (one of them), and --device."""
    which = p.add_mutually_exclusive_group()
    which.add_argument("--model", choices=bundled.NAMES, metavar="NAME", help=model_help())
    which.add_argument("--weights", metavar="DIR", help="any saved pipeline folder instead of a bundled model")
    p.add_argument("--device", choices=DEVICES, default=defaults.DEVICE,
                   help=f"where the networks run ({defaults.DEVICE})")


def add_sampling_options(p: argparse.ArgumentParser, *, prefix: str = "") -> None:
    """--steps, --sampler, --mode, --batch-size, --allow-pieces, --max-candidates and --connect; `prefix`
    starts their help (e.g. "--generate: ")."""
    p.add_argument("--steps", type=positive_int, default=defaults.STEPS, metavar="K",
                   help=f"{prefix}sampling steps ({defaults.STEPS})")
    p.add_argument("--sampler", choices=[s.value for s in Sampler], default=defaults.SAMPLER,
                   help=f"{prefix}the diffusers scheduler that samples ({defaults.SAMPLER})")
    p.add_argument("--mode", choices=[m.value for m in Mode], default=defaults.MODE,
                   help=f"{prefix}sketches from the nearest training sketch's curves, or the decoded raster's "
                        f"contours ({defaults.MODE})")
    p.add_argument("--batch-size", type=positive_int, default=defaults.BATCH_SIZE, metavar="B",
                   help=f"{prefix}models per batch ({defaults.BATCH_SIZE})")
    p.add_argument("--allow-pieces", action="store_true", default=defaults.ALLOW_PIECES,
                   help=f"{prefix}keep parts that fall into several pieces (by default such a candidate is "
                        f"dropped and another drawn, except for a box layout of separate groups)")
    p.add_argument("--max-candidates", type=positive_int, default=defaults.MAX_CANDIDATES, metavar="K",
                   help=f"{prefix}candidates drawn per model before it counts as invalid ({defaults.MAX_CANDIDATES})")
    p.add_argument("--connect", type=float, default=defaults.CONNECT, metavar="S",
                   help=f"{prefix}how far each box sampling step pulls union boxes that do not touch towards "
                        f"each other, 0 to 1; above 0, a part still in pieces also takes other near training "
                        f"sketches that join it (in contour mode, their latents decoded); 0 turns both off "
                        f"({defaults.CONNECT:g})")


def sampling_of(args: argparse.Namespace, **given) -> Sampling:
    """The Sampling the parsed options describe (`given` overrides or adds fields, e.g. guidance)."""
    fields = {"steps": args.steps, "sampler": args.sampler, "mode": args.mode, "batch_size": args.batch_size,
              "device": args.device, "allow_pieces": args.allow_pieces, "max_candidates": args.max_candidates,
              "connect": args.connect}
    return Sampling(**{**fields, **given})


def check_device(device: str) -> None:
    """A --device cuda without CUDA is the caller's mistake, said before anything loads."""
    if device != "cuda":
        return
    import torch

    if not torch.cuda.is_available():
        why = "torch is built without CUDA" if torch.version.cuda is None else "no CUDA device is visible"
        raise UsageError(f"--device cuda: CUDA is not available ({why}); use --device cpu")


def model_name(args: argparse.Namespace) -> str | None:
    """The bundled model the options choose (None when --weights gives a folder)."""
    return None if args.weights is not None else args.model or defaults.MODEL


def weights_info(args: argparse.Namespace) -> dict:
    """What a run's summary records of the model it sampled."""
    name = model_name(args)
    return {"weights": args.weights if name is None else f"bundled:{name}"}


def load_pipeline(args: argparse.Namespace):
    """The pipeline --weights or --model names (default: the bundled defaults.MODEL) on --device."""
    from ..generation.pipeline import RecadPipeline

    check_device(args.device)
    name = model_name(args)
    if name is None:
        if not Path(args.weights).is_dir():
            raise UsageError(f"--weights {args.weights}: no such directory")
        return RecadPipeline.from_pretrained(args.weights, device=args.device)
    try:
        folder = bundled.installed_folder(name)
    except RecadFileError as exc:
        raise UsageError(f"{exc}, or pass --weights DIR") from None
    try:
        return RecadPipeline.from_pretrained(folder, device=args.device)
    except RecadFileError as exc:
        raise UsageError(f"the bundled model {name!r} is incomplete ({exc}): {bundled.model(name).how_to_install}, "
                         f"or pass --weights DIR") from None
