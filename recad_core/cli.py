"""The `recad` command line: data import, synthesis and statistics, batch meshing, evaluation,
benchmarks.

Every user error (bad arguments, a missing input, a dataset with no models) is one line,
`recad: error: ...`, on stderr and exit code 2, never a traceback. A model that cannot be
built or exported is a result to count, not an error: batch runs go on past it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from tqdm import tqdm

from .bench import DEFAULT_COUNT, bench_geometry, bench_synth, format_bench
from .dataset import (compare_stats, dataset_stats, format_comparison, format_stats, iter_model_paths,
                      load_models)
from .errors import RecadError, RecadFileError
from .mesh_export import FORMATS, mesh_bytes, read_back_problem
from .model import CADModel
from .recad_json import SUFFIX, model_id, read_json, write_atomic
from .solid import LoopSource, build_solid
from .training.cli import add_train_parser

EXIT_USAGE = 2


class UsageError(RecadError):
    """A mistake in how the command was called; main prints it as one line."""


class _Parser(argparse.ArgumentParser):
    """argparse prints usage and exits on a bad argument; we want one line and a return code."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _output_dir(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a directory")
    return out


def _model_paths(path: str) -> list[Path]:
    paths = list(iter_model_paths(path))
    if not paths:
        raise UsageError(f"no *{SUFFIX} files under {path}")
    return paths


# --- recad data ------------------------------------------------------------------------

def _check_split(split: Path) -> None:
    """The importer reads the split file as given; a bad one is the caller's mistake, said here."""
    table = read_json(split, "--split ")
    if not isinstance(table, dict) or not all(isinstance(ids, list) for ids in table.values()):
        raise UsageError(f"--split {split}: expected an object of id lists, like {{\"train\": [...]}}")


def _cmd_import_deepcad(args: argparse.Namespace) -> int:
    src, split = Path(args.src), Path(args.split) if args.split else None
    if not src.exists():
        raise UsageError(f"{src}: no such file or directory")
    if split is not None:
        _check_split(split)
    out = _output_dir(args.out)
    from .deepcad import import_deepcad  # lazy: only this command needs the importer

    report = import_deepcad(src, out, split)
    print(f"imported {report['imported']} of {report['total']} models into {out}")
    skipped = report["skipped"]
    if skipped:
        print(f"skipped {sum(skipped.values())}:")
        for reason, n in sorted(skipped.items(), key=lambda kv: (-kv[1], kv[0])):
            print(f"  {n:>7}  {reason}")
    print(f"report: {out / 'import_report.json'}")
    return 0


def _stats_of(path: str) -> dict:
    stats = dataset_stats(path)
    if not stats["models"] and not stats["unreadable"]:
        raise UsageError(f"no *{SUFFIX} files under {path}")
    return stats


def _cmd_stats(args: argparse.Namespace) -> int:
    stats = _stats_of(args.dir)
    sys.stdout.write(json.dumps(stats, indent=2) + "\n" if args.json else format_stats(stats))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    comparison = compare_stats(_stats_of(args.reference), _stats_of(args.other), args.tolerance)
    sys.stdout.write(json.dumps(comparison, indent=2) + "\n" if args.json else format_comparison(comparison))
    return 0


def _split_fractions(text: str) -> tuple[float, float, float]:
    try:
        parts = tuple(float(x) for x in text.split("/"))
    except ValueError:
        parts = ()
    if len(parts) != 3 or min(parts) < 0 or abs(sum(parts) - 1.0) > 1e-6:
        raise argparse.ArgumentTypeError(f"expected train/val/test fractions summing to 1, like 0.9/0.05/0.05, got {text!r}")
    return parts


def _cmd_synth(args: argparse.Namespace) -> int:
    from .synth.generate import synthesize  # lazy: only this command needs the generator

    out = _output_dir(args.out)
    report = synthesize(args.count, args.seed, out, args.max_extrusions, args.workers, args.split)
    print(f"wrote {report['count']} models (seed {args.seed}) to {out}; "
          f"{report['duplicates_dropped']} duplicates dropped of {report['drawn']} drawn")
    if "splits" in report:
        print("splits: " + ", ".join(f"{k} {v}" for k, v in report["splits"].items()))
    return 0


