"""``fixturekit study PART --out DIR``: design fixture layouts for one part and write its report."""

from __future__ import annotations

import argparse
import contextlib
import logging
from pathlib import Path

from ..errors import ConfigError
from .common import (
    EXIT_OK,
    add_face_ids_option,
    add_out_option,
    add_study_options,
    config_from_args,
    default,
    need_inputs,
    out_dir,
)

log = logging.getLogger("fixturekit")

HELP = "design fixture layouts for one part"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("study", help=HELP, description=HELP[0].upper() + HELP[1:] + ": report.html, "
                       "layouts.csv, contacts.csv, faces.csv and summary.json in --out.")
    p.add_argument("part", help="part file (STL, OBJ, PLY, OFF, 3MF, STEP, IGES)")
    add_out_option(p)
    p.add_argument("--seed-layouts", metavar="FILE.csv",
                   help="warm starts: layouts (layout_id, x, y, z; e.g. another study's contacts.csv, "
                        "whose first 64 layouts are used) scored and searched from; the best reported "
                        "is never worse than an accessible seed" + default("none"))
    p.add_argument("--workers", type=int, metavar="W",
                   help="processes that share the study's work (access checks, LPs, refinements, "
                        "fixture analysis, build); the result does not depend on it" + default(1))
    add_face_ids_option(p)
    add_study_options(p)
    p.set_defaults(run=run)
    return p


def say_result(result, out: Path | None) -> None:
    """The study's outcome in one line (and the part's load warnings), on the log."""
    for warning in result.part.warnings:
        log.warning("%s: warning: %s", result.part.name, warning)
    best = result.summary["best"]
    counts = result.summary["counts"]
    if result.summary.get("verdict") and result.config.fixture.scheme != "free":
        # the fixture's answer in words: what a shop needs to know first
        log.info("%s: %s%s", result.part.name, result.summary["verdict"],
                 f" Report: {out / 'report.html'}" if out else "")
        return
    if best is None:
        why = result.summary.get("note")
        log.info("%s: no accessible force-closure layout among %d evaluated%s%s", result.part.name,
                 counts["layouts_evaluated"], f"; {why}" if why else "",
                 f" (report: {out / 'report.html'})" if out else "")
    else:
        bound = best.get("p_is_bound")
        log.info("%s: %d accessible force-closure layouts; best p %s %.4g (safety factor %s%.3g)%s",
                 result.part.name, counts["ranked"], "<=" if bound else "=", best["p"],
                 ">= " if bound else "", best["safety_factor"],
                 f"; report: {out / 'report.html'}" if out else "")


def run(args: argparse.Namespace) -> int:
    # mistyped paths and bad options are refused before the imports below
    need_inputs(args, [args.part])
    config = config_from_args(args)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    # imported here, not at the top: `fixturekit --help` and a bad option should not wait for
    # numpy, trimesh, fcl and cvxpy to load
    from ..report import write_report
    from ..study.pipeline import run_study
    from ..study.seeds import read_seed_layouts
    from .progress import stage_progress

    # a study's contacts.csv records its unit in the summary.json beside it
    seeds = read_seed_layouts(args.seed_layouts, units=config.units) if args.seed_layouts else None
    # the folder is made before the study, so that a bad --out fails at once, not after the work;
    # one made here is removed again if the study fails, so bad input leaves nothing behind
    existed = Path(args.out).exists()
    out = out_dir(args.out)
    progress, close = stage_progress(args.quiet)
    try:
        result = run_study(args.part, config, progress=progress, seed_layouts=seeds,
                           workers=args.workers or 1, face_ids=args.face_ids)
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    finally:
        close()
    write_report(result, out)
    say_result(result, out)
    return EXIT_OK


__all__ = ["add_parser", "run", "say_result"]
