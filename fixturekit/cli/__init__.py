"""The ``fixturekit`` command line: the parser, one module per command, progress and printing.

This package is the only one that parses arguments, draws progress bars or writes to the
terminal; the library below it raises and returns (and logs). Exit status: 0 on success (also
when no force-closure layout exists: the report says so); 1 from ``batch`` or ``sweep`` when
some parts or variants failed while the others finished; 2 for bad input or configuration, with
one line on stderr naming the file or option, and no traceback.

Modules: :mod:`.main` (the entry point), :mod:`.parser` (the argument parser),
:mod:`.common` (options shared by the commands, the configuration they build, exit statuses),
:mod:`.progress` (bars and progress lines), and one module per command: :mod:`.study`,
:mod:`.check`, :mod:`.faces`, :mod:`.batch`, :mod:`.sweep`, :mod:`.freecad`.
"""

from __future__ import annotations

from .common import EXIT_BAD_INPUT, EXIT_OK, EXIT_SOME_FAILED
from .main import main
from .parser import build_parser

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_SOME_FAILED", "build_parser", "main"]
