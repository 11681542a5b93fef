"""The `recad` subcommands, one module per leaf command. Each module has
`add_parser(subparsers)`, which registers the command with `set_defaults(run=run)`, and
`run(args) -> int`; `add_commands` builds the tree: the top-level commands and the `data`,
`export` and `bench` groups. Modules import torch and other heavy libraries only inside `run`.

May import: anything in recad_core but `cli`; the rooms below hold the work, a command
parses its arguments, calls one of them and prints."""

from __future__ import annotations

import argparse

from . import (
    bench_all,
    bench_evaluate,
    bench_generate,
    bench_geometry,
    bench_samplers,
    bench_synth,
    compare,
    evaluate,
    export_onnx,
    generate,
    import_deepcad,
    import_fusion360,
    interpolate,
    merge_shards,
    mesh,
    models,
    preview,
    stats,
    synth,
    train,
)

#: `recad data ...`, in help order.
DATA = (import_deepcad, import_fusion360, stats, compare, synth)
#: `recad export ...`, in help order.
EXPORT = (export_onnx,)
#: `recad bench ...`, in help order.
BENCH = (bench_geometry, bench_synth, bench_generate, bench_samplers, bench_evaluate, bench_all)
#: The other top-level commands, in help order (after data, before export and bench).
TOP = (mesh, preview, generate, merge_shards, interpolate, evaluate, train, models)


def _group(commands: argparse._SubParsersAction, name: str, help: str, modules) -> None:
    group = commands.add_parser(name, help=help).add_subparsers(dest=f"{name}_command",
                                                                 metavar=f"{name.upper()}_COMMAND", required=True)
    for module in modules:
        module.add_parser(group)


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Register every command on the top-level subparsers."""
    _group(commands, "data", "import, synthesize and summarize datasets", DATA)
    for module in TOP:
        module.add_parser(commands)
    _group(commands, "export", "export a pipeline's networks for other runtimes", EXPORT)
    _group(commands, "bench", "benchmarks", BENCH)
