"""The ``fixturekit`` command as the workbench runs it: the recorded command line, its environment.

``fixturekit freecad install`` records, in ``fixturekit.json`` next to this file, the command line
that runs the fixturekit which installed the workbench. FreeCAD's Python cannot import fixturekit's
stack, so every study and check is that command in a subprocess with FreeCAD's ``PYTHON*``
variables removed; a failure is :class:`FixturekitError` holding the command's last stderr line.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

__all__ = ["MOD_DIR", "SETTINGS_FILE", "FixturekitError", "command", "command_flags", "environment",
           "run_fixturekit"]

#: this module's folder (the installed workbench)
MOD_DIR = Path(__file__).resolve().parent
#: written by ``fixturekit freecad install``: the command line to run and fixturekit's version
SETTINGS_FILE = MOD_DIR / "fixturekit.json"


class FixturekitError(Exception):
    """A study or check that failed: the message is the command's one-line error."""


def command() -> list[str]:
    """The command line that runs fixturekit, as ``fixturekit freecad install`` recorded it."""
    try:
        settings = json.loads(SETTINGS_FILE.read_text(encoding="utf-8"))
        return [str(c) for c in settings["command"]]
    except (OSError, ValueError, KeyError, TypeError):
        raise FixturekitError(f"fixturekit: error: {SETTINGS_FILE} is missing or unreadable: "
                              "run `fixturekit freecad install` again") from None


def environment() -> dict:
    """The environment fixturekit runs in: FreeCAD's, less its PYTHON* variables."""
    return _environment()


def _environment() -> dict:
    # FreeCAD's own Python settings must not reach fixturekit's interpreter (another Python, another
    # numpy): that is the "numpy.dtype size changed" failure
    return {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}


def run_fixturekit(args: list[str], *, timeout: float | None = None) -> subprocess.CompletedProcess:
    """Run ``fixturekit ARGS``; a non-zero exit raises FixturekitError with its last stderr line."""
    cmd = command() + [str(a) for a in args]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, env=_environment(), timeout=timeout,
                              stdin=subprocess.DEVNULL, check=False)
    except FileNotFoundError:
        raise FixturekitError(f"fixturekit: error: {cmd[0]} not found: run `fixturekit freecad install` "
                              "again from the fixturekit you mean to use") from None
    except subprocess.TimeoutExpired:
        raise FixturekitError(f"fixturekit: error: {args[0]} did not finish in {timeout:g} s") from None
    if proc.returncode != 0:
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        raise FixturekitError(lines[-1] if lines else f"fixturekit: error: {args[0]} exited with "
                              f"status {proc.returncode}")
    return proc


_FLAGS_CACHE: dict = {}


def command_flags(name: str) -> frozenset:
    """The options ``fixturekit NAME --help`` lists (found at run time: newer commands have more)."""
    key = (tuple(command()), name)
    if key not in _FLAGS_CACHE:
        text = run_fixturekit([name, "--help"]).stdout
        _FLAGS_CACHE[key] = frozenset(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", text))
    return _FLAGS_CACHE[key]
