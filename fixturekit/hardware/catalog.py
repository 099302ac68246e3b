"""The hardware catalogue as data: a baseplate with a square grid of holes, and its elements.

A catalogue is a TOML file (the shipped default is ``default_catalog.toml`` next to this module)::

    [plate]
    pitch = 50.0            # mm between holes of a square grid, a hole at (0, 0)
    hole_diameter = 16.0    # mm
    size = [600.0, 400.0]   # mm, along the plate's x and y
    thickness = 25.0        # mm
    [[element]]
    id = "LP-16-50"         # the catalogue number, as the BOM lists it
    role = "locator"        # "locator" or "clamp"
    direction = "up"        # how it pushes on the part: "up" (from the plate), "side", "down"
    height = [40.0, 60.0]   # contact height above the plate's top face, mm (a range where adjustable)
    reach = [0.0, 0.0]      # horizontal distance of the contact from its hole's centre, mm
    diameter = 16.0         # body diameter, mm
    tip_radius = 4.0        # contact tip radius, mm
    force_max = 4000.0      # N: a clamp's rated force (optional for locators)

Optional fields this package reads: ``[plate]`` ``id`` and ``description``; ``[[element]]``
``description`` (the BOM's words), ``parts`` (pieces in the assembly, 1 by default: the
realisation prefers fewer), ``tip`` ("sphere" or "flat": a spherical tip or a flat pad of
``tip_radius``), ``arm_width`` and ``arm_thickness`` (mm, of an arm that carries the contact away
from the post; by default the tip's diameter and half the body diameter), ``swivel`` (degrees, 0 by
default: a flat pad on a swivel, which turns to sit flat on a face whose normal is up to this far
from the element's push direction, as swivel-pad clamps and screw supports do), ``spindle`` (mm, 0
by default: how far a down clamp's pad may hang below its arm, so that the arm passes over a wall
between the hole and a contact on a pocket's floor), ``tilt`` ([lo, hi] degrees, [0, 0] by
default; side elements only: the elevations above horizontal at which a tilting head's push
direction may be set, negative pushing down, as on the angle brackets of the modular systems; the
element is set to the contact normal's elevation clipped to the range, and its ``height`` is then
the head's pivot on the post's axis, the contact lying ``reach * tan(tilt)`` above it), ``pin``
(false by default; side locators only: a locating pin standing in an offset holder, which
touches the part with its side, as a pin in a bolt hole stops a flange's spin: the pin, of radius
``tip_radius``, stands ``tip_radius`` behind the contact; the holder's base, of ``diameter``, is
bolted in the hole and its arm runs to the pin in any direction, so that ``reach``, the contact's
distance from the hole's centre, is not along the push). Other fields are kept
in ``extra`` (:attr:`Plate.extra`, :attr:`Element.extra`) and otherwise ignored, so a vendor's file may carry its own data.

The grid: holes at ``(i * pitch, j * pitch)`` for ``i = 0 .. nx - 1``, ``j = 0 .. ny - 1`` with
``nx = floor(size_x / pitch)`` (likewise y), centred on the plate, whose top face is z = 0.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..config import read_toml
from ..errors import ConfigError

__all__ = ["DIRECTIONS", "ROLES", "SHIPPED", "SMALL_CATALOG", "Catalog", "Element", "Plate", "catalog_from_dict", "load_catalog"]

#: element roles, as contacts.csv's ``role``
ROLES = ("locator", "clamp")
#: the ways an element pushes on the part: along +z from the plate, horizontally, along -z
DIRECTIONS = ("up", "side", "down")
#: the package resource holding the default catalogue
DEFAULT_CATALOG = "default_catalog.toml"
#: the package resource holding the small-parts catalogue (a 25 mm grid plate): by default a study
#: builds a part the default catalogue cannot build from it
SMALL_CATALOG = "small_catalog.toml"
#: the catalogues shipped in the package, by name (``--catalog default``, ``--catalog small``)
SHIPPED = {"default": DEFAULT_CATALOG, "small": SMALL_CATALOG, DEFAULT_CATALOG: DEFAULT_CATALOG,
           SMALL_CATALOG: SMALL_CATALOG}

_PLATE_KEYS = {"pitch", "hole_diameter", "size", "thickness", "id", "description"}
_ELEMENT_KEYS = {"id", "role", "direction", "height", "reach", "diameter", "tip_radius", "force_max",
                 "description", "parts", "tip", "arm_width", "arm_thickness", "swivel", "spindle",
                 "tilt", "pin"}


@dataclass(frozen=True)
class Plate:
    """The baseplate: a square grid of holes, one at the origin, the top face at z = 0 (mm)."""

    pitch: float
    hole_diameter: float
    #: (x, y) extent, mm
    size: tuple[float, float]
    thickness: float
    id: str = "PLATE"
    description: str = ""
    #: fields of the file this package does not read, as (name, value) pairs
    extra: tuple[tuple[str, Any], ...] = ()

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(nx, ny): holes along x and along y."""
        return (max(math.floor(self.size[0] / self.pitch + 1e-9), 1),
                max(math.floor(self.size[1] / self.pitch + 1e-9), 1))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: the plate's lower and upper corners in plate coordinates, mm."""
        nx, ny = self.grid_shape
        edge = (np.array(self.size) - self.pitch * (np.array([nx, ny]) - 1)) / 2
        lower = np.array([-edge[0], -edge[1], -self.thickness])
        upper = np.array([self.size[0] - edge[0], self.size[1] - edge[1], 0.0])
        return np.array([lower, upper])

    def holes(self) -> tuple[np.ndarray, np.ndarray]:
        """Every hole of the grid.

        Returns
        -------
        index : (n, 2) int
            (ix, iy) of each hole: rows of increasing iy, ix running fastest.
        xy : (n, 2) float
            Hole centres, mm: ``index * pitch``.
        """
        nx, ny = self.grid_shape
        iy, ix = np.mgrid[0:ny, 0:nx]
        index = np.column_stack([ix.ravel(), iy.ravel()]).astype(np.int64)
        return index, index * self.pitch