# --- recad mesh ------------------------------------------------------------------------

def _safe_id(model_id: str) -> bool:
    """An id usable as a file name inside --out (no separators, no hidden or parent names)."""
    return bool(model_id) and not model_id.startswith(".") and not any(c in model_id for c in "/\\\0")


def _mesh_one(model: CADModel, out: Path, fmt: str, source: LoopSource,
              denormalize: bool) -> tuple[str, str] | None:
    """Write `out/<id>.<fmt>`; None when it was written, else (reason, detail)."""
    solid = build_solid(model, source)
    if not solid.valid:
        return solid.reason, solid.detail
    try:
        data = mesh_bytes(solid.manifold, fmt, model.normalization if denormalize else None)
    except Exception as exc:  # trimesh's writers raise assorted errors; one model must not end the run
        return "export failed", f"{type(exc).__name__}: {exc}"
    problem = read_back_problem(data, fmt)
    if problem:
        return problem, f"read-back of the {fmt} bytes"
    write_atomic(out / f"{model.id}.{fmt}", data)
    return None


def _cmd_mesh(args: argparse.Namespace) -> int:
    paths = _model_paths(args.input)
    out = _output_dir(args.out)
    out.mkdir(parents=True, exist_ok=True)
    source = LoopSource(args.source)
    failures, seen = [], {}
    items = tqdm(load_models(paths), total=len(paths), unit="model", desc="mesh", file=sys.stderr,
                 disable=not Path(args.input).is_dir())
    for path, item in items:
        if isinstance(item, RecadFileError):
            failures.append({"id": model_id(path), "path": str(path), "reason": "unreadable file",
                             "detail": str(item)})
            continue
        if not _safe_id(item.id):
            failure = ("unsafe id", f"id {item.id!r} cannot be a file name")
        elif item.id in seen:
            failure = ("duplicate id", f"already meshed from {seen[item.id]}")
        else:
            seen[item.id] = path
            failure = _mesh_one(item, out, args.format, source, args.denormalize)
            if failure:  # no stale mesh from an earlier run may stand for an invalid model
                (out / f"{item.id}.{args.format}").unlink(missing_ok=True)
        if failure:
            failures.append({"id": item.id, "path": str(path), "reason": failure[0], "detail": failure[1]})
    invalid = Counter(f["reason"] for f in failures)
    summary = {"input": str(args.input), "format": args.format, "source": source.value,
               "denormalized": args.denormalize, "total": len(paths), "valid": len(paths) - len(failures),
               "invalid": dict(sorted(invalid.items())), "failures": failures}
    write_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(f"meshed {summary['valid']} of {summary['total']} models into {out} ({args.format})")
    for reason, n in invalid.most_common():
        print(f"  invalid {n:>6}  {reason}")
    print(f"summary: {out / 'summary.json'}")
    return 0


# --- recad preview ---------------------------------------------------------------------

def _cmd_preview(args: argparse.Namespace) -> int:
    import numpy as np

    from .preview import PALETTE, grid, render, save_png

    paths = _model_paths(args.input)
    pick = np.random.default_rng(args.seed).permutation(len(paths))[: args.count]
    images, labels = [], []
    for path, item in load_models([paths[i] for i in sorted(pick)]):
        solid = None if isinstance(item, RecadFileError) else build_solid(item)
        if solid is None or not solid.valid:
            continue
        images.append(render(solid.manifold, args.size, PALETTE[len(images) % len(PALETTE)]))
        labels.append(item.id)
    if not images:
        raise UsageError(f"no valid models to show among {len(pick)} picked under {args.input}")
    save_png(grid(images, args.columns, labels=labels if args.labels else None), args.out)
    print(f"preview of {len(images)} models: {args.out}")
    return 0


# --- recad bench -----------------------------------------------------------------------

