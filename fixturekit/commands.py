"""Implementations of the command-line subcommands (``fixturekit study`` and friends).

Each ``cmd_NAME(args)`` takes the parsed arguments and returns the exit status. Errors a user can
fix are raised as PartError / ConfigError and turned into one line and status 2 by :mod:`cli`.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import time
from pathlib import Path

from .cli import EXIT_OK, config_from_args, out_dir

log = logging.getLogger("fixturekit")


def _progress(quiet: bool):
    """A progress callback for long stages: a bar on a terminal, log lines otherwise."""
    if quiet or not log.isEnabledFor(logging.INFO):
        return None, lambda: None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bars: dict[str, tqdm] = {}

        def show(stage: str, done: int, total: int) -> None:
            bar = bars.get(stage)
            if bar is None:
                bar = bars[stage] = tqdm(total=total, desc=stage, unit="layout", leave=False)
            bar.total = total
            bar.n = done
            bar.refresh()

        return show, lambda: [b.close() for b in bars.values()]

    last: dict[str, float] = {}

    def line(stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if now - last.get(stage, 0.0) >= 5.0 or done >= total:
            last[stage] = now
            log.info("%s: %d/%d layouts", stage, done, total)

    return line, lambda: None


def _say_result(result, out: Path | None) -> None:
    for warning in result.part.warnings:
        log.warning("%s: warning: %s", result.part.name, warning)
    best = result.summary["best"]
    counts = result.summary["counts"]
    if best is None:
        log.info("%s: no accessible force-closure layout among %d evaluated%s", result.part.name,
                 counts["layouts_evaluated"], f" (report: {out / 'report.html'})" if out else "")
    else:
        log.info("%s: %d accessible force-closure layouts; best p = %.4g (safety factor %.3g)%s",
                 result.part.name, counts["ranked"], best["p"], best["safety_factor"],
                 f"; report: {out / 'report.html'}" if out else "")


def cmd_study(args: argparse.Namespace) -> int:
    from .report import write_report
    from .study import run_study

    config = config_from_args(args)
    # the folder is made before the study, so that a bad --out fails at once, not after the work;
    # one made here is removed again if the study fails, so bad input leaves nothing behind
    existed = Path(args.out).exists()
    out = out_dir(args.out)
    progress, close = _progress(args.quiet)
    try:
        result = run_study(args.part, config, progress=progress)
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    finally:
        close()
    write_report(result, out)
    _say_result(result, out)
    return EXIT_OK


def cmd_check(args: argparse.Namespace) -> int:
    from .study import check_layouts_given, read_contacts_csv

    config = config_from_args(args)
    contacts = read_contacts_csv(args.contacts_csv)
    result = check_layouts_given(args.part, contacts, config)
    if args.out:
        from .report import write_report

        write_report(result, out_dir(args.out))
    cols = ["layout_id", "status", "category", "p", "safety_factor", "min_clearance", "reason"]
    sys.stdout.write(result.layouts[cols].to_string(index=False) + "\n")
    return EXIT_OK


def cmd_faces(args: argparse.Namespace) -> int:
    from .study import faces_table, prepare_part

    config = config_from_args(args)
    # segmentation only: an open surface can still be segmented, so no solid is required
    part, config, faces, candidates, kept = prepare_part(args.part, config, require_solid=False)
    table = faces_table(faces, candidates, kept)  # the same columns as a study's faces.csv
    if args.out:
        from .report.writers import FACE_COLUMNS, faces_for_csv, write_table

        path = write_table(faces_for_csv(table), out_dir(args.out) / "faces.csv", FACE_COLUMNS, name="faces")
        log.info("%s: %d faces written to %s", part.name, len(table), path)
    else:
        cols = [c for c in ("face_id", "kind", "area", "n_triangles", "normal", "radius", "candidates")
                if c in table.columns]
        sys.stdout.write(table[cols].to_string(index=False) + "\n")
    for w in part.warnings:
        log.warning("%s: warning: %s", part.name, w)
    return EXIT_OK


def cmd_batch(args: argparse.Namespace) -> int:
    from .batch import batch_command

    return batch_command(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import sweep_command

    return sweep_command(args)