@dataclass(frozen=True)
class Element:
    """One catalogue element. Lengths in mm, forces in N."""

    id: str
    role: str
    direction: str
    #: (min, max) contact height above the plate's top face
    height: tuple[float, float]
    #: (min, max) horizontal distance of the contact from the hole's centre
    reach: tuple[float, float]
    diameter: float
    tip_radius: float
    #: rated force (a clamp's largest preload); None for an unrated locator
    force_max: float | None = None
    description: str = ""
    #: pieces in the assembly (a riser stack counts each riser): fewer is simpler
    parts: int = 1
    #: "sphere" or "flat"
    tip: str = "sphere"
    arm_width: float = 0.0
    arm_thickness: float = 0.0
    #: degrees a flat swivel pad turns to sit on a face off the push direction (0: a fixed tip)
    swivel: float = 0.0
    #: mm a down clamp's pad may hang below its arm on its spindle (0: the arm sits on the pad)
    spindle: float = 0.0
    #: (lo, hi) degrees above horizontal at which a side element's push may be set (negative: down;
    #: (0, 0): it pushes horizontally)
    tilt: tuple[float, float] = (0.0, 0.0)
    #: a locating pin in an offset holder, touching with its side (side locators only): its hole
    #: lies ``reach`` from the contact in any direction, not behind it
    pin: bool = False
    #: fields of the file this package does not read, as (name, value) pairs
    extra: tuple[tuple[str, Any], ...] = ()

    @property
    def tilts(self) -> bool:
        """Whether the element's push direction may be set off the horizontal (a tilting head)."""
        return self.tilt != (0.0, 0.0)

    @property
    def label(self) -> str:
        """What the BOM and the setup sheet call it: the description, or the id."""
        return self.description or self.id


@dataclass(frozen=True)
class Catalog:
    """A baseplate and the elements that mount in its holes.

    Attributes
    ----------
    plate : Plate
    elements : tuple of Element
        In the file's order (the realisation's last tie-break).
    source : str
        The file it was read from (what error messages and the report name).
    """

    plate: Plate
    elements: tuple[Element, ...]
    source: str = ""

    def element(self, element_id: str) -> Element:
        """The element with this id (KeyError naming it otherwise)."""
        for e in self.elements:
            if e.id == element_id:
                return e
        raise KeyError(f"no element {element_id!r} in the catalogue {self.source}")

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(e.id for e in self.elements)


def _fail(source: str, where: str, message: str) -> None:
    raise ConfigError(f"{source}: {where}: {message}")


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _length(table: dict, key: str, source: str, where: str, *, positive: bool = True,
            required: bool = True, default: float = 0.0) -> float:
    if key not in table:
        if required:
            _fail(source, where, f"'{key}' is missing")
        return default
    v = table[key]
    if not _number(v) or (v <= 0 if positive else v < 0):
        _fail(source, where, f"'{key}' must be a {'positive' if positive else 'non-negative'} number, got {v!r}")
    return float(v)


