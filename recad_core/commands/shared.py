"""What several command lines share (`recad`'s commands, and the Blender batch command): the
user-error type, argparse value types, the model, sampling and format options, and writing a
--json result.

Everything here stays light (no torch): it runs while the parser is built."""

from __future__ import annotations

import argparse
import json
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

from .. import defaults
from ..data.dataset import iter_model_paths
from ..data.splits import check_fractions
from ..errors import RecadError, RecadFileError, ValidationError
from ..extras import require
from ..fileio import write_atomic
from ..generation import bundled
from ..generation.backend import BACKENDS, resolve_backend
from ..geometry.brep import INSTALL_HINT
from ..geometry.formats import Front, offered_by
from ..hardware import DEVICES
from ..options import Mode, Sampler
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


def add_format_option(p: argparse.ArgumentParser, front: Front, *, required: bool = False) -> None:
    """--format: the formats `front` offers (`formats.TABLE`), by default defaults.MESH_FORMAT."""
    offered = offered_by(front)
    kinds = [f"{'/'.join(f.name for f in offered if f.mesh)}: a closed mesh"]
    kinds += [f"{f.name}: {f.description}" + (f" (needs {INSTALL_HINT})" if f.needs_step else "")
              for f in offered if not f.mesh]
    p.add_argument("--format", required=required, choices=[f.name for f in offered],
                   default=None if required else defaults.MESH_FORMAT,
                   help="; ".join(kinds + ([] if required else [f"default {defaults.MESH_FORMAT}"])))


# --- the learned pipeline ----------------------------------------------------------------

@dataclass(frozen=True)
class DefaultsFrom:
    """Options whose defaults a front end supplies itself (the Blender batch command: its
    preferences): they default to None, for the caller to fill in, and their help says
    `source` where the core's default would stand."""

    names: Collection[str] = ()
    source: str = ""

    def default(self, dest: str, value: object) -> object:
        return None if dest in self.names else value

    def shown(self, dest: str, value: object) -> str:
        """How --help shows the default of `dest`: " (value)", " (default: source)", or
        nothing for a flag that is off unless given."""
        if dest in self.names:
            return f" (default: {self.source})"
        if isinstance(value, bool):
            return ""
        return f" ({value:g})" if isinstance(value, float) else f" ({value})"


CORE_DEFAULTS = DefaultsFrom()


def model_help(elsewhere: DefaultsFrom = CORE_DEFAULTS) -> str:
    """--model's help: the names, the default and why, and each model's terms of use."""
    text = f"a bundled model, {' or '.join(bundled.NAMES)}. {bundled.choosing_help()} `recad models` lists them"
    if "model" in elsewhere.names:
        text += f"; without it or --weights, {elsewhere.source} choose"
    return text.replace("%", "%%")  # argparse formats help with %


def add_model_choice(p: argparse.ArgumentParser, *, elsewhere: DefaultsFrom = CORE_DEFAULTS) -> None:
    """--model NAME or --weights DIR (one of them; `model_name` reads them)."""
    which = p.add_mutually_exclusive_group()
    which.add_argument("--model", choices=bundled.NAMES, metavar="NAME", help=model_help(elsewhere))
    which.add_argument("--weights", metavar="DIR", help="any saved pipeline folder instead of a bundled model")


def add_model_options(p: argparse.ArgumentParser, *, elsewhere: DefaultsFrom = CORE_DEFAULTS) -> None:
    """The model (`add_model_choice`), --device and --backend."""
    add_model_choice(p, elsewhere=elsewhere)
    p.add_argument("--device", choices=DEVICES, default=elsewhere.default("device", defaults.DEVICE),
                   help=f"where the networks run{elsewhere.shown('device', defaults.DEVICE)}")
    p.add_argument("--backend", choices=BACKENDS, default=elsewhere.default("backend", defaults.BACKEND),
                   help="what runs the networks: ONNX Runtime (the CPU only; the graphs `recad export onnx` "
                        "writes) or torch; auto is onnx on the CPU and torch on CUDA"
                        f"{elsewhere.shown('backend', defaults.BACKEND)}")


