"""The entry point: parse, set up logging, run the command, turn user errors into exit status 2."""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence

from ..errors import FixturekitError
from .common import EXIT_BAD_INPUT, EXIT_OK
from .parser import build_parser

__all__ = ["main"]


def _setup_logging(quiet: bool, verbose: bool) -> None:
    level = logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    root = logging.getLogger("fixturekit")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``fixturekit ARGS`` and return its exit status (0, 1 or 2; 130 when interrupted)."""
    args = build_parser().parse_args(argv)
    _setup_logging(args.quiet, args.verbose)
    try:
        return args.run(args)
    except FixturekitError as exc:  # PartError, ConfigError and the rest: the user can fix it
        sys.stderr.write(f"fixturekit: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("fixturekit: interrupted\n")
        return 130
    except BrokenPipeError:
        return EXIT_OK
