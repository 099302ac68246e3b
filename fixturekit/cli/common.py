"""What the commands share: their options, the configuration those build, folders, exit status."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from pathlib import Path

from ..config import MATERIALS, RANK_BY, SCHEMES, StudyConfig, apply_sets, parse_sets
from ..errors import ConfigError, PartError

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "EXIT_SOME_FAILED", "add_engine_options", "add_face_ids_option",
           "add_out_option", "add_study_options", "check_engine_args", "config_from_args", "default", "exit_status", "need_file",
           "need_inputs", "need_part", "out_dir", "run_with_progress", "runs_config", "with_catalog"]

log = logging.getLogger("fixturekit")

EXIT_OK = 0
EXIT_SOME_FAILED = 1
EXIT_BAD_INPUT = 2

_DEFAULTS = StudyConfig()


def default(value) -> str:
    """The ``(default: ...)`` every option's help ends with."""
    return f" (default: {value})"


def add_study_options(p: argparse.ArgumentParser, *, contacts: bool = True, set_option: bool = True,
                      catalog: bool = True) -> None:
    """The options of a study's configuration (``study``, ``check``, ``batch``, ``sweep``).

    ``contacts``: also ``--contacts M`` and ``--min-contacts M`` (not for ``check``, whose layouts
    fix their size). ``set_option``: also ``--set NAME=VALUE`` (``sweep`` has its own ``--set``).
    ``catalog``: also ``--catalog FILE`` (not for ``check``, which builds no hardware).
    """
    d = _DEFAULTS
    p.add_argument("--config", metavar="FILE.toml",
                   help="study configuration (TOML); the options below override it" + default("none"))
    if set_option:
        p.add_argument("--set", action="append", default=[], dest="settings", metavar="NAME=VALUE",
                       help="set any configuration field, named as in the TOML file (mu, fixel.tip_radius, "
                            "search.max_layouts, ...); repeatable; the options below win over it"
                            + default("none"))
    if contacts:
        p.add_argument("--contacts", type=int, metavar="M",
                       help="contacts (fixels) per layout, 3 to 8" + default(d.contacts))
        p.add_argument("--min-contacts", type=int, metavar="M",
                       help="also search layouts with fewer fixels, down to M (see --rank-by fixels)"
                            + default("only --contacts"))
    p.add_argument("--scheme", choices=SCHEMES,
                   help="fixture scheme: 3-2-1 or N-2-1 (the part on a baseplate: locators on three datum "
                        "faces plus clamps), or free (the paper's grasp problem: searched layouts, each "
                        "contact a locator or a clamp)" + default(d.fixture.scheme))
    p.add_argument("--up", metavar="DIR",
                   help="the part's up direction on the baseplate, in its own coordinates: auto (the "
                        "stable resting pose whose fixture ranks best), +z, -y, ... or x,y,z" + default(d.setup.up))
    p.add_argument("--material", choices=sorted(MATERIALS),
                   help="workpiece material, for the part's weight" + default(d.setup.material))
    p.add_argument("--density", type=float, metavar="KG_M3",
                   help="workpiece density in kg/m^3 (overrides --material)" + default("the material's"))
    p.add_argument("--clamps", type=int, metavar="N",
                   help="clamps per layout" + default("1 for free, 3 for the schemes"))
    p.add_argument("--locators", type=int, metavar="M",
                   help="locators of an N-2-1 layout (M - 3 on the primary face)" + default(d.fixture.locators))
    p.add_argument("--rank-by", choices=RANK_BY,
                   help="ranking criterion of the accessible force-closure layouts: fixture (deterministic "
                        "locating, holding every load case, the least total clamp force in N, position "
                        "error, epsilon), p (the paper's index), ...; auto is fixture for the schemes, p for "
                        "free" + default(d.ranking.rank_by))
    p.add_argument("--mu", type=float, metavar="MU", help="Coulomb friction coefficient" + default(d.mu))
    p.add_argument("--cone-sides", type=int, metavar="N",
                   help="sides of the linearised friction cone" + default(d.cone_sides))
    p.add_argument("--units", choices=("mm", "m", "in"),
                   help="the part file's length unit (a mesh file does not say it); STEP and IGES "
                        "declare theirs and are converted to this one" + default(d.units))
    p.add_argument("--report-units", choices=("mm", "m", "in"),
                   help="the length unit of every length in the report files and page (summary.json "
                        "records it beside the part's)" + default(d.report.units))
    p.add_argument("--all-layouts", action="store_true", default=None,
                   help="write every evaluated layout to layouts.csv and contacts.csv, not only those "
                        "the report lists (summary.json counts every layout either way)" + default("off"))
    p.add_argument("--seed", type=int, metavar="S", help="seed of every random choice" + default(d.seed))
    p.add_argument("--keep-free", action="append", metavar="FACE",
                   help="face kept free for machining: a face id or an outward-normal selector "
                        "such as +z (repeatable)" + default("none"))
    p.add_argument("--solver", metavar="NAME",
                   help="LP solver (CVXPY name), e.g. DAQP, HIGHS" + default(d.closure.lp_solver))
    if catalog:
        p.add_argument("--catalog", metavar="FILE.toml",
                       help="the hardware catalogue (TOML: [plate] and [[element]] tables) a 3-2-1 / N-2-1 "
                            "study builds its fixture from, instead of the shipped ones, or 'default' or 'small' "
                            "(the shipped 50 mm and 25 mm grid systems, alone); the same as --set "
                            "hardware.catalog=FILE (default: the 50 mm grid system, then the 25 mm one for a "
                            "part it cannot build)")
    p.add_argument("--baseplate", action=argparse.BooleanOptionalAction, default=None,
                   help="a baseplate under the part (below the set-up pose) that fixels must not cross"
                        + default("on for the schemes, off for free"))