def _cmd_bench_geometry(args: argparse.Namespace) -> int:
    if args.data:
        loaded = [item for _, item in load_models(_model_paths(args.data)[: args.count])]
        models = [m for m in loaded if isinstance(m, CADModel)]
        if not models:
            raise UsageError(f"no readable models under {args.data}")
        origin = {"data": str(args.data), "unreadable": len(loaded) - len(models)}
        described = f"from {args.data}, {origin['unreadable']} unreadable skipped"
    else:
        from .synth.generate import synth_model

        seed = 0 if args.seed is None else args.seed
        models = [synth_model(seed, i) for i in range(args.count or DEFAULT_COUNT)]
        origin = {"synthetic": True, "seed": seed}
        described = f"synthetic, seed {seed}"
    result = {"models": {**origin, "count": len(models)}, **bench_geometry(models)}
    print(f"geometry throughput: {len(models)} models ({described})")
    print(format_bench(result), end="")
    _write_json(args.json, result)
    return 0


def _cmd_bench_synth(args: argparse.Namespace) -> int:
    result = bench_synth(args.count, args.seed, args.workers)
    hw = result["hardware"]
    print(f"recad data synth: {result['count']} models in {result['seconds']:.1f} s = "
          f"{result['models_per_s']:.1f} models/s with {args.workers} worker(s) "
          f"({hw['cpu_count']} CPUs, {hw['platform']})")
    _write_json(args.json, result)
    return 0


def _write_json(path: str | None, result: dict) -> None:
    if path:
        write_atomic(Path(path), json.dumps(result, indent=2) + "\n")
        print(f"json: {path}")


# --- recad generate / interpolate / bench generate (the learned pipeline) ----------------

def _guidance(text: str):
    from .pipeline import parse_guidance  # lazy: the pipeline imports torch

    try:
        return parse_guidance(text)
    except RecadError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _steps_list(text: str) -> tuple[int, ...]:
    try:
        steps = tuple(int(x) for x in text.split(","))
    except ValueError:
        steps = ()
    if not steps or min(steps) < 1:
        raise argparse.ArgumentTypeError(f"expected positive step counts like 10,25,50, got {text!r}")
    return steps


def _load_pipeline(args: argparse.Namespace):
    import torch

    from .pipeline import BUNDLED, RecadPipeline

    if args.device == "cuda" and not torch.cuda.is_available():
        why = "torch is built without CUDA" if torch.version.cuda is None else "no CUDA device is visible"
        raise UsageError(f"--device cuda: CUDA is not available ({why}); use --device cpu")
    if args.weights is not None and not Path(args.weights).is_dir():
        raise UsageError(f"--weights {args.weights}: no such directory")
    try:
        return RecadPipeline.from_pretrained(args.weights, args.device)
    except RecadFileError as exc:
        if args.weights is not None:
            raise
        raise UsageError(f"the bundled model is missing or incomplete in {BUNDLED} ({exc}); train it with "
                         f"`bash scripts/train_bundled.sh`, or pass --weights DIR") from None


def _cmd_generate(args: argparse.Namespace) -> int:
    from . import batch  # lazy: torch and diffusers
    from .recad_json import load

    out = _output_dir(args.out)
    boxes, normalization = batch.read_boxes(args.boxes) if args.boxes else (None, None)
    complete = load(args.complete) if args.complete else None
    pipeline = _load_pipeline(args)
    summary = batch.run_generate(pipeline, out, args.count, args.seed, args.format, args.steps, args.sampler,
                                 args.mode, args.guidance, boxes, normalization, complete, args.batch_size,
                                 args.resume, progress=True,
                                 info={"weights": args.weights or "bundled", "device": args.device})
    sys.stdout.write(batch.format_summary(summary))
    return 0


def _cmd_interpolate(args: argparse.Namespace) -> int:
    from . import batch
    from .recad_json import load

    out = _output_dir(args.out)
    a, b = load(args.a), load(args.b)
    result = batch.run_interpolate(_load_pipeline(args), a, b, out, args.steps, tuple(args.extrusion), args.mode)
    empty = len(result["frames"]) - result["written"]
    print(f"interpolated sketch {args.extrusion[0]} of {args.a} to sketch {args.extrusion[1]} of {args.b}: "
          f"{len(result['frames'])} frames in {out} ({result['written']} models, {result['buildable']} buildable"
          + (f", {empty} empty sketches" if empty else "") + f"); strip: {out / 'strip.png'}")
    return 0


