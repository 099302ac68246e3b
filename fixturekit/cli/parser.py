"""The argument parser of ``fixturekit``: global options, then one subparser per command module."""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from . import batch, check, faces, freecad, study, sweep
from .common import EXIT_BAD_INPUT, default

__all__ = ["DESCRIPTION", "build_parser"]

#: what ``fixturekit --help`` says first
DESCRIPTION = """\
Design fixtures for machined parts. fixturekit reads a part (STL, OBJ, PLY, OFF, 3MF, STEP,
IGES), finds the smooth faces a fixture element (locator, support, clamp) can touch, searches
layouts of fixels, rejects those that collide or cannot be reached, scores the rest with an
exact force-closure test, and writes ranked HTML and CSV reports."""

EPILOG = """\
examples:
  fixturekit study part.stl --out reports/part
  fixturekit check part.stl --layouts my_layouts.csv
  fixturekit batch parts/*.stl --out reports/batch --workers 2
  fixturekit sweep part.stl --out reports/sweep --set mu=0.2,0.3,0.5
  fixturekit freecad install

exit status: 0 on success (also when no force-closure layout exists), 1 when some parts or
variants of a batch or sweep failed, 2 for bad input (one line on stderr)."""

#: the command modules, in the order ``--help`` lists them
COMMANDS = (study, check, faces, batch, sweep, freecad)


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, as every other bad input does."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"fixturekit: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    """The whole command line; each parsed namespace's ``run(args)`` runs its command."""
    parser = _Parser(prog="fixturekit", description=DESCRIPTION, epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"fixturekit {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress, warnings only" + default("off"))
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging" + default("off"))
    # the same flags after the subcommand (fixturekit study PART -q) without clobbering the above
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress, warnings only" + default("off"))
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="debug logging" + default("off"))
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    _add = sub.add_parser

    def add_parser(name, **kwargs):
        return _add(name, parents=[common], **kwargs)

    sub.add_parser = add_parser  # type: ignore[method-assign]
    for command in COMMANDS:
        command.add_parser(sub)
    return parser