def add_out_option(p: argparse.ArgumentParser, *, url: bool = False) -> None:
    """The required ``--out DIR`` of ``study``, ``batch`` and ``sweep`` (an fsspec URL where ``url``:
    ``batch`` only, see :func:`out_dir`)."""
    what = "output folder or fsspec URL, e.g. s3://bucket/run" if url else "output folder"
    p.add_argument("--out", required=True, metavar="DIR", help=f"{what} (required)")


def add_face_ids_option(p: argparse.ArgumentParser) -> None:
    """``--face-ids FILE``: the CAD faces of a mesh (``study``, ``check``, ``faces``)."""
    p.add_argument("--face-ids", metavar="FILE",
                   help="the CAD face of every triangle of an STL, PLY or OFF mesh: one integer per "
                        "triangle, in triangle order; used instead of a segmentation" + default("none"))


def add_engine_options(p: argparse.ArgumentParser) -> None:
    """Where a batch's or sweep's studies run."""
    p.add_argument("--workers", type=int, default=None, metavar="W",
                   help="worker processes" + default("one per core"))
    p.add_argument("--engine", choices=("local", "dask"), default="local",
                   help="where the studies run: worker processes here, or a Dask cluster" + default("local"))
    p.add_argument("--scheduler", metavar="ADDR",
                   help="dask scheduler address (tcp://host:port) or scheduler file, with --engine dask"
                        + default("a local cluster"))


#: flag (argparse dest) -> the configuration field it sets
_FLAGS = {"contacts": "contacts", "mu": "mu", "cone_sides": "cone_sides", "units": "units", "seed": "seed",
          "solver": "closure.lp_solver", "min_contacts": "search.min_contacts", "rank_by": "ranking.rank_by",
          "baseplate": "access.baseplate", "scheme": "fixture.scheme", "clamps": "fixture.clamps",
          "locators": "fixture.locators", "up": "setup.up", "material": "setup.material",
          "density": "fixture.density", "report_units": "report.units", "all_layouts": "report.all_layouts",
          "catalog": "hardware.catalog"}


def config_from_args(args: argparse.Namespace) -> StudyConfig:
    """The StudyConfig an invocation asks for: the TOML file, then ``--set``, then the flags.

    Raises
    ------
    ConfigError
        A bad file, setting or flag value; the message names the option.
    """
    config = StudyConfig.from_toml(args.config) if getattr(args, "config", None) else StudyConfig()
    config = apply_sets(config, parse_sets(getattr(args, "settings", None) or [], several=False))
    changes = {}
    for flag, name in _FLAGS.items():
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
    return with_catalog(config)


#: the names of the catalogues shipped in the package (``fixturekit.hardware.catalog.SHIPPED``,
#: not imported here: a missing file must fail before numpy loads)
SHIPPED_CATALOGS = ("default", "small", "default_catalog.toml", "small_catalog.toml")


