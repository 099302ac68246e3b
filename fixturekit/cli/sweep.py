"""``fixturekit sweep PART --out DIR --set NAME=V1,V2,...``: one study per combination of values.

Exit status 0 when every variant succeeded, 1 when some failed, 2 for bad arguments (an unknown
field or a bad value names it).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ..config import parse_sets
from .common import (
    add_engine_options,
    add_out_option,
    add_study_options,
    default,
    exit_status,
    out_dir,
    run_with_progress,
    runs_config,
)

log = logging.getLogger("fixturekit")

HELP = "what-if grid of configuration variants for one part"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("sweep", help=HELP, description="Study one part under every combination of the "
                       "--set values (and of the --config file's [sweep] table): one folder per variant, "
                       "sweep.csv and sweep.html in --out.")
    p.add_argument("part", help="part file")
    add_out_option(p)
    p.add_argument("--set", action="append", default=[], dest="sets", metavar="NAME=V1,V2,...",
                   help="a configuration field and its values (repeatable; ';' separates the items of a "
                        "list field)" + default("the [sweep] table of --config"))
    add_engine_options(p)
    add_study_options(p, set_option=False)
    p.set_defaults(run=run)
    return p


def run(args: argparse.Namespace) -> int:
    config = runs_config(args, [args.part])  # mistyped paths are refused before the imports below
    # imported here: `fixturekit --help` and a bad option should not wait for pandas and the rest
    from ..runs.sweep import read_sweep_table, run_sweep, sweep_grid

    grid: dict[str, list] = read_sweep_table(args.config) if getattr(args, "config", None) else {}
    grid.update(parse_sets(args.sets))
    variants = sweep_grid(config, grid)  # bad names and values fail here, before any work
    part = Path(args.part)
    out = out_dir(args.out)
    table = run_with_progress(len(variants), lambda progress: run_sweep(
        part, grid, config, out_dir=out, workers=args.workers, engine=args.engine,
        scheduler=args.scheduler, progress=progress), "variant")
    log.info("sweep: %d variant(s), %d failed; %s", len(table), int((table["status"] != "ok").sum()),
             out / "sweep.html")
    return exit_status(table)