def _range(table: dict, key: str, source: str, where: str) -> tuple[float, float]:
    if key not in table:
        _fail(source, where, f"'{key}' is missing (give [min, max] in mm)")
    v = table[key]
    if (not isinstance(v, list) or len(v) != 2 or not all(_number(x) for x in v)
            or not 0 <= v[0] <= v[1]):
        _fail(source, where, f"'{key}' must be [min, max] in mm with 0 <= min <= max, got {v!r}")
    return float(v[0]), float(v[1])


def _text(table: dict, key: str, source: str, where: str, *, choices: tuple[str, ...] | None = None,
          required: bool = True, default: str = "") -> str:
    if key not in table:
        if required:
            _fail(source, where, f"'{key}' is missing")
        return default
    v = table[key]
    if not isinstance(v, str) or not v.strip():
        _fail(source, where, f"'{key}' must be non-empty text, got {v!r}")
    if choices is not None and v not in choices:
        _fail(source, where, f"'{key}' must be {' or '.join(repr(c) for c in choices)}, got {v!r}")
    return v.strip()


def _plate(data: Any, source: str) -> Plate:
    if not isinstance(data, dict):
        _fail(source, "[plate]", "the table is missing")
    where = "[plate]"
    pitch = _length(data, "pitch", source, where)
    hole = _length(data, "hole_diameter", source, where)
    if hole >= pitch:
        _fail(source, where, f"'hole_diameter' {hole:g} mm must be smaller than 'pitch' {pitch:g} mm")
    size = data.get("size")
    if (not isinstance(size, list) or len(size) != 2 or not all(_number(x) and x > 0 for x in size)):
        _fail(source, where, f"'size' must be [x, y] in mm, two positive numbers, got {size!r}")
    if min(size) < pitch:
        _fail(source, where, f"'size' {size!r} must be at least one pitch ({pitch:g} mm) each way")
    thickness = _length(data, "thickness", source, where)
    return Plate(pitch=pitch, hole_diameter=hole, size=(float(size[0]), float(size[1])), thickness=thickness,
                 id=_text(data, "id", source, where, required=False, default="PLATE"),
                 description=_text(data, "description", source, where, required=False),
                 extra=tuple(sorted((k, _frozen(v)) for k, v in data.items() if k not in _PLATE_KEYS)))


def _element(data: Any, i: int, source: str) -> Element:
    if not isinstance(data, dict):
        _fail(source, f"element {i}", "each [[element]] must be a table")
    ident = data.get("id")
    where = f"element {ident!r}" if isinstance(ident, str) and ident.strip() else f"element {i}"
    eid = _text(data, "id", source, where)
    role = _text(data, "role", source, where, choices=ROLES)
    direction = _text(data, "direction", source, where, choices=DIRECTIONS)
    height = _range(data, "height", source, where)
    reach = _range(data, "reach", source, where)
    diameter = _length(data, "diameter", source, where)
    tip_radius = _length(data, "tip_radius", source, where)
    force_max = None
    if "force_max" in data or role == "clamp":
        if "force_max" not in data:
            _fail(source, where, "'force_max' is missing (a clamp's rated force, N)")
        force_max = _length(data, "force_max", source, where)
    parts = data.get("parts", 1)
    if not isinstance(parts, int) or isinstance(parts, bool) or parts < 1:
        _fail(source, where, f"'parts' must be an integer >= 1, got {parts!r}")
    tip = _text(data, "tip", source, where, choices=("sphere", "flat"), required=False, default="sphere")
    if direction == "side" and reach[0] < diameter / 2:
        _fail(source, where, f"'reach' must start at least at the body's radius {diameter / 2:g} mm for a side "
                             f"element (its contact lies outside its own post), got {list(reach)!r}")
    if height[0] < tip_radius and direction != "down":
        _fail(source, where, f"'height' must start at least at 'tip_radius' {tip_radius:g} mm, got {list(height)!r}")
    arm_width = _length(data, "arm_width", source, where, required=False, default=2 * tip_radius)
    arm_thickness = _length(data, "arm_thickness", source, where, required=False, default=diameter / 2)
    swivel = _length(data, "swivel", source, where, required=False, default=0.0, positive=False)
    if swivel >= 45.0 or (swivel > 0 and tip != "flat"):
        _fail(source, where, f"'swivel' must be below 45 degrees, on a flat tip (tip = \"flat\"), got {swivel!r}"
                             + ("" if tip == "flat" else f" on a {tip} tip"))
    spindle = _length(data, "spindle", source, where, required=False, default=0.0, positive=False)
    if spindle > 0 and direction != "down":
        _fail(source, where, f"'spindle' is for a clamp pressing down (direction = \"down\"), got direction {direction!r}")
    tilt = _tilt(data, source, where, direction)
    pin = data.get("pin", False)
    if not isinstance(pin, bool):
        _fail(source, where, f"'pin' must be true or false, got {pin!r}")
    if pin and (direction != "side" or role != "locator" or tilt != (0.0, 0.0)):
        _fail(source, where, "'pin' is for a locator pushing sideways (role = \"locator\", direction = \"side\", "
                             f"no 'tilt'), got role {role!r}, direction {direction!r}")
    if pin and reach[0] < diameter / 2 + tip_radius:
        _fail(source, where, f"'reach' of a pin must start at least at the holder's radius plus the pin's, "
                             f"{diameter / 2 + tip_radius:g} mm, got {list(reach)!r}")
    extra = tuple(sorted((k, _frozen(v)) for k, v in data.items() if k not in _ELEMENT_KEYS))
    return Element(id=eid, role=role, direction=direction, height=height, reach=reach, diameter=diameter,
                   tip_radius=tip_radius, force_max=force_max,
                   description=_text(data, "description", source, where, required=False),
                   parts=parts, tip=tip, arm_width=arm_width, arm_thickness=arm_thickness, swivel=swivel,
                   spindle=spindle, tilt=tilt, pin=pin, extra=extra)


