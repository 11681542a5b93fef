"""`recad bench samplers`: models/s and COV / MMD / JSD of each sampler at each step count,
against a reference folder, over a few runs (the baseline's run-to-run spread is the bar)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import defaults
from ..evaluation.bench import (
    BASELINE,
    BENCH_SAMPLER_STEPS,
    BENCH_SAMPLERS,
    bench_samplers,
    format_bench_samplers,
    sampler_grid,
)
from ..fileio import write_atomic
from ..options import Mode, Sampler, Sampling
from .bench_generate import _steps_list
from .evaluate import add_protocol_options, protocol_of
from .shared import UsageError, add_model_options, load_pipeline, positive_int, write_json


def _samplers(text: str) -> tuple[Sampler, ...]:
    try:
        return tuple(Sampler(x.strip()) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected samplers like pndm,dpmsolver++,ddim (of "
                                         f"{', '.join(s.value for s in Sampler)}), got {text!r}") from None


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("samplers", help="models/s and COV/MMD/JSD of each sampler and step count against "
                                             "reference parts")
    p.add_argument("--reference", required=True, metavar="DIR",
                   help="the reference *.recad.json models or mesh files (e.g. the Fusion validation split)")
    p.add_argument("--count", type=positive_int, default=defaults.BENCH_GENERATE_COUNT, metavar="N",
                   help=f"models from noise per setting and run ({defaults.BENCH_GENERATE_COUNT})")
    p.add_argument("--samplers", type=_samplers, default=BENCH_SAMPLERS, metavar="S,S,...",
                   help=f"samplers compared ({','.join(s.value for s in BENCH_SAMPLERS)})")
    p.add_argument("--steps-list", type=_steps_list, default=BENCH_SAMPLER_STEPS, metavar="K,K,...",
                   help=f"step counts of each sampler ({','.join(map(str, BENCH_SAMPLER_STEPS))}); the grid must "
                        f"hold the baseline, {BASELINE[0].value} at {BASELINE[1]}")
    p.add_argument("--seed", type=int, default=defaults.SEED, metavar="S",
                   help=f"run r generates from S+r and evaluates with S+r ({defaults.SEED})")
    p.add_argument("--mode", choices=[m.value for m in Mode], default=defaults.MODE,
                   help=f"where the sketches' curves come from ({defaults.MODE})")
    p.add_argument("--batch-size", type=positive_int, default=defaults.BATCH_SIZE, metavar="B",
                   help=f"models per batch ({defaults.BATCH_SIZE})")
    p.add_argument("--allow-pieces", action="store_true",
                   help="time generation without the one-piece rule (no candidates drawn again)")
    p.add_argument("--markdown", metavar="OUT", help="also write the table here")
    add_protocol_options(p)
    add_model_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.evaluate import load_set

    sampler_grid(args.samplers, args.steps_list)  # before anything loads
    if not Path(args.reference).is_dir():
        raise UsageError(f"--reference {args.reference}: no such directory")
    protocol = protocol_of(args)
    reference = load_set(args.reference)
    if reference.valid == 0:
        raise UsageError(f"no valid models or meshes in --reference {args.reference}")
    sampling = Sampling(mode=args.mode, batch_size=args.batch_size, device=args.device, allow_pieces=args.allow_pieces)
    result = bench_samplers(load_pipeline(args), reference, protocol, count=args.count, seed=args.seed,
                            runs=args.runs, samplers=args.samplers, steps_list=args.steps_list, sampling=sampling,
                            progress=lambda line: print(line, flush=True))
    table = format_bench_samplers(result)
    print(table, end="")
    if args.markdown:
        write_atomic(Path(args.markdown), table)
        print(f"markdown: {args.markdown}")
    write_json(args.json, result)
    return 0
