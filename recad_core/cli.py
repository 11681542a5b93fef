"""The `recad` command line: the parser built from `commands/`, and the top-level boundary.

Every user error (bad arguments, a missing input, a dataset with no models) is one line,
`recad: error: ...`, on stderr and exit code 2, never a traceback. A model that cannot be
built or exported is a result to count, not an error: batch runs go on past it. Anything
else is a bug in RECAD or a library: the `recad` logger reports it with its traceback and
the exit code is 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import NoReturn

from .commands import add_commands
from .commands.shared import EXIT_USAGE, UsageError
from .errors import RecadError

#: The exit code of an unexpected error (a bug), logged with its traceback.
EXIT_BUG = 1
EXIT_INTERRUPTED = 130
log = logging.getLogger("recad")


class _Parser(argparse.ArgumentParser):
    """argparse prints usage and exits on a bad argument; we want one line and a return code."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="recad", description="RECAD: sketch-and-extrude CAD models with raster sketches.")
    add_commands(parser.add_subparsers(dest="command", metavar="COMMAND", required=True))
    return parser


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever sys.stderr is when a record comes (tests and callers swap it)."""

    def __init__(self) -> None:
        super().__init__()
        self.setFormatter(logging.Formatter("recad: %(levelname)s: %(message)s"))

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:  # StreamHandler.__init__ sets it; sys.stderr is used instead
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run one `recad` command; returns the exit code (2 for user errors, 1 for bugs)."""
    handler = _StderrHandler()  # the `recad` logger's records reach the user while the command runs
    log.addHandler(handler)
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
        return EXIT_INTERRUPTED
    except Exception:  # the top-level boundary: a bug, reported with its traceback
        log.exception("unexpected error (a bug in RECAD or a library it uses; please report it with this "
                      "traceback)")
        return EXIT_BUG
    finally:
        log.removeHandler(handler)
