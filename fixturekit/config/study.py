"""The whole configuration of a study: :class:`StudyConfig` (top-level fields, the sections, the
load cases), reading it from TOML, naming its fields, and resolving relative lengths."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from . import sections as _s
from .values import UNITS, check, check_int, check_range, coerce, is_number, parse_direction

__all__ = ["REAL_SIZES_MM", "RELATIVE_LENGTHS", "LoadCase", "StudyConfig", "read_toml", "resolve_lengths"]


@dataclass(frozen=True)
class LoadCase:
    """One machining (or other) load case: a force through a point, and/or a pure moment.

    Forces are in N, points in the part's units, moments in N x the part's unit, about the part's
    origin. A ``[[loads]]`` table of a TOML study file has these keys.
    """

    name: str
    #: (fx, fy, fz), N
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: where the force acts (None: at the origin)
    point: tuple[float, float, float] | None = None
    #: an extra pure moment (mx, my, mz), N x length
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        check(isinstance(self.name, str) and self.name.strip() != "", "loads.name",
               f"must be a non-empty name, got {self.name!r}")
        for key in ("force", "point", "moment"):
            v = getattr(self, key)
            if v is None and key == "point":
                continue
            check(isinstance(v, tuple) and len(v) == 3 and all(is_number(x) and math.isfinite(x) for x in v),
                   f"loads '{self.name}'.{key}", f"must be three finite numbers, got {v!r}")

    def wrench(self) -> tuple[float, ...]:
        """(6,) force, then moment about the origin (point x force + moment)."""
        f = self.force
        p = self.point or (0.0, 0.0, 0.0)
        m = (p[1] * f[2] - p[2] * f[1], p[2] * f[0] - p[0] * f[2], p[0] * f[1] - p[1] * f[0])
        return (*map(float, f), *(float(a + b) for a, b in zip(m, self.moment, strict=True)))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "force": list(self.force), "moment": list(self.moment)}
        if self.point is not None:
            out["point"] = list(self.point)
        return out


def _load_cases(value: Any, source: str) -> tuple[LoadCase, ...]:
    """``[[loads]]`` tables (or LoadCase objects) as LoadCases; a bad one is a ConfigError."""
    if isinstance(value, LoadCase):
        return (value,)
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{source}: loads must be an array of tables ([[loads]]), got {type(value).__name__}")
    out = []
    known = {"name", "force", "point", "moment"}
    for i, item in enumerate(value):
        if isinstance(item, LoadCase):
            out.append(item)
            continue
        if not isinstance(item, dict):
            raise ConfigError(f"{source}: loads[{i}] must be a table with name, force, point or moment")
        unknown = sorted(set(item) - known)
        if unknown:
            raise ConfigError(f"{source}: unknown key 'loads[{i}].{unknown[0]}' (known: {', '.join(sorted(known))})")
        if "name" not in item:
            raise ConfigError(f"{source}: loads[{i}] needs a name")
        kw = {k: (tuple(float(x) if is_number(x) else x for x in v) if isinstance(v, (list, tuple)) else v)
              for k, v in item.items()}
        try:
            out.append(LoadCase(**kw))
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None
    names = [c.name for c in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{source}: load case name {dup[0]!r} is given twice")
    return tuple(out)


SECTIONS = {
    "closure": _s.ClosureConfig,
    "faces": _s.FaceConfig,
    "candidates": _s.CandidateConfig,
    "fixel": _s.FixelConfig,
    "access": _s.AccessConfig,
    "search": _s.SearchConfig,
    "ranking": _s.RankingConfig,
    "fixture": _s.FixtureConfig,
    "cad": _s.CadConfig,
    "hardware": _s.HardwareConfig,
    "setup": _s.SetupConfig,
    "report": _s.ReportConfig,
}


@dataclass(frozen=True)
class StudyConfig:
    """Everything a study depends on. Frozen; make variants with :meth:`replace`.

    Top-level fields are the ones a what-if study changes most; the rest sit in sections.
    """

    #: units of the part file's coordinates: "mm", "m" or "in"; all lengths here are in them
    units: str = "mm"
    #: number of contacts (fixels) per layout, 3 to 8 (frictionless form closure needs >= 7)
    contacts: int = 4
    #: Coulomb friction coefficient at every contact (0: frictionless)
    mu: float = 0.3
    #: sides of the polyhedral cone that replaces each friction cone (>= 3 when mu > 0)
    cone_sides: int = 8
    #: seed of every random choice (search order, sampling jitter)
    seed: int = 0
    closure: _s.ClosureConfig = field(default_factory=_s.ClosureConfig)
    faces: _s.FaceConfig = field(default_factory=_s.FaceConfig)
    candidates: _s.CandidateConfig = field(default_factory=_s.CandidateConfig)
    fixel: _s.FixelConfig = field(default_factory=_s.FixelConfig)
    access: _s.AccessConfig = field(default_factory=_s.AccessConfig)
    search: _s.SearchConfig = field(default_factory=_s.SearchConfig)
    ranking: _s.RankingConfig = field(default_factory=_s.RankingConfig)
    fixture: _s.FixtureConfig = field(default_factory=_s.FixtureConfig)
    #: load cases (``[[loads]]`` in TOML): the wrenches the clamps must hold (see LoadCase)
    loads: tuple[LoadCase, ...] = ()
    cad: _s.CadConfig = field(default_factory=_s.CadConfig)
    hardware: _s.HardwareConfig = field(default_factory=_s.HardwareConfig)
    setup: _s.SetupConfig = field(default_factory=_s.SetupConfig)
    report: _s.ReportConfig = field(default_factory=_s.ReportConfig)

    def __post_init__(self) -> None:
        check(self.units in UNITS, "units", f"must be one of {', '.join(UNITS)}, got {self.units!r}")
        check_int(self.contacts, "contacts", low=3, high=8)
        check_range(self.mu, "mu", "[0, 2]", what="a friction coefficient")
        check_int(self.cone_sides, "cone_sides", low=3, high=256)
        check_int(self.seed, "seed", low=0)
        for name, cls in SECTIONS.items():
            check(isinstance(getattr(self, name), cls), name, f"must be a {cls.__name__}")
        object.__setattr__(self, "loads", _load_cases(self.loads, "loads"))
        if self.search.min_contacts is not None:
            check(self.search.min_contacts <= self.contacts, "search.min_contacts",
                   f"must be at most contacts ({self.contacts}), got {self.search.min_contacts}")

    def rank_key(self) -> str:
        """The ranking criterion in force: ``ranking.rank_by`` with "auto" resolved for the scheme."""
        if self.ranking.rank_by != "auto":
            return self.ranking.rank_by
        return "p" if self.fixture.scheme == "free" else "fixture"

    def on_baseplate(self) -> bool:
        """Whether a baseplate is modelled (``access.baseplate``, None resolved for the scheme)."""
        return self.fixture.scheme != "free" if self.access.baseplate is None else bool(self.access.baseplate)

    def up_vector(self) -> tuple[float, float, float]:
        """The set-up's up direction (+z while ``setup.up`` is "auto" and not yet resolved)."""
        return self.setup.up_vector() or (0.0, 0.0, 1.0)

    def baseplate_normal(self) -> tuple[float, float, float]:
        """The baseplate's outward normal (from the part towards the plate): -up unless given."""
        if str(self.access.baseplate_side).strip():
            return parse_direction(self.access.baseplate_side, "access.baseplate_side")
        return tuple(-x for x in self.up_vector())

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "configuration") -> StudyConfig:
        """Build a configuration from nested dictionaries (the shape of a TOML study file).

        A ``sweep`` table is ignored here (see :func:`fixturekit.runs.sweep.sweep_grid`). Unknown keys
        and bad values raise :class:`ConfigError` naming the key and ``source``.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a table of settings, got {type(data).__name__}")
        top: dict[str, Any] = {}
        sections: dict[str, Any] = {}
        top_names = {f.name for f in fields(cls)} - set(SECTIONS)
        for key, value in data.items():
            if key == "sweep":
                continue
            if key == "loads":
                top[key] = _load_cases(value, source)
                continue
            if key in SECTIONS:
                if not isinstance(value, dict):
                    raise ConfigError(f"{source}: [{key}] must be a table")
                sec_cls = SECTIONS[key]
                known = {f.name for f in fields(sec_cls)}
                for k in value:
                    if k not in known:
                        raise ConfigError(f"{source}: unknown key '{key}.{k}' (known: {', '.join(sorted(known))})")
                try:
                    sections[key] = sec_cls(**{k: coerce(v) for k, v in value.items()})
                except ConfigError as exc:
                    raise ConfigError(f"{source}: {exc}") from None
            elif key in top_names:
                top[key] = value
            else:
                raise ConfigError(f"{source}: unknown key '{key}'")
        try:
            return cls(**top, **sections)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> StudyConfig:
        """Read a TOML study file; a missing file or bad TOML is a :class:`ConfigError`."""
        return cls.from_dict(read_toml(path), source=str(path))

    def replace(self, **changes: Any) -> StudyConfig:
        """A copy with some fields changed.

        Names are top-level fields (``mu``), dotted section fields (``"fixel.tip_radius"``), or a
        section field name that is unique across sections (``tip_radius``).
        """
        top: dict[str, Any] = {}
        per_section: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            section, key = locate(name)
            if section is None:
                top[key] = value
            else:
                per_section.setdefault(section, {})[key] = coerce(value)
        for section, sub in per_section.items():
            top[section] = dataclasses.replace(getattr(self, section), **sub)
        return dataclasses.replace(self, **top)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dictionaries (JSON- and TOML-ready; tuples become lists)."""
        def plain(v: Any) -> Any:
            return list(v) if isinstance(v, tuple) else v
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in SECTIONS:
                out[f.name] = {g.name: plain(getattr(v, g.name)) for g in fields(v)}
            elif f.name == "loads":
                out[f.name] = [case.to_dict() for case in v]
            else:
                out[f.name] = plain(v)
        return out

    def get(self, name: str) -> Any:
        """The value of a top-level, dotted or unique section field name (as :meth:`replace`)."""
        section, key = locate(name)
        return getattr(self if section is None else getattr(self, section), key)


