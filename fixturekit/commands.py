"""Implementations of the command-line subcommands (``fixturekit study`` and friends).

Each ``cmd_NAME(args)`` takes the parsed arguments and returns the exit status. Errors a user can
fix are raised as PartError / ConfigError and turned into one line and status 2 by :mod:`cli`.
"""

from __future__ import annotations

import argparse


def cmd_study(args: argparse.Namespace) -> int:
    raise NotImplementedError("study: being built")


def cmd_check(args: argparse.Namespace) -> int:
    raise NotImplementedError("check: being built")


def cmd_faces(args: argparse.Namespace) -> int:
    raise NotImplementedError("faces: being built")


def cmd_batch(args: argparse.Namespace) -> int:
    from .batch import batch_command

    return batch_command(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import sweep_command

    return sweep_command(args)