#: the steepest setting a tilting head may have, degrees either side of horizontal
_TILT_MAX = 60.0


def _tilt(data: dict, source: str, where: str, direction: str) -> tuple[float, float]:
    if "tilt" not in data:
        return (0.0, 0.0)
    v = data["tilt"]
    if (not isinstance(v, list) or len(v) != 2 or not all(_number(x) for x in v)
            or not -_TILT_MAX <= v[0] <= v[1] <= _TILT_MAX):
        _fail(source, where, f"'tilt' must be [lo, hi] in degrees with -{_TILT_MAX:g} <= lo <= hi <= {_TILT_MAX:g}, "
                             f"got {v!r}")
    tilt = (float(v[0]) + 0.0, float(v[1]) + 0.0)
    if tilt != (0.0, 0.0) and direction != "side":
        _fail(source, where, f"'tilt' is for an element pushing sideways (direction = \"side\"), got direction "
                             f"{direction!r}")
    return tilt


def _frozen(value: Any) -> Any:
    """A TOML value made hashable (lists as tuples, tables as sorted (key, value) pairs)."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _frozen(v)) for k, v in value.items()))
    return value


def catalog_from_dict(data: dict[str, Any], *, source: str = "catalogue") -> Catalog:
    """A catalogue from the tables of a TOML file.

    Parameters
    ----------
    data : dict
        ``{"plate": {...}, "element": [{...}, ...]}``.
    source : str
        Where the data came from, for messages.

    Returns
    -------
    Catalog

    Raises
    ------
    ConfigError
        One line naming ``source``, the element (by id, or by position when it has none) and the
        field at fault.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected the tables [plate] and [[element]]")
    unknown = sorted(set(data) - {"plate", "element"})
    if unknown:
        raise ConfigError(f"{source}: unknown table '{unknown[0]}' (a catalogue has [plate] and [[element]])")
    plate = _plate(data.get("plate"), source)
    raw = data.get("element")
    if not isinstance(raw, list) or not raw:
        raise ConfigError(f"{source}: no [[element]] tables (a catalogue needs at least one element)")
    elements = tuple(_element(e, i, source) for i, e in enumerate(raw))
    seen: set[str] = set()
    for e in elements:
        if e.id in seen:
            raise ConfigError(f"{source}: element {e.id!r}: 'id' is given twice")
        seen.add(e.id)
    return Catalog(plate=plate, elements=elements, source=source)


def load_catalog(path: str | Path | None = None) -> Catalog:
    """Read and validate a catalogue file.

    Parameters
    ----------
    path : str or Path, optional
        A TOML catalogue; None or "" reads the default shipped in the package
        (``fixturekit/hardware/default_catalog.toml``), "default" and "small" (when no such file
        exists) the shipped default and small-parts (``small_catalog.toml``) catalogues.

    Returns
    -------
    Catalog

    Raises
    ------
    ConfigError
        A missing or unreadable file, bad TOML, or a bad field: one line naming the file, the
        element and the field.
    """
    name = DEFAULT_CATALOG if path is None or str(path) == "" else SHIPPED.get(str(path))
    if name is not None and not Path(str(path or "")).is_file():
        return _shipped(name)
    return catalog_from_dict(read_toml(path, "catalogue"), source=str(path))


@functools.lru_cache(maxsize=4)
def _shipped(name: str) -> Catalog:
    """A catalogue shipped in the package (read once: catalogues are immutable)."""
    ref = resources.files(__package__).joinpath(name)
    return catalog_from_dict(tomllib.loads(ref.read_text(encoding="utf-8")), source=name)
