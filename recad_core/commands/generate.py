"""`recad generate`: sample models with the learned pipeline into a folder (see
`batch.generate` for the files, shards, resume and summary, `batch.processes` for --workers,
`batch.ray_run` for --ray)."""

from __future__ import annotations

import argparse
import sys
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path
from typing import TYPE_CHECKING

from .. import defaults
from ..batch.shards import Shard
from ..errors import RecadError, RecadFileError, ValidationError
from ..extras import install_hint, require
from ..geometry.formats import Front
from ..hardware import usable_cpus
from ..options import Conditioning, Guidance, Sampling, parse_guidance, sampling_of
from .shared import (
    CORE_DEFAULTS,
    DefaultsFrom,
    add_format_option,
    add_model_options,
    add_sampling_options,
    load_pipeline,
    model_name,
    output_dir,
    positive_int,
    weights_info,
)

if TYPE_CHECKING:
    from ..batch.worker import Loader


def _guidance(text: str) -> Guidance:
    try:
        return parse_guidance(text)
    except RecadError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _shard(text: str) -> Shard:
    try:
        return Shard.parse(text)
    except ValidationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_generation_options(p: argparse.ArgumentParser, *, front: Front, writes: str,
                           elsewhere: DefaultsFrom = CORE_DEFAULTS) -> argparse._MutuallyExclusiveGroup:
    """The options of `recad generate` that the Blender batch command shares, with the same
    names and defaults: --count, --seed, --out (where `writes` go), --shard, --format (what `front`
    offers), the sampling and model options (those in `elsewhere` default to the caller's
    own source), and one of --guidance, --boxes or --extrusions. Returns that group, for the
    caller's other ways of choosing the extrusions."""
    p.add_argument("--count", type=positive_int, default=defaults.COUNT, metavar="N",
                   help=f"models to generate; for a box layout, its variants ({defaults.COUNT})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S",
                   help=f"seed ({defaults.SEED}); same seed, same files")
    p.add_argument("--out", required=True, metavar="DIR", help=f"where {writes} go")
    p.add_argument("--shard", type=_shard, default=Shard(), metavar="K/N",
                   help="make only shard K of N of the run: its batches j with j %% N = K - 1, each part under "
                        "its index in the whole run (use the same --batch-size in every shard)")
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
    given = add_generation_options(p, front=Front.GENERATE,
                                   writes="<n>.recad.json, <n>.<format>, summary.json and run.json")
    given.add_argument("--complete", metavar="FILE", help="a partial *.recad.json to add extrusions to")
    p.add_argument("--resume", action="store_true", help="keep the models already in --out, make the rest")
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help="sample the batches on Ray actors, each loading the model once: on the cluster at ADDRESS "
                        "(auto: the one `ray start` joined here), or without it on a local Ray (needs "
                        f"{install_hint('ray')})")
    p.add_argument("--workers", type=positive_int, metavar="W",
                   help="processes on this machine that sample the batches, each loading the model once (default: "
                        f"one per CPU for a run of {defaults.PARALLEL_FROM} models or more on the CPU, else 1: this "
                        "process); with --ray, sampling actors, one CPU each (default: one per CPU of the cluster)")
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


def loader_of(args: argparse.Namespace) -> "Loader":
    """What each worker loads: the model the options name."""
    from ..batch.worker import Loader

    weights = None if args.weights is None else str(Path(args.weights).resolve())
    return Loader(model_name(args), weights, args.device, args.backend)


def workers_of(args: argparse.Namespace, sampling: Sampling) -> int:
    """The processes a run without --ray samples in: --workers, else, for a run on the CPU of at
    least defaults.PARALLEL_FROM models, one per CPU (no more than its batches); 1 is this one."""
    if args.workers is not None:
        return args.workers
    if args.device != "cpu" or len(args.shard.indices(args.count, sampling.batch_size)) < defaults.PARALLEL_FROM:
        return 1
    return max(1, min(usable_cpus(), len(args.shard.starts(args.count, sampling.batch_size))))


def batches_of(args: argparse.Namespace, sampling: Sampling) -> AbstractContextManager:
    """Who samples the batches, while the context lasts: --ray's actors (`ray_run.RayBatches`),
    worker processes here (`processes.ProcessBatches`), or this process (None)."""
    if args.ray is not None:
        from ..batch.ray_run import RayBatches

        return RayBatches.start(loader_of(args), address=args.ray or None, workers=args.workers)
    workers = workers_of(args, sampling)
    if workers == 1:
        return nullcontext()
    from ..batch.processes import ProcessBatches

    return ProcessBatches.start(loader_of(args), workers)


def run(args: argparse.Namespace) -> int:
    from ..batch.generate import format_summary, run_generate

    if args.ray is not None:
        require("ray", "--ray")
    out = output_dir(args.out)
    conditioning = conditioning_of(args)
    sampling = sampling_of(args)
    pipeline = load_pipeline(args)  # here too with workers: the model and the options are checked before they start
    with batches_of(args, sampling) as batches:
        summary = run_generate(pipeline, out, count=args.count, seed=args.seed, fmt=args.format, sampling=sampling,
                               conditioning=conditioning, resume=args.resume, progress=True,
                               info=weights_info(args), shard=args.shard, batches=batches)
    sys.stdout.write(format_summary(summary))
    return 0