def _cmd_bench_generate(args: argparse.Namespace) -> int:
    from . import batch

    result = batch.bench_generate(_load_pipeline(args), args.count, args.steps, args.steps_list, args.seed,
                                  batch_size=args.batch_size)
    print(batch.format_bench_generate(result), end="")
    _write_json(args.json, result)
    return 0


def _add_model_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--weights", metavar="DIR", help="a saved pipeline folder (default: the bundled model)")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where the networks run (cpu)")


def _add_generation_parsers(commands, bench_commands) -> None:
    p = commands.add_parser("generate", help="sample new models with the learned pipeline")
    p.add_argument("--count", type=_positive_int, required=True, metavar="N", help="models to generate")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0); same seed, same files")
    p.add_argument("--out", required=True, metavar="DIR", help="where <n>.recad.json, <n>.<format> and summary.json go")
    p.add_argument("--format", choices=(*FORMATS, "json"), default="stl",
                   help="mesh format (stl), or json for the *.recad.json files alone")
    p.add_argument("--steps", type=_positive_int, default=25, metavar="K", help="sampling steps (25)")
    p.add_argument("--sampler", choices=("pndm", "ddpm"), default="pndm")
    p.add_argument("--mode", choices=("retrieval", "contour"), default="retrieval",
                   help="sketches from the nearest training sketch's curves, or the decoded raster's contours")
    given = p.add_mutually_exclusive_group()
    given.add_argument("--guidance", type=_guidance, metavar="D:OP,...",
                       help="the extrusions' directions and ops, e.g. z:union,z:subtract,x:union")
    given.add_argument("--boxes", metavar="FILE", help='JSON list of {"min", "max", "direction", "op"} boxes '
                                                       "in your units: only the sketches are generated")
    given.add_argument("--complete", metavar="FILE", help="a partial *.recad.json to add extrusions to")
    p.add_argument("--batch-size", type=_positive_int, default=256, metavar="B", help="models per batch (256)")
    p.add_argument("--resume", action="store_true", help="keep the models already in --out, make the rest")
    _add_model_options(p)
    p.set_defaults(run=_cmd_generate)

    p = commands.add_parser("interpolate", help="frames between two models' sketches in latent space")
    p.add_argument("a", metavar="A", help="the model whose sketch is replaced (*.recad.json)")
    p.add_argument("b", metavar="B", help="the model the frames go towards (*.recad.json)")
    p.add_argument("--out", required=True, metavar="DIR", help="where <k>.png, <k>.recad.json and strip.png go")
    p.add_argument("--steps", type=_positive_int, default=8, metavar="N", help="frames, ends included (8)")
    p.add_argument("--extrusion", type=int, nargs=2, default=[0, 0], metavar=("I", "J"),
                   help="interpolate A's sketch I to B's sketch J (0 0)")
    p.add_argument("--mode", choices=("contour", "retrieval"), default="contour",
                   help="frame sketches from the decoded raster's contours, or the nearest training sketch")
    _add_model_options(p)
    p.set_defaults(run=_cmd_interpolate)

    p = bench_commands.add_parser("generate", help="models per second of recad generate, per stage and per step count")
    p.add_argument("--count", type=_positive_int, default=256, metavar="N", help="models per run (256)")
    p.add_argument("--steps", type=_positive_int, default=25, metavar="K", help="steps of the per-stage run (25)")
    p.add_argument("--steps-list", type=_steps_list, default=(10, 25, 50), metavar="K,K,...",
                   help="PNDM step counts of the speed/quality table (10,25,50)")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument("--batch-size", type=_positive_int, default=256, metavar="B")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON here")
    _add_model_options(p)
    p.set_defaults(run=_cmd_bench_generate)


# --- recad evaluate / bench evaluate / bench all -----------------------------------------

def _named_dir(text: str) -> tuple[str, str]:
    """NAME=DIR or DIR (named after the folder)."""
    name, sep, folder = text.partition("=")
    return (name, folder) if sep and name else (Path(text).name or text, text)


