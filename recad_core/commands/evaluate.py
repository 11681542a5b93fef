"""`recad evaluate`: COV, MMD, JSD, Valid, Novel, Unique and OnePiece of generated sets
against reference sets (the protocol is `evaluate.py`'s). The protocol options are shared with
`recad bench evaluate` and `recad bench all`."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from .. import defaults
from .shared import (
    UsageError,
    add_json_option,
    add_model_options,
    add_sampling_options,
    check_device,
    load_pipeline,
    output_dir,
    positive_int,
    write_json,
)
from ..options import sampling_of


def _named_dir(text: str) -> tuple[str, str]:
    """NAME=DIR or DIR (named after the folder)."""
    name, sep, folder = text.partition("=")
    return (name, folder) if sep and name else (Path(text).name or text, text)


def add_protocol_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n-ref", type=positive_int, default=defaults.EVAL_N_REF, metavar="K",
                   help=f"references per run ({defaults.EVAL_N_REF})")
    p.add_argument("--n-gen", type=positive_int, metavar="M", help="generated models per run (default: all valid)")
    p.add_argument("--points", type=positive_int, default=defaults.EVAL_POINTS, metavar="P",
                   help=f"points per cloud ({defaults.EVAL_POINTS})")
    p.add_argument("--runs", type=positive_int, default=defaults.EVAL_RUNS, metavar="R",
                   help=f"runs averaged ({defaults.EVAL_RUNS})")
    p.add_argument("--no-center", action="store_true",
                   help="scale clouds by max |p| without centring them (DeepCAD, SkexGen)")
    search = p.add_mutually_exclusive_group()
    search.add_argument("--candidates", type=positive_int, metavar="K",
                        help=f"exact pairs per row and column, best-estimated first ({defaults.EVAL_CANDIDATES}; "
                             f"CPU default)")
    search.add_argument("--exact", action="store_true", help="exact COV/MMD search (default on cuda)")
    add_json_option(p)


def protocol_of(args: argparse.Namespace):
    from ..evaluation.evaluate import Protocol

    check_device(args.device)
    exact = args.exact or (args.device == "cuda" and args.candidates is None)
    return Protocol(points=args.points, n_ref=args.n_ref, n_gen=args.n_gen, runs=args.runs, seed=args.seed,
                    center=not args.no_center, device=args.device,
                    candidates=None if exact else (args.candidates or defaults.EVAL_CANDIDATES))


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("evaluate", help="COV, MMD, JSD, Valid, Novel, Unique, OnePiece against a reference set")
    p.add_argument("--generated", action="append", type=_named_dir, metavar="[NAME=]DIR",
                   help="a folder of *.recad.json or mesh files to evaluate (repeatable)")
    p.add_argument("--generate", type=positive_int, metavar="N", help="generate N models first and evaluate them")
    p.add_argument("--generate-out", default=defaults.EVAL_GENERATE_OUT, metavar="DIR",
                   help=f"where --generate writes ({defaults.EVAL_GENERATE_OUT})")
    p.add_argument("--reference", required=True, action="append", type=_named_dir, metavar="[NAME=]DIR",
                   help="the reference models or meshes (repeatable: one table each)")
    p.add_argument("--train", metavar="DIR", help="the training set (Novel; the baselines)")
    p.add_argument("--baselines", action="store_true",
                   help="add the resample-training-set and random-boxes rows (needs --train)")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S",
                   help=f"subsets, samples, baselines, --generate ({defaults.SEED})")
    p.add_argument("--brep-limit", type=positive_int, metavar="K",
                   help="Valid (B-rep): check the STEP B-rep of only the first K models of each evaluated set "
                        "(about 0.1 s a part; default all)")
    p.add_argument("--folds", type=positive_int, default=1, metavar="K",
                   help="split each reference set into K folds by design (a file's name less its last _NNNN; "
                        "fold: CRC-32 of the design mod K) and measure every run against each fold, mean ± sd over "
                        "the runs x K (1: no folds); --n-ref caps each fold, so with folds the 3x-references rule "
                        "means --n-gen about 3x one fold's size")
    add_protocol_options(p)
    add_sampling_options(p, prefix="--generate: ")
    add_model_options(p)
    p.set_defaults(run=run)


def _print_progress(line: str) -> None:
    print(line, flush=True)


def run(args: argparse.Namespace) -> int:
    from ..evaluation import evaluate as ev
    from ..hardware import device_hardware

    clock = time.perf_counter()
    protocol = replace(protocol_of(args), folds=args.folds)  # --folds is evaluate's own, not the benches'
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
    brep = {"brep": True, "brep_limit": args.brep_limit}  # the evaluated sets' B-rep check, not the references'
    methods = [ev.load_set(folder, name, **brep) for name, folder in args.generated or []]
    if args.generate:
        from ..batch.generate import run_generate

        out = output_dir(args.generate_out)
        run_generate(load_pipeline(args), out, count=args.generate, seed=args.seed, fmt="json",
                     sampling=sampling_of(args), progress=False)
        allowed = ", pieces allowed" if args.allow_pieces else ""
        model = args.weights or args.model or defaults.MODEL
        name = f"RECAD {model} ({args.mode}, {args.steps} steps, {args.box_steps} box steps{allowed})"
        methods.append(ev.load_set(out, name, **brep))
    references = [ev.load_set(folder, name) for name, folder in args.reference]
    empty = [r.name for r in references if r.valid == 0]
    if empty:
        raise UsageError(f"no valid models or meshes in reference {', '.join(empty)}")
    train, train_keys = ev.train_keys_of(args.train) if args.train else ([], None)
    if args.baselines:
        count = methods[0].total  # as many as the first evaluated set had outputs
        methods.append(ev.models_set("resample training set (ceiling)", ev.resample_baseline(train, count, args.seed),
                                     **brep))
        methods.append(ev.models_set("random boxes + training sketches (floor)",
                                     ev.random_boxes_baseline(train, count, args.seed), **brep))
    empty = [m.name for m in methods if m.valid == 0]
    if empty:
        raise UsageError(f"no valid models or meshes in: {', '.join(empty)}")
    print(f"evaluating {', '.join(f'{m.name} ({m.valid} valid of {m.total})' for m in methods)} against "
          f"{', '.join(f'{r.name} ({r.valid} valid)' for r in references)}", flush=True)
    result = ev.evaluate(methods, references, protocol, train_keys, progress=_print_progress)
    result["hardware"] = device_hardware(args.device)
    result["seconds"] = time.perf_counter() - clock
    print(ev.format_table(result), end="")
    print(f"total {result['seconds']:.0f} s")
    write_json(args.json, result)
    return 0
