"""`recad bench generate`: models per second of `recad generate`, per stage and per step count."""

from __future__ import annotations

import argparse

from .. import defaults
from ..options import Sampling
from .shared import add_json_option, add_model_options, load_pipeline, positive_int, write_json


def _steps_list(text: str) -> tuple[int, ...]:
    try:
        steps = tuple(int(x) for x in text.split(","))
    except ValueError:
        steps = ()
    if not steps or min(steps) < 1:
        raise argparse.ArgumentTypeError(f"expected positive step counts like 10,25,50, got {text!r}")
    return steps


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("generate", help="models per second of recad generate, per stage and per step count")
    p.add_argument("--count", type=positive_int, default=defaults.BENCH_GENERATE_COUNT, metavar="N",
                   help=f"models per run ({defaults.BENCH_GENERATE_COUNT})")
    p.add_argument("--steps", type=positive_int, default=defaults.STEPS, metavar="K",
                   help=f"steps of the per-stage run ({defaults.STEPS})")
    p.add_argument("--steps-list", type=_steps_list, default=defaults.BENCH_STEPS, metavar="K,K,...",
                   help=f"PNDM step counts of the speed/quality table ({','.join(map(str, defaults.BENCH_STEPS))})")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S")
    p.add_argument("--batch-size", type=positive_int, default=defaults.BATCH_SIZE, metavar="B",
                   help=f"models per batch ({defaults.BATCH_SIZE})")
    p.add_argument("--allow-pieces", action="store_true",
                   help="time generation without the one-piece rule (no candidates drawn again)")
    add_json_option(p)
    add_model_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.bench import bench_generate, format_bench_generate

    sampling = Sampling(steps=args.steps, batch_size=args.batch_size, device=args.device,
                        allow_pieces=args.allow_pieces)
    result = bench_generate(load_pipeline(args), count=args.count, seed=args.seed, sampling=sampling,
                            steps_list=args.steps_list)
    print(format_bench_generate(result), end="")
    write_json(args.json, result)
    return 0