def _protocol(args: argparse.Namespace):
    import torch

    from .evaluate import Protocol

    if args.device == "cuda" and not torch.cuda.is_available():
        raise UsageError("--device cuda: CUDA is not available; use --device cpu")
    candidates = None if args.exact or (args.device == "cuda" and args.candidates is None) else (args.candidates or 4)
    return Protocol(points=args.points, n_ref=args.n_ref, n_gen=args.n_gen, runs=args.runs, seed=args.seed,
                    center=not args.no_center, device=args.device, candidates=candidates)


def _print_progress(line: str) -> None:
    print(line, flush=True)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import time

    from . import evaluate as ev

    clock = time.perf_counter()
    protocol = _protocol(args)
    if not args.generated and not args.generate:
        raise UsageError("give --generated DIR (repeatable) or --generate N")
    if args.baselines and not args.train:
        raise UsageError("--baselines needs --train DIR")
    for _, folder in args.generated or []:
        if not Path(folder).is_dir():
            raise UsageError(f"--generated {folder}: no such directory")
    for option, folder in [("reference", f) for _, f in args.reference] + [("train", args.train)]:
        if folder and not Path(folder).is_dir():
            raise UsageError(f"--{option} {folder}: no such directory")
    methods = [ev.load_set(folder, name) for name, folder in args.generated or []]
    if args.generate:
        from . import batch

        out = _output_dir(args.generate_out)
        batch.run_generate(_load_pipeline(args), out, args.generate, args.seed, "json", args.steps, args.sampler,
                           args.mode, batch_size=args.batch_size, progress=False)
        methods.append(ev.load_set(out, f"RECAD ({args.mode}, {args.steps} steps)"))
    references = [ev.load_set(folder, name) for name, folder in args.reference]
    empty = [r.name for r in references if r.valid == 0]
    if empty:
        raise UsageError(f"no valid models or meshes in reference {', '.join(empty)}")
    train, train_keys = ev.train_keys_of(args.train) if args.train else ([], None)
    if args.baselines:
        count = methods[0].total if methods else 10000
        methods.append(ev.models_set("resample training set (ceiling)", ev.resample_baseline(train, count, args.seed)))
        methods.append(ev.models_set("random boxes + training sketches (floor)",
                                     ev.random_boxes_baseline(train, count, args.seed)))
    empty = [m.name for m in methods if m.valid == 0]
    if empty:
        raise UsageError(f"no valid models or meshes in: {', '.join(empty)}")
    print(f"evaluating {', '.join(f'{m.name} ({m.valid} valid of {m.total})' for m in methods)} against "
          f"{', '.join(f'{r.name} ({r.valid} valid)' for r in references)}", flush=True)
    result = ev.evaluate(methods, references, protocol, train_keys, progress=_print_progress)
    from .bench import hardware

    result["hardware"] = hardware()
    result["seconds"] = time.perf_counter() - clock
    print(ev.format_table(result), end="")
    print(f"total {result['seconds']:.0f} s")
    _write_json(args.json, result)
    return 0


def _cmd_bench_evaluate(args: argparse.Namespace) -> int:
    from .evaluate import bench_evaluate, format_bench_evaluate

    result = bench_evaluate(args.count, args.n_ref, _protocol(args), args.seed)
    print(format_bench_evaluate(result), end="")
    _write_json(args.json, result)
    return 0


def _cmd_bench_all(args: argparse.Namespace) -> int:
    """Every stage with its defaults (the evaluation at --eval-count), one JSON."""
    from . import batch
    from .evaluate import bench_evaluate, format_bench_evaluate
    from .synth.generate import synth_model

    models = [synth_model(0, i) for i in range(DEFAULT_COUNT)]
    result = {"geometry": {"models": {"synthetic": True, "seed": 0, "count": len(models)}, **bench_geometry(models)}}
    print(f"geometry throughput: {len(models)} models (synthetic, seed 0)\n" + format_bench(result["geometry"]), end="")
    result["synth"] = bench_synth(2000, 0, os.cpu_count() or 1)
    print(f"recad data synth: {result['synth']['models_per_s']:.1f} models/s (2000 models)")
    result["generate"] = batch.bench_generate(_load_pipeline(args), 256)
    print(batch.format_bench_generate(result["generate"]), end="")
    result["evaluate"] = bench_evaluate(args.eval_count, args.n_ref, _protocol(args), 0)
    print(format_bench_evaluate(result["evaluate"]), end="")
    _write_json(args.json, result)
    return 0


