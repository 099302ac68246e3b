"""``fixturekit batch PART... --out DIR``: study many parts; resumable. Exit 0, or 1 if some failed."""

from __future__ import annotations

import argparse

from .common import (
    add_engine_options,
    add_out_option,
    add_study_options,
    exit_status,
    out_dir,
    run_with_progress,
    runs_config,
)

HELP = "study many parts; resumable"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("batch", help=HELP, description="Study many parts with one configuration, in "
                       "parallel: one report folder per part, batch.csv and index.html in --out. A rerun "
                       "skips finished parts; exit status 1 when some parts failed.")
    p.add_argument("parts", nargs="+", metavar="PART", help="part files")
    add_out_option(p, url=True)
    add_engine_options(p)
    add_study_options(p)
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    # a missing --config is refused at once; a missing part is that part's failed row
    config = runs_config(args, url_out=True)
    # imported here: `fixturekit --help` and a bad option should not wait for pandas and the rest
    from ..runs.batch import check_paths, run_batch

    out = out_dir(args.out, url=True)
    paths = check_paths(args.parts, "PART")
    table = run_with_progress(len(paths), lambda progress: run_batch(
        paths, out, config, workers=args.workers, engine=args.engine, scheduler=args.scheduler,
        progress=progress), "part")
    return exit_status(table)