def add_sampling_options(p: argparse.ArgumentParser, *, prefix: str = "",
                         elsewhere: DefaultsFrom = CORE_DEFAULTS) -> None:
    """--steps, --box-steps, --sampler, --mode, --batch-size, --allow-pieces, --max-candidates, --connect and --align,
    each named as the `options.Sampling` field it sets (`options.sampling_of` reads them);
    `prefix` starts their help (e.g. "--generate: ")."""

    def option(flag: str, value: object, help: str, **kwargs) -> None:
        dest = flag[2:].replace("-", "_")
        p.add_argument(flag, default=elsewhere.default(dest, value),
                       help=f"{prefix}{help}{elsewhere.shown(dest, value)}", **kwargs)

    option("--steps", defaults.STEPS, "sketch sampling steps", type=positive_int, metavar="K")
    option("--box-steps", defaults.BOX_STEPS, "box sampling steps (none for --boxes: the boxes are given)",
           type=positive_int, metavar="K")
    option("--sampler", defaults.SAMPLER, "the sampler (each is diffusers' scheduler of that name, step for step)",
           choices=[s.value for s in Sampler])
    option("--mode", defaults.MODE, "sketches from the nearest training sketch's curves, or the decoded raster's "
                                     "contours", choices=[m.value for m in Mode])
    option("--batch-size", defaults.BATCH_SIZE, "models per batch", type=positive_int, metavar="B")
    option("--allow-pieces", defaults.ALLOW_PIECES, "keep parts that fall into several pieces (by default such a "
           "candidate is dropped and another drawn, except for a box layout of separate groups); a part "
           "still in pieces first leaves out the sampled extrusions that keep it so",
           action="store_true")
    option("--max-candidates", defaults.MAX_CANDIDATES, "candidates drawn per model before it counts as invalid",
           type=positive_int, metavar="K")
    option("--connect", defaults.CONNECT, "how far each box sampling step pulls union boxes that do not touch "
           "towards each other, 0 to 1; above 0, a part still in pieces also takes other near training sketches "
           "that join it (in contour mode, their latents decoded); 0 turns both off", type=float, metavar="S")
    option("--align", defaults.ALIGN, "move each sampled box whose centre is within R of a larger box's axis "
           "(same direction) onto it, 0 to 1 in normalized units; 0 turns it off", type=float, metavar="R")


def check_device(device: str) -> None:
    """A --device cuda without CUDA is the caller's mistake, said before anything loads."""
    if device != "cuda":
        return
    require("torch", "--device cuda")
    import torch

    if not torch.cuda.is_available():
        why = "torch is built without CUDA" if torch.version.cuda is None else "no CUDA device is visible"
        raise UsageError(f"--device cuda: CUDA is not available ({why}); use --device cpu")


def model_name(args: argparse.Namespace) -> str | None:
    """The bundled model the options choose (None when --weights gives a folder)."""
    return None if args.weights is not None else args.model or defaults.MODEL


def weights_info(args: argparse.Namespace) -> dict:
    """What a run's summary records of the model it sampled, and what ran its networks."""
    name = model_name(args)
    return {"weights": args.weights if name is None else f"bundled:{name}",
            "backend": resolve_backend(args.backend, args.device)}


def load_pipeline(args: argparse.Namespace):
    """The pipeline --weights or --model names (default: the bundled defaults.MODEL) on --device,
    its networks run by --backend."""
    from ..generation.pipeline import RecadPipeline

    resolve_backend(args.backend, args.device)  # --backend onnx --device cuda, said before anything loads
    check_device(args.device)
    name = model_name(args)
    if name is None:
        if not Path(args.weights).is_dir():
            raise UsageError(f"--weights {args.weights}: no such directory")
        return RecadPipeline.from_pretrained(args.weights, device=args.device, backend=args.backend)
    try:
        folder = bundled.installed_folder(name)
    except RecadFileError as exc:
        raise UsageError(f"{exc}, or pass --weights DIR") from None
    try:
        return RecadPipeline.from_pretrained(folder, device=args.device, backend=args.backend)
    except RecadFileError as exc:
        raise UsageError(f"the bundled model {name!r} is incomplete ({exc}): {bundled.model(name).how_to_install}, "
                         f"or pass --weights DIR") from None