def with_catalog(config: StudyConfig) -> StudyConfig:
    """The configuration, its catalogue file (``hardware.catalog``, from ``--catalog``, ``--set`` or
    the TOML file) read and checked now.

    A study reads its catalogue after the search; checked here, a missing or malformed file is one
    line at once, before any part is studied (in a batch, before any worker starts).

    Raises
    ------
    ConfigError
        The file is missing, not TOML, or a field is bad: one line naming the file.
    """
    path = config.hardware.catalog
    if not path:
        return config
    if path not in SHIPPED_CATALOGS:
        need_file(path, "catalogue")
    # imported here: numpy is for the commands that get this far, not for `fixturekit --help`
    from ..hardware.catalog import load_catalog

    load_catalog(path)
    return config


def check_engine_args(args: argparse.Namespace) -> None:
    """Refuse ``--workers`` below 1 and ``--scheduler`` without ``--engine dask`` (ConfigError)."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    if args.scheduler is not None and args.engine != "dask":
        raise ConfigError("--scheduler needs --engine dask")


def runs_config(args: argparse.Namespace, parts=(), *, url_out: bool = False) -> StudyConfig:
    """A batch's or sweep's configuration, after the checks made before any heavy import: the files
    it names (:func:`need_inputs`), then the engine options (:func:`check_engine_args`)."""
    need_inputs(args, parts, url_out=url_out)
    check_engine_args(args)
    return config_from_args(args)


def run_with_progress(total: int, work: Callable, label: str):
    """Run a batch or a sweep, ``work(progress)``, under a progress bar of ``total`` rows.

    Returns its table (one row per part or variant) after logging every failed row as
    ``<row[label]>: <error>``.
    """
    # imported here: tqdm is for the commands that draw a bar, not for `fixturekit --help`
    from .progress import cli_progress, progress_logging

    progress, close = cli_progress(total)
    try:
        with progress_logging(progress):
            table = work(progress)
    finally:
        close()
    for r in table[table["status"] != "ok"].itertuples(index=False):
        log.warning("%s: %s", getattr(r, label), r.error)
    return table


def need_part(path) -> None:
    """Refuse a missing part file or a folder at once (PartError, the message :func:`load_part` gives).

    The commands call this before they import the numerical stack, so a mistyped path is
    reported in a fraction of a second rather than after numpy, trimesh, fcl and cvxpy load.
    """
    p = Path(path)
    if not p.exists():
        raise PartError(f"{p}: no such file")
    if p.is_dir():
        raise PartError(f"{p}: is a folder, not a part file")


def need_file(path, what: str) -> None:
    """Refuse a missing input file (``what``: "configuration", "layouts", ...) or a folder at once (ConfigError)."""
    if path is None:
        return
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: no such {what} file")
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, not a {what} file")


def need_inputs(args: argparse.Namespace, parts=(), *, url_out: bool = False) -> None:
    """Every file an invocation names, checked before any heavy import: ``--out`` (a URL only where
    ``url_out``), the parts, then the option files."""
    out = getattr(args, "out", None)
    if out and not url_out:
        _local_folder(out)
    for part in parts:
        need_part(part)
    need_file(getattr(args, "config", None), "configuration")
    need_file(getattr(args, "face_ids", None), "face ids")
    need_file(getattr(args, "seed_layouts", None), "seed layouts")


def _local_folder(path: str) -> Path:
    """``--out`` as a local folder path; a URL is a ConfigError (only ``batch`` publishes to one)."""
    if "://" in path and not path.startswith("file://"):
        raise ConfigError(f"--out {path}: a URL is supported by 'fixturekit batch' only; give a folder")
    return Path(path.removeprefix("file://"))


def out_dir(path: str, *, url: bool = False) -> Path | str:
    """An output folder, created if needed; an unusable one is a ConfigError.

    With ``url``, an fsspec URL (``s3://bucket/run``) is returned as it is (the runner publishes to it).
    """
    if url and "://" in path and not path.startswith("file://"):
        return path
    p = _local_folder(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot create output folder ({exc.strerror})") from None
    return p


def exit_status(table) -> int:
    """A batch's or sweep's exit status: 0 when every row succeeded, else 1."""
    return EXIT_OK if bool((table["status"] == "ok").all()) else EXIT_SOME_FAILED
