"""`recad models`: the bundled models `--model NAME` chooses from, where each lives, whether it
is installed, and the terms each may be used under (a folder's NOTICE)."""

from __future__ import annotations

import argparse

from .. import defaults
from ..generation import bundled


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("models", help="list the bundled models (--model NAME), installed or not, and their "
                                           "licences")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    for model in bundled.MODELS.values():
        default = " (default)" if model.name == defaults.MODEL else ""
        print(f"{model.name}{default}: {'installed' if model.installed else 'not installed'} in {model.folder}")
        print(f"  trained on {model.trained_on}")
        print(f"  licence: {model.licence}")
        if not model.installed:
            print(f"  to install: {model.how_to_install}")
    print(f"default {defaults.MODEL}: {defaults.MODEL_REASON}")
    return 0
