"""The command line: a thin layer over the Python API.

Exit status: 0 on success (also when no force-closure layout exists: the report says so); 1 from
``batch`` or ``sweep`` when some parts or variants failed while the others finished; 2 for bad
input or configuration, with one line on stderr and no traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from . import __version__
from .errors import ConfigError, FixturekitError, PartError

log = logging.getLogger("fixturekit")

EXIT_OK = 0
EXIT_SOME_FAILED = 1
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with status 2 and one line, as every other bad input does."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"fixturekit: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _add_study_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="study configuration (TOML)")
    p.add_argument("--contacts", type=int, metavar="M", help="contacts (fixels) per layout, 3 to 8")
    p.add_argument("--min-contacts", type=int, metavar="M",
                   help="also search layouts with fewer fixels, down to M (see --rank-by fixels)")
    p.add_argument("--rank-by", choices=("p", "accessibility", "fixels", "clearance"),
                   help="ranking criterion of the accessible force-closure layouts (default p)")
    p.add_argument("--mu", type=float, metavar="MU", help="Coulomb friction coefficient")
    p.add_argument("--cone-sides", type=int, metavar="N", help="sides of the linearised friction cone")
    p.add_argument("--units", choices=("mm", "m", "in"), help="units of the part file (default mm)")
    p.add_argument("--seed", type=int, metavar="S", help="seed of every random choice")
    p.add_argument("--keep-free", action="append", metavar="FACE",
                   help="face kept free for machining: a face id or an outward-normal selector "
                        "such as +z (repeatable)")
    p.add_argument("--solver", metavar="NAME", help="LP solver (CVXPY name), e.g. DAQP, HIGHS")
    p.add_argument("--baseplate", action="store_const", const=True, default=None,
                   help="place a baseplate under the part (-z side) that fixels must not cross")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fixturekit", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"fixturekit {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress, warnings only")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    # the same flags after the subcommand (fixturekit study PART -q) without clobbering the above
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="no progress, warnings only")
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add = sub.add_parser

    def add_parser(name, **kwargs):
        return _add(name, parents=[common], **kwargs)

    sub.add_parser = add_parser  # type: ignore[method-assign]

    p = sub.add_parser("study", help="design fixture layouts for one part")
    p.add_argument("part", help="part file (STL, OBJ, PLY, OFF, 3MF)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    _add_study_options(p)

    p = sub.add_parser("check", help="score and check the layouts given in a contacts CSV")
    p.add_argument("part", help="part file")
    p.add_argument("--contacts", required=True, dest="contacts_csv", metavar="FILE.csv",
                   help="contacts.csv: layout_id, contact, x, y, z, nx, ny, nz (inward normals)")
    p.add_argument("--out", metavar="DIR", help="also write the report files here")
    p.add_argument("--config", metavar="FILE.toml")
    p.add_argument("--mu", type=float, metavar="MU")
    p.add_argument("--cone-sides", type=int, metavar="N")
    p.add_argument("--units", choices=("mm", "m", "in"))

    p = sub.add_parser("faces", help="segment a part into smooth faces (faces.csv)")
    p.add_argument("part", help="part file")
    p.add_argument("--out", metavar="DIR", help="write faces.csv here (default: print a summary)")
    p.add_argument("--config", metavar="FILE.toml")
    p.add_argument("--units", choices=("mm", "m", "in"))

    p = sub.add_parser("batch", help="study many parts; resumable")
    p.add_argument("parts", nargs="+", metavar="PART")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--workers", type=int, default=None, metavar="W", help="worker processes (default: cores)")
    p.add_argument("--engine", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", metavar="ADDR", help="dask scheduler address (tcp://host:port)")
    _add_study_options(p)

    p = sub.add_parser("sweep", help="what-if grid of configuration variants for one part")
    p.add_argument("part")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--set", action="append", default=[], dest="sets", metavar="NAME=V1,V2,...",
                   help="a configuration field and its values (repeatable)")
    p.add_argument("--workers", type=int, default=None, metavar="W")
    p.add_argument("--engine", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", metavar="ADDR")
    _add_study_options(p)
    return parser


def config_from_args(args: argparse.Namespace):
    """The StudyConfig an invocation asks for: the TOML file, then the flags on top."""
    from .config import StudyConfig

    config = StudyConfig.from_toml(args.config) if getattr(args, "config", None) else StudyConfig()
    changes = {}
    for flag, name in (("contacts", "contacts"), ("mu", "mu"), ("cone_sides", "cone_sides"),
                       ("units", "units"), ("seed", "seed"), ("solver", "closure.lp_solver"),
                       ("min_contacts", "search.min_contacts"), ("rank_by", "ranking.rank_by"),
                       ("baseplate", "access.baseplate")):
        value = getattr(args, flag, None)
        if value is not None:
            changes[flag] = (name, value)
    if getattr(args, "keep_free", None):
        changes["keep_free"] = ("candidates.keep_free",
                                tuple(config.candidates.keep_free) + tuple(args.keep_free))
    # one flag at a time, so that a bad value's message names the flag the user typed
    for flag, (name, value) in changes.items():
        try:
            config = config.replace(**{name: value})
        except ConfigError as exc:
            raise ConfigError(f"--{flag.replace('_', '-')}: {exc}") from None
    return config


def _setup_logging(args: argparse.Namespace) -> None:
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    root = logging.getLogger("fixturekit")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    _setup_logging(args)
    try:
        from . import commands

        return getattr(commands, f"cmd_{args.command}")(args)
    except (PartError, ConfigError) as exc:
        sys.stderr.write(f"fixturekit: error: {exc}\n")
        return EXIT_BAD_INPUT
    except FixturekitError as exc:
        sys.stderr.write(f"fixturekit: error: {exc}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("fixturekit: interrupted\n")
        return 130
    except BrokenPipeError:
        return EXIT_OK


def out_dir(path: str) -> Path:
    """An output folder, created if needed; an unusable one is a ConfigError."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot create output folder ({exc.strerror})") from None
    return p