def read_toml(path: str | Path, what: str = "configuration") -> dict[str, Any]:
    """The tables of a TOML file (``what``: a study's "configuration", a "catalogue"); a missing,
    unreadable or invalid file is a ConfigError naming the file."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a {what} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the {what} ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None


def locate(name: str) -> tuple[str | None, str]:
    top_names = {f.name for f in fields(StudyConfig)} - set(SECTIONS)
    if "." in name:
        section, key = name.split(".", 1)
        if section not in SECTIONS or key not in {f.name for f in fields(SECTIONS[section])}:
            raise ConfigError(f"unknown configuration field '{name}'")
        return section, key
    if name in top_names:
        return None, name
    owners = [s for s, cls in SECTIONS.items() if name in {f.name for f in fields(cls)}]
    if len(owners) == 1:
        return owners[0], name
    if owners:
        raise ConfigError(f"configuration field '{name}' is ambiguous: use one of "
                          + ", ".join(f"{s}.{name}" for s in owners))
    raise ConfigError(f"unknown configuration field '{name}'")


#: relative defaults of the length fields, as fractions of the part's bounding-box diagonal
RELATIVE_LENGTHS = {
    "candidates.spacing": 1 / 12,
    "candidates.inset_margin": 1 / 200,
    "fixel.tip_radius": 1 / 100,
    "fixel.body_radius": 1 / 50,
    "fixel.length": 1 / 4,
    "fixel.stroke": 1 / 4,
    "access.part_clearance": 1 / 500,
    "access.fixel_clearance": 1 / 100,
    "access.tool_length": 1 / 2,
    "fixel.pad_radius": 1 / 30,
    "fixel.pad_thickness": 1 / 200,
    "fixture.tolerance": 1 / 1000,
    "access.contact_allowance": 1 / 2000,
}


#: real element sizes, mm: a relative default never exceeds these (converted to the part's units),
#: so a large part gets the pins a shop has, not pins scaled to its diagonal (a 5 mm tip that no
#: edge of a 3 mm plate can take). Nominal modular-fixturing sizes: a 4 mm ball tip, 12 mm
#: bodies, 60 mm long elements.
REAL_SIZES_MM = {
    "fixel.tip_radius": 2.0,
    "fixel.body_radius": 6.0,
    "fixel.length": 60.0,
    "fixel.stroke": 60.0,
    "fixel.pad_radius": 5.0,
    "fixel.pad_thickness": 2.0,
    "candidates.inset_margin": 0.5,
    "access.part_clearance": 0.5,
    "access.fixel_clearance": 2.0,
}


def resolve_lengths(config: StudyConfig, diagonal: float) -> StudyConfig:
    """Fill every length left as ``None`` from the part's bounding-box ``diagonal``.

    Parameters
    ----------
    config : StudyConfig
    diagonal : float
        Diagonal of the part's bounding box, in the part's units.

    Returns
    -------
    StudyConfig
        A copy in which every length field of :data:`RELATIVE_LENGTHS` is a number: its factor
        times the diagonal, at most the real element size of :data:`REAL_SIZES_MM`.
    """
    mm = UNITS[config.units]
    changes = {name: min(factor * diagonal, REAL_SIZES_MM.get(name, math.inf) / mm)
               for name, factor in RELATIVE_LENGTHS.items() if config.get(name) is None}
    return config.replace(**changes) if changes else config