def _add_bench_evaluate_parsers(bench_commands) -> None:
    p = bench_commands.add_parser("evaluate", help="seconds of the evaluation protocol on procedural parts")
    p.add_argument("--count", type=_positive_int, default=10000, metavar="N", help="generated models (10000)")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    _add_protocol_options(p)
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    p.set_defaults(run=_cmd_bench_evaluate)
    p = bench_commands.add_parser("all", help="geometry, synth, generate and evaluate benchmarks in one run")
    p.add_argument("--eval-count", type=_positive_int, default=10000, metavar="N",
                   help="generated models of the evaluation benchmark (10000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="the evaluation's sets and samples (0)")
    _add_protocol_options(p)
    _add_model_options(p)
    p.set_defaults(run=_cmd_bench_all)


def _add_protocol_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n-ref", type=_positive_int, default=2500, metavar="K", help="references per run (2500)")
    p.add_argument("--n-gen", type=_positive_int, metavar="M", help="generated models per run (default: all valid)")
    p.add_argument("--points", type=_positive_int, default=2000, metavar="P", help="points per cloud (2000)")
    p.add_argument("--runs", type=_positive_int, default=3, metavar="R", help="runs averaged (3)")
    p.add_argument("--no-center", action="store_true",
                   help="scale clouds by max |p| without centring them (DeepCAD, SkexGen)")
    search = p.add_mutually_exclusive_group()
    search.add_argument("--candidates", type=_positive_int, metavar="K",
                        help="exact pairs per row and column, best-estimated first (4; CPU default)")
    search.add_argument("--exact", action="store_true", help="exact COV/MMD search (default on cuda)")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON here")


def _add_evaluate_parser(commands) -> None:
    p = commands.add_parser("evaluate", help="COV, MMD, JSD, Valid, Novel, Unique against a reference set")
    p.add_argument("--generated", action="append", type=_named_dir, metavar="[NAME=]DIR",
                   help="a folder of *.recad.json or mesh files to evaluate (repeatable)")
    p.add_argument("--generate", type=_positive_int, metavar="N", help="generate N models first and evaluate them")
    p.add_argument("--generate-out", default="out/evaluate-generated", metavar="DIR",
                   help="where --generate writes (out/evaluate-generated)")
    p.add_argument("--reference", required=True, action="append", type=_named_dir, metavar="[NAME=]DIR",
                   help="the reference models or meshes (repeatable: one table each)")
    p.add_argument("--train", metavar="DIR", help="the training set (Novel; the baselines)")
    p.add_argument("--baselines", action="store_true",
                   help="add the resample-training-set and random-boxes rows (needs --train)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="subsets, samples, baselines, --generate (0)")
    _add_protocol_options(p)
    p.add_argument("--steps", type=_positive_int, default=25, metavar="K", help="--generate: sampling steps (25)")
    p.add_argument("--sampler", choices=("pndm", "ddpm"), default="pndm")
    p.add_argument("--mode", choices=("retrieval", "contour"), default="retrieval")
    p.add_argument("--batch-size", type=_positive_int, default=256, metavar="B")
    _add_model_options(p)
    p.set_defaults(run=_cmd_evaluate)


# --- parser ----------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="recad", description="RECAD: sketch-and-extrude CAD models with raster sketches.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    data = commands.add_parser("data", help="import, synthesize and summarize datasets")
    data_commands = data.add_subparsers(dest="data_command", metavar="DATA_COMMAND", required=True)
    p = data_commands.add_parser("import-deepcad", help="convert DeepCAD JSON files to *.recad.json")
    p.add_argument("src", metavar="SRC", help="a DeepCAD JSON file or a directory of them")
    p.add_argument("--out", required=True, metavar="DIR", help="where the *.recad.json files go")
    p.add_argument("--split", metavar="FILE", help="DeepCAD train/validation/test split JSON")
    p.set_defaults(run=_cmd_import_deepcad)
    p = data_commands.add_parser("stats", help="counts and histograms of a dataset")
    p.add_argument("dir", metavar="DIR", help="a directory of *.recad.json files (or one file)")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.set_defaults(run=_cmd_stats)
    p = data_commands.add_parser("compare", help="two datasets' statistics side by side, per bin")
    p.add_argument("reference", metavar="REFERENCE", help="the reference dataset (e.g. imported DeepCAD)")
    p.add_argument("other", metavar="OTHER", help="the dataset to compare with it (e.g. synthetic)")
    p.add_argument("--tolerance", type=float, default=0.10, help="allowed absolute share difference (0.10)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.set_defaults(run=_cmd_compare)
    p = data_commands.add_parser("synth", help="generate procedural mechanical parts as *.recad.json")
    p.add_argument("--count", type=_positive_int, required=True, metavar="N", help="unique models to write")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default 0); same seed, same files")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--max-extrusions", type=_positive_int, default=6, metavar="K",
                   help="most extrusions per model (default 6)")
    p.add_argument("--workers", type=_positive_int, default=1, metavar="W", help="processes (default 1)")
    p.add_argument("--split", type=_split_fractions, metavar="TRAIN/VAL/TEST",
                   help="write OUT/train, OUT/val, OUT/test with these fractions, e.g. 0.9/0.05/0.05")
    p.set_defaults(run=_cmd_synth)

    p = commands.add_parser("mesh", help="build models and write mesh files")
    p.add_argument("input", metavar="INPUT", help="a *.recad.json file or a dataset directory")
    p.add_argument("--out", required=True, metavar="DIR", help="where <id>.<format> and summary.json go")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument("--denormalize", action="store_true",
                   help="write in source units (the model's normalization) instead of [-1, 1]")
    p.add_argument("--source", choices=[s.value for s in LoopSource], default=LoopSource.AUTO.value,
                   help="auto: vector profiles where present; contour: always from the rasters")
    p.set_defaults(run=_cmd_mesh)

    p = commands.add_parser("preview", help="a PNG grid of rendered models from a dataset")
    p.add_argument("input", metavar="INPUT", help="a *.recad.json file or a dataset directory")
    p.add_argument("--out", required=True, metavar="PNG")
    p.add_argument("--count", type=_positive_int, default=16, metavar="N", help="models, picked at random (16)")
    p.add_argument("--columns", type=_positive_int, default=8, metavar="C")
    p.add_argument("--size", type=_positive_int, default=160, metavar="PX", help="pixels per model (160)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="which models are picked")
    p.add_argument("--labels", action="store_true", help="write each model's id under it")
    p.set_defaults(run=_cmd_preview)

    bench = commands.add_parser("bench", help="benchmarks")
    bench_commands = bench.add_subparsers(dest="bench_command", metavar="BENCH_COMMAND", required=True)
    p = bench_commands.add_parser("geometry", help="models per second from CADModel to a checked mesh")
    origin = p.add_mutually_exclusive_group()
    origin.add_argument("--data", metavar="DIR", help="time this dataset instead of the procedural set")
    origin.add_argument("--seed", type=int, metavar="S", help="synthetic models' seed (default 0)")
    p.add_argument("--count", type=_positive_int, metavar="N",
                   help="models to time (default: 100 synthetic, or the whole dataset)")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON here")
    p.set_defaults(run=_cmd_bench_geometry)
    p = bench_commands.add_parser("synth", help="models per second of recad data synth")
    p.add_argument("--count", type=_positive_int, default=2000, metavar="N", help="models (default 2000)")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1, metavar="W",
                   help="processes (default: all CPUs)")
    p.add_argument("--json", metavar="OUT", help="also write the result as JSON here")
    p.set_defaults(run=_cmd_bench_synth)
    _add_generation_parsers(commands, bench_commands)
    _add_evaluate_parser(commands)
    _add_bench_evaluate_parsers(bench_commands)
    add_train_parser(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one `recad` command; returns the exit code (2 for user errors)."""
    try:
        args = build_parser().parse_args(argv)
        return args.run(args)
    except SystemExit as exc:  # only --help gets here (errors raise UsageError): argparse printed it
        return int(exc.code or 0)
    except (RecadError, OSError) as exc:
        message = str(exc).replace("\n", " ")
        print(f"recad: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("recad: interrupted", file=sys.stderr)
        return 130
