"""``fixturekit check PART --layouts FILE.csv``: score and check the layouts a user gives."""

from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError
from .common import (
    EXIT_OK,
    add_face_ids_option,
    add_study_options,
    config_from_args,
    default,
    need_file,
    need_inputs,
    out_dir,
)

HELP = "score and check the layouts given in a CSV file"

#: the table printed on stdout, one row per layout
COLUMNS = ["layout_id", "status", "category", "p", "safety_factor", "min_clearance", "reason"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("check", help=HELP, description=HELP[0].upper() + HELP[1:] + ", with the same "
                       "access checks and force-closure test as a study; prints one row per layout.")
    p.add_argument("part", help="part file (STL, OBJ, PLY, OFF, 3MF, STEP, IGES)")
    given = p.add_mutually_exclusive_group(required=True)
    given.add_argument("--layouts", dest="layouts_csv", metavar="FILE.csv",
                       help="the layouts to score: a study's contacts.csv, or any CSV with its columns "
                            "layout_id, x, y, z, nx, ny, nz (unit inward normals; contact and role "
                            "optional), one row per contact, in the unit --layouts-units names; a study's "
                            "layouts.csv holds no contacts (required)")
    # the old name, kept working: in `study`, --contacts is a number of fixels, not a file
    given.add_argument("--contacts", dest="contacts_csv", metavar="FILE.csv", help=argparse.SUPPRESS)
    p.add_argument("--layouts-units", choices=("mm", "m", "in"),
                   help="the length unit of the layouts file's x, y, z" + default(
                       "the report unit a study recorded in the summary.json beside it, else --units"))
    p.add_argument("--out", metavar="DIR", help="also write the report files here" + default("none: print only"))
    add_face_ids_option(p)
    add_study_options(p, contacts=False, catalog=False)
    p.set_defaults(run=run)
    return p


def layouts_file(args: argparse.Namespace) -> tuple[str, bool]:
    """The layouts file named by ``--layouts`` or by the deprecated ``--contacts``, and which one."""
    if args.contacts_csv is not None:
        if args.layouts_csv is not None:
            raise ConfigError("--contacts is the old name of --layouts: give only --layouts")
        return args.contacts_csv, True
    if args.layouts_csv is None:
        raise ConfigError("check needs --layouts FILE.csv (the layouts to score)")
    return args.layouts_csv, False


def run(args: argparse.Namespace) -> int:
    path, deprecated = layouts_file(args)
    # bad options and mistyped paths are refused before the imports below
    config = config_from_args(args)
    need_inputs(args, [args.part])
    need_file(path, "layouts")
    # imported here: `fixturekit --help` and a bad option should not wait for the numerical stack
    from ..report import write_report
    from ..report.units import report_view
    from ..study.check import check_layouts_given, read_contacts_csv

    contacts = read_contacts_csv(path, units=config.units, file_units=args.layouts_units)
    result = check_layouts_given(args.part, contacts, config, face_ids=args.face_ids)
    if args.out:
        write_report(result, out_dir(args.out))
    # the printed lengths are in the report's unit, as the files' are
    sys.stdout.write(report_view(result).layouts[COLUMNS].to_string(index=False) + "\n")
    if deprecated:  # after the work: bad input still gets exactly one line on stderr
        sys.stderr.write("fixturekit: note: check --contacts FILE is deprecated; use --layouts FILE\n")
    return EXIT_OK
