"""Realisation: one catalogue element in one grid hole for every contact of a layout.

All coordinates are plate coordinates in mm (a hole at the origin, x and y along the grid, z = 0
on the plate's top face, +z up); forces are in N. A contact (point, unit inward normal, role,
preload) is realised by element ``e`` in hole ``h`` when

- ``e`` has the contact's role;
- its push direction is within ``hardware.angle_tol_deg`` of the contact's inward normal: +z for
  ``up``, -z for ``down``, and for ``side`` the horizontal direction ``u`` from the hole's centre
  to the contact, or for a tilting side element (``e.tilt = (lo, hi)``) ``cos t u + sin t z``
  with its setting ``t = clip(elevation of the normal, lo, hi)``; a pin (``e.pin``, a side
  locator) pushes along the normal, its holder turned to the hole from any direction;
- the contact's height ``z`` lies in ``e.height`` (a tilting element's pivot, ``z - reach tan t``)
  and its horizontal distance from the hole's centre (the reach) in ``e.reach``, both within
  ``hardware.position_tol``;
- a clamp's preload is at most ``e.force_max``;
- no other contact of the layout uses ``h``;
- given the part, ``e``'s body clears the part and every other contact's element.

A swivel pad is turned onto the contact's normal; where so turned it meets the part, it is turned
onto the part's facet under the contact instead, when that is within its swivel of the push (a
smoothed normal on a flat band next to a fillet leans towards the fillet, and a pad turned onto it
stands into the band: the real pad swivels flat onto the facet it touches).

Of the pairs that qualify the simplest is preferred: the fewest parts, then the smallest reach,
then the smallest rating (a clamp), then the catalogue's order; a pin comes after every other
element (it is for a hole's wall, where a stop's body meets the part). The tests over holes are numpy
operations on all holes at once; the body tests (FCL) run on each contact's preferred pairs until
``_OPTIONS`` of them clear the part. One pair per contact is then chosen by a depth-first search
over those options (:func:`_arrange`): no two contacts share a hole or bring their bodies within
``element_clearance``. Crowded layouts (a small part with nine elements round it) need it: the
first choice of one contact may take the hole, or the room, the only choice of another needs.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import trimesh

from .._shared.validate import check_contacts
from ..access import collision
from ..config import HardwareConfig
from .bodies import element_pieces, part_model, piece_hits_part
from .catalog import ROLES, Catalog, Element

__all__ = ["BUILDABLE", "CONTACT_STATUSES", "NOT_BUILDABLE", "Realisation", "direction_reason", "grid_label",
           "realise_contacts", "seat_lift"]

logger = logging.getLogger(__name__)

#: heights along a post's axis tested for lying inside the part (the screen before FCL)
_AXIS_SAMPLES = 12
#: per contact: the preferred pairs that clear the part kept for the arrangement search, and
#: how many pairs (after the screen) are tried with FCL to find them
_OPTIONS, _SCANNED = 8, 40
#: the arrangement search's budget: options tried in all
_NODES = 4000
#: a down clamp's arm heights tried above its pad: its spindle in this many equal steps
_LIFTS = 4

#: a layout every contact of which has an element and a hole
BUILDABLE = "OK"
#: a layout some contact of which cannot be built (``Realisation.reason`` says which and why)
NOT_BUILDABLE = "NOT_BUILDABLE"
#: per-contact statuses: realised; no element has its role, direction, height and rating; elements
#: fit but no hole is within their reach; every fitting element and hole meets the part, or the
#: other contacts' elements (or takes the only hole another needs)
CONTACT_STATUSES = ("OK", "NO_ELEMENT", "NO_HOLE", "COLLIDES")


def grid_label(ix, iy):
    """A hole's label on the plate: column letter(s) from ``ix`` and row number ``iy + 1``.

    ``grid_label(2, 3)`` is ``"C4"``; column 26 is ``"AA"``.

    Parameters
    ----------
    ix, iy : int or (n,) int
        Hole indices along x and y (0-based).

    Returns
    -------
    str, or (n,) object array of str ("" where an index is negative)
    """
    def one(i: int, j: int) -> str:
        if i < 0 or j < 0:
            return ""
        letters = ""
        i += 1
        while i:
            i, rem = divmod(i - 1, 26)
            letters = chr(ord("A") + rem) + letters
        return f"{letters}{j + 1}"

    if np.ndim(ix) == 0 and np.ndim(iy) == 0:
        return one(int(ix), int(iy))
    ix, iy = np.broadcast_arrays(np.asarray(ix, dtype=np.int64), np.asarray(iy, dtype=np.int64))
    return np.array([one(int(i), int(j)) for i, j in zip(ix.ravel(), iy.ravel(), strict=True)],
                    dtype=object).reshape(ix.shape)


@dataclass(frozen=True)
class Realisation:
    """A layout's contacts realised by catalogue elements in grid holes (plate coordinates, mm).

    Attributes
    ----------
    status : str
        ``BUILDABLE`` ("OK") or ``NOT_BUILDABLE``.
    reason : str
        "" when buildable, else the failing contacts' reasons joined by "; ".
    points, normals : (m, 3) float
        The contacts as given (unit inward normals).
    roles : (m,) object
        "locator" or "clamp".
    preload : (m,) float
        Each clamp's preload, N (NaN for locators).
    element : (m,) object
        Catalogue id of each contact's element ("" where none).
    hole_index : (m, 2) int
        (ix, iy) of each element's hole (-1 where none).
    hole_xy : (m, 2) float
        The hole's centre, mm (NaN where none): ``hole_index * pitch``.
    height : (m,) float
        The element's height setting: the contact's height above the plate, mm.
    reach : (m,) float
        The contact's horizontal distance from the hole's centre, mm.
    angle : (m,) float
        Direction from the hole's centre to the contact (a side element's push direction),
        degrees from +x in (-180, 180]; 0 where the reach is 0.
    lift : (m,) float
        How far a down clamp's arm stands above its pad, the pad hanging on its spindle (mm; 0
        where the arm sits on the pad, and for other elements).
    tilt : (m,) float
        A tilting side element's setting: its push direction's elevation above horizontal,
        degrees (negative: pushing down; 0 for other elements and where none).
    contact_status : (m,) object
        One of :data:`CONTACT_STATUSES`.
    contact_reason : (m,) object
        "" or one sentence ("contact 3: no element reaches 212.0 mm above the plate").
    catalog : Catalog
    pad_normals : (m, 3) float
        The unit inward normal each element's tip is turned onto (a swivel pad's axis, a ball's
        centre line): the contact's normal, or the facet's under it where a swivel pad sits flat
        on that instead (None given: ``normals``).
    """

    status: str
    reason: str
    points: np.ndarray
    normals: np.ndarray
    roles: np.ndarray
    preload: np.ndarray
    element: np.ndarray
    hole_index: np.ndarray
    hole_xy: np.ndarray
    height: np.ndarray
    reach: np.ndarray
    angle: np.ndarray
    lift: np.ndarray
    tilt: np.ndarray
    contact_status: np.ndarray
    contact_reason: np.ndarray
    catalog: Catalog
    pad_normals: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.pad_normals is None:
            object.__setattr__(self, "pad_normals", self.normals.copy())
        for name in ("points", "normals", "roles", "preload", "element", "hole_index", "hole_xy", "height",
                     "reach", "angle", "lift", "tilt", "contact_status", "contact_reason", "pad_normals"):
            getattr(self, name).flags.writeable = False

    def __len__(self) -> int:
        return len(self.points)

    @property
    def buildable(self) -> bool:
        return self.status == BUILDABLE

    @property
    def labels(self) -> np.ndarray:
        """(m,) object: each element's grid hole ("C4"; "" where none)."""
        return grid_label(self.hole_index[:, 0], self.hole_index[:, 1])

    def elements(self) -> list[Element | None]:
        """Each contact's catalogue element (None where none)."""
        return [self.catalog.element(e) if e else None for e in self.element]

    def element_contacts(self) -> np.ndarray:
        """(m, 3) float: where the elements put the contacts, from hole, reach, angle and height (mm).

        Equal to ``points`` within ``hardware.position_tol`` for realised contacts; NaN elsewhere.
        """
        a = np.radians(self.angle)
        return np.column_stack([self.hole_xy[:, 0] + self.reach * np.cos(a),
                                self.hole_xy[:, 1] + self.reach * np.sin(a), self.height])

    def pieces(self, i: int, *, backoff: float = 0.0) -> tuple[trimesh.Trimesh, ...]:
        """Contact ``i``'s element as convex pieces in plate coordinates (empty where none)."""
        if not self.element[i]:
            return ()
        return element_pieces(self.catalog.element(self.element[i]), self.hole_xy[i], self.height[i],
                              self.reach[i], self.angle[i], backoff=backoff, normal=self.pad_normals[i],
                              lift=self.lift[i], tilt=self.tilt[i])


def _check_contacts(points, normals, roles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    points, normals, _ = check_contacts(points, normals, allow_empty=True)
    norm = np.linalg.norm(normals, axis=1)
    roles = np.asarray(roles, dtype=object)
    if roles.shape != (len(points),):
        raise ValueError(f"roles must have shape ({len(points)},), got {roles.shape}")
    bad = [r for r in roles if r not in ROLES]
    if bad:
        raise ValueError(f"roles must be 'locator' or 'clamp', got {bad[0]!r}")
    return points, normals / norm[:, None], roles


def _check_preloads(preloads, roles: np.ndarray) -> np.ndarray:
    """(m,) preload per contact (NaN for locators) from (m,) or (c,) clamp preloads in N."""
    m = len(roles)
    clamps = np.flatnonzero(roles == "clamp")
    out = np.full(m, np.nan)
    if preloads is None:
        out[clamps] = 0.0
        return out
    values = np.asarray(preloads, dtype=np.float64).ravel()
    if len(values) == m:
        out[clamps] = values[clamps]
    elif len(values) == len(clamps):
        out[clamps] = values
    else:
        raise ValueError(f"preloads must have one value per clamp ({len(clamps)}) or per contact ({m}), "
                         f"got {len(values)}")
    if np.any(~np.isfinite(out[clamps])) or np.any(out[clamps] < 0):
        raise ValueError("preloads must be finite forces >= 0 N")
    return out


def _config(config: HardwareConfig | None) -> HardwareConfig:
    if config is None:
        return HardwareConfig()
    if not isinstance(config, HardwareConfig):
        raise TypeError(f"config must be a HardwareConfig (StudyConfig.hardware), got {type(config).__name__}")
    return config


def _table(catalog: Catalog) -> dict[str, np.ndarray]:
    """The catalogue's elements as arrays (E,)."""
    els = catalog.elements
    return {
        "role": np.array([e.role for e in els], dtype=object),
        "direction": np.array([e.direction for e in els], dtype=object),
        "h": np.array([e.height for e in els], dtype=np.float64).reshape(-1, 2),
        "r": np.array([e.reach for e in els], dtype=np.float64).reshape(-1, 2),
        "force": np.array([np.inf if e.force_max is None else e.force_max for e in els]),
        "parts": np.array([e.parts for e in els], dtype=np.int64),
        "sphere": np.array([e.tip == "sphere" for e in els], dtype=bool),
        "radius": np.array([e.diameter / 2 for e in els], dtype=np.float64),
        "swivel": np.array([e.swivel for e in els], dtype=np.float64),
        "tilt": np.array([e.tilt for e in els], dtype=np.float64).reshape(-1, 2),
        "pin": np.array([e.pin for e in els], dtype=bool),
    }


def _setting(normals: np.ndarray, table: dict) -> np.ndarray:
    """(m, E) degrees: each element's push elevation for each contact, the elevation of the contact's
    inward normal clipped to the element's tilt range (0 for elements that do not tilt)."""
    elevation = np.degrees(np.arcsin(np.clip(normals[:, 2], -1.0, 1.0)))[:, None]
    return np.clip(elevation, table["tilt"][None, :, 0], table["tilt"][None, :, 1]) + 0.0


def _tolerance(table: dict, cfg) -> np.ndarray:
    """(E,) degrees each element's push direction may lie off a contact's inward normal: the
    configured ``angle_tol_deg``, or a swivel pad's turn where larger."""
    return np.maximum(cfg.angle_tol_deg, table["swivel"])


def _direction_ok(normals: np.ndarray, table: dict, cfg) -> np.ndarray:
    """(m, E) whether the element's direction can match the normal (side: the normal's elevation is
    within the tolerance of the element's tilt range, [0, 0] for a horizontal push)."""
    tol = _tolerance(table, cfg)
    cos_tol = np.cos(np.radians(tol))[None, :]
    low = np.sin(np.radians(np.maximum(table["tilt"][:, 0] - tol, -90.0)))[None, :]
    high = np.sin(np.radians(np.minimum(table["tilt"][:, 1] + tol, 90.0)))[None, :]
    nz = normals[:, 2][:, None]
    d = table["direction"][None, :]
    return (((d == "up") & (nz >= cos_tol)) | ((d == "down") & (-nz >= cos_tol))
            | ((d == "side") & (nz >= low) & (nz <= high)))


def _pivot_range(setting: np.ndarray, table: dict) -> tuple[np.ndarray, np.ndarray]:
    """(m, E) each, the lowest and highest contact heights an element reaches at its setting (mm):
    its height range (a tilting element's pivot) plus ``reach tan t`` over its reach range."""
    rise = np.tan(np.radians(setting))[..., None] * table["r"][None]          # (m, E, 2)
    return table["h"][None, :, 0] + rise.min(axis=2), table["h"][None, :, 1] + rise.max(axis=2)


def _fit(points, normals, roles, preload, table, cfg) -> dict[str, np.ndarray]:
    """(m, E) masks of the element-level conditions, each on top of the previous ones."""
    tol = cfg.position_tol
    z = points[:, 2][:, None]
    role = roles[:, None] == table["role"][None, :]
    direction = role & _direction_ok(normals, table, cfg)
    zlo, zhi = _pivot_range(_setting(normals, table), table)
    height = direction & (z >= zlo - tol) & (z <= zhi + tol)
    p = np.where(np.isnan(preload), 0.0, preload)[:, None]
    force = height & (p <= table["force"][None, :] * (1 + 1e-9))
    return {"role": role, "direction": direction, "height": height, "force": force, "zlo": zlo, "zhi": zhi}


def _fmt_n(n: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.2f}".replace("-0.00", "0.00") for v in n) + ")"


def _element_reason(i: int, point, normal, role: str, preload: float, table, masks, cfg) -> str:
    """Why no element fits contact ``i``, in words."""
    z = float(point[2])
    if not masks["role"][i].any():
        return f"contact {i}: the catalogue has no {role}"
    if not masks["direction"][i].any():
        return direction_reason(i, normal, role, table, cfg)
    if not masks["height"][i].any():
        # the contact heights each fitting element reaches (a tilting one's pivot range moved by reach tan t)
        fit = masks["direction"][i]
        h = np.column_stack([masks["zlo"][i, fit], masks["zhi"][i, fit]])
        if z < 0:
            return f"contact {i}: it lies {-z:.1f} mm below the plate's top face"
        if z > h[:, 1].max():
            return f"contact {i}: no {role} reaches {z:.1f} mm above the plate (the highest reaches {h[:, 1].max():.1f} mm)"
        if z < h[:, 0].min():
            return (f"contact {i}: it is {z:.1f} mm above the plate, below every fitting {role}'s lowest "
                    f"setting ({h[:, 0].min():.1f} mm)")
        return f"contact {i}: no {role}'s height range holds {z:.1f} mm above the plate"
    rated = table["force"][masks["height"][i]]
    return (f"contact {i}: its preload of {preload:.0f} N exceeds the rating of every clamp that fits "
            f"(the largest is {rated.max():.0f} N)")


def direction_reason(i: int, normal, role: str, table, cfg) -> str:
    """Why no element of ``role`` pushes near contact ``i``'s inward normal, in words (naming the
    widest tilt of the catalogue's tilting side elements of that role, where it has any)."""
    mine = table["role"] == role
    dirs = sorted(set(table["direction"][mine]))
    widest = float(_tolerance(table, cfg)[mine].max(initial=cfg.angle_tol_deg))
    why = (f"contact {i}: no {role} pushes within {widest:g}° of its inward normal "
           f"{_fmt_n(normal)} (the catalogue's {role}s push {', '.join(dirs) or 'nowhere'}")
    tilting = mine & (table["direction"] == "side") & np.any(table["tilt"] != 0.0, axis=1)
    elevation = float(np.degrees(np.arcsin(np.clip(normal[2], -1.0, 1.0))))
    lo, hi = (float(table["tilt"][tilting, 0].min()), float(table["tilt"][tilting, 1].max())) if tilting.any() else (0, 0)
    # the tilt is named for a normal nearer the tilting range than the vertical (a sloped face)
    if tilting.any() and abs(elevation) - max(-lo, hi) < 90.0 - abs(elevation):
        why += (f"; a side {role} tilts from {_fmt_deg(lo)} to {_fmt_deg(hi)}, the normal is "
                f"{_fmt_deg(elevation)}")
    return why + ")"


def _fmt_deg(elevation: float) -> str:
    """An elevation in words: "27° down", "12° up", "horizontal"."""
    text = f"{abs(elevation):.0f}"
    if text == "0":
        return "horizontal"
    return f"{text}° {'down' if elevation < 0 else 'up'}"


def _pairs(point, normal, elements: np.ndarray, setting: np.ndarray, table, hole_xy, free, cfg):
    """The (element, hole) pairs that realise one contact, preferred first.

    ``setting`` (k0,): each element's push elevation for this contact, degrees (:func:`_setting`).

    Returns (element indices (k,), hole indices (k,), reach (k,), angle (k,) degrees, tilt (k,)
    degrees, nearest hole distance of the fitting elements or inf).
    """
    cos_tol = np.cos(np.radians(_tolerance(table, cfg)[elements]))[:, None]     # (k0, 1)
    tol = cfg.position_tol
    delta = point[:2][None, :] - hole_xy                      # (H, 2) from each hole to the contact
    d = np.hypot(delta[:, 0], delta[:, 1])                    # (H,)
    r = table["r"][elements]                                   # (k0, 2)
    ok = (d[None, :] >= r[:, :1] - tol) & (d[None, :] <= r[:, 1:] + tol) & free[None, :]
    # a side element pushes from its hole towards the contact; a pin's holder may point anywhere
    side = (table["direction"][elements] == "side") & ~table["pin"][elements]
    if side.any():
        with np.errstate(invalid="ignore", divide="ignore"):
            u = delta / d[:, None]
        t = np.radians(setting[side])[:, None]                # (s, 1)
        # the normal's component along the push, cos t u + sin t z
        cos = np.where(d > 0, np.cos(t) * (u @ normal[:2])[None, :] + np.sin(t) * normal[2], -1.0)
        ok[side] &= cos >= cos_tol[side] - 1e-9
        tilted = setting[side] != 0.0
        if tilted.any():                                      # the pivot, reach tan t below the contact
            rows = np.flatnonzero(side)[tilted]
            pivot = point[2] - d[None, :] * np.tan(t[tilted])
            h = table["h"][elements[rows]]
            ok[rows] &= (pivot >= h[:, :1] - tol) & (pivot <= h[:, 1:] + tol)
    e_i, h_i = np.nonzero(ok)
    e_idx = elements[e_i]
    rating = np.where(np.isinf(table["force"][e_idx]), 0.0, table["force"][e_idx])
    # fewer parts first, then the nearest hole, the lower rating; a pin only after every stop
    order = np.lexsort((e_idx, rating, d[h_i], table["parts"][e_idx], table["pin"][e_idx]))
    e_idx, h_i, tilt = e_idx[order], h_i[order], setting[e_i[order]]
    reach = d[h_i]
    angle = np.where(reach > tol, np.degrees(np.arctan2(delta[h_i, 1], delta[h_i, 0])), 0.0)
    return e_idx, h_i, reach, angle, tilt, float(d[free].min()) if free.any() else np.inf


def realise_contacts(points: np.ndarray, normals: np.ndarray, roles, preloads, catalog: Catalog,
                     config: HardwareConfig | None = None, *,
                     part_mesh: trimesh.Trimesh | None = None) -> Realisation:
    """Choose one catalogue element and one grid hole for each contact.

    Why one long function: the contacts' element checks, their options and the arrangement of
    the options are one pass whose statuses and reasons come from all three.

    Parameters
    ----------
    points : (m, 3) float
        Contact points in plate coordinates, mm (``setup.transform`` applied).
    normals : (m, 3) float
        Unit inward normals at the contacts (into the part), plate coordinates.
    roles : (m,) str
        "locator" or "clamp" per contact.
    preloads : (c,) or (m,) float, or None
        The clamps' preloads in N: one per clamp in contact order (``ClampingResult.clamp_forces``),
        or one per contact (locators' values ignored); None: 0 N.
    catalog : Catalog
    config : HardwareConfig, optional
        ``StudyConfig.hardware``; the defaults otherwise.
    part_mesh : trimesh.Trimesh, optional
        The part in plate coordinates (closed). With it, an (element, hole) pair is taken only if
        the element's body (backed off its contact by ``backoff``) clears the part, and clears the
        other contacts' elements by ``element_clearance``.

    Returns
    -------
    Realisation
        Never raises for a contact that cannot be built: its status and reason say why.

    Raises
    ------
    ValueError
        Arrays of the wrong shape, unknown roles, negative preloads.
    """
    cfg = _config(config)
    points, normals, roles = _check_contacts(points, normals, roles)
    preload = _check_preloads(preloads, roles)
    m = len(points)
    table = _table(catalog)
    masks = _fit(points, normals, roles, preload, table, cfg)
    setting = _setting(normals, table)
    hole_index, hole_xy = catalog.plate.holes()
    part = part_model(part_mesh) if part_mesh is not None else None

    out_e = np.full(m, "", dtype=object)
    out_h = np.full(m, -1, dtype=np.int64)
    out_reach = np.full(m, np.nan)
    out_angle = np.full(m, np.nan)
    out_lift = np.zeros(m)
    out_tilt = np.zeros(m)
    out_pad = normals.copy()
    status = np.full(m, "OK", dtype=object)
    reason = np.full(m, "", dtype=object)

    all_free = np.ones(len(hole_xy), dtype=bool)
    fits = [np.flatnonzero(masks["force"][i]) for i in range(m)]
    options: dict[int, list[_Option]] = {}
    for i in range(m):
        if not len(fits[i]):
            status[i] = "NO_ELEMENT"
            reason[i] = _element_reason(i, points[i], normals[i], roles[i], preload[i], table, masks, cfg)
            continue
        e_idx, h_i, reach, angle, tilt, nearest = _pairs(points[i], normals[i], fits[i], setting[i, fits[i]], table,
                                                         hole_xy, all_free, cfg)
        if not len(e_idx):
            status[i] = "NO_HOLE"
            reason[i] = _hole_reason(i, fits[i], table, nearest, cfg)
            continue
        if part is None:
            options[i] = [_Option(int(e), int(h), float(a), float(b), None, tilt=float(t))
                          for e, h, a, b, t in zip(e_idx, h_i, reach, angle, tilt, strict=True)]
        else:
            options[i] = _clear_options(catalog, e_idx, h_i, reach, angle, tilt, hole_xy, points[i], normals[i], part,
                                        cfg, table)
        if not options[i]:
            del options[i]
            first = catalog.elements[e_idx[0]].id
            ix, iy = hole_index[h_i[0]]
            status[i] = "COLLIDES"
            reason[i] = (f"contact {i}: every element and hole that fits meets the part "
                         f"({len(e_idx)} tried, the first {first} at {grid_label(ix, iy)})")
    chosen, stuck = _arrange(options, cfg.element_clearance)
    for i, opts in options.items():
        if i in chosen:
            o = opts[chosen[i]]
            out_e[i], out_h[i], out_reach[i], out_angle[i] = catalog.elements[o.element].id, o.hole, o.reach, o.angle
            out_lift[i], out_tilt[i] = o.lift, o.tilt
            if o.pad_normal is not None:
                out_pad[i] = o.pad_normal
        else:
            status[i] = "COLLIDES"
            clash = sorted(stuck.get(i, ()))
            reason[i] = (f"contact {i}: every element and hole that fits meets another element or takes its hole "
                         f"({len(opts)} tried" + (f"; in the way: contact {', '.join(map(str, clash))}" if clash else "")
                         + ")")
    ok = out_h >= 0
    idx = np.where(ok[:, None], hole_index[np.maximum(out_h, 0)], -1)
    xy = np.where(ok[:, None], hole_xy[np.maximum(out_h, 0)], np.nan)
    bad = [reason[i] for i in range(m) if status[i] != "OK"]
    return Realisation(status=BUILDABLE if not bad else NOT_BUILDABLE, reason="; ".join(bad),
                       points=points, normals=normals, roles=roles, preload=preload, element=out_e,
                       hole_index=idx, hole_xy=xy, height=np.where(ok, points[:, 2], np.nan),
                       reach=out_reach, angle=out_angle, lift=out_lift, tilt=out_tilt, contact_status=status, contact_reason=reason,
                       catalog=catalog, pad_normals=out_pad)


def _post_tops(elements: list[Element], height: float, reach: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """(k,) top of each element's post above the plate, mm, for a contact at ``height`` (a tilting
    side element's pivot ``reach tan tilt`` below it)."""
    out = []
    for e, pivot in zip(elements, height - reach * np.tan(np.radians(tilt)), strict=True):
        if e.pin:                      # the holder's base; the pin stands in the part's hole
            out.append(e.arm_thickness)
        elif e.direction == "up":
            out.append(height - e.tip_radius)
        elif e.direction == "down":
            out.append(height + e.tip_radius + e.arm_thickness)
        else:
            out.append(pivot + max(e.diameter / 2, e.tip_radius))
    return np.array(out)


@dataclass(eq=False)
class _Option:
    """One (element, hole) pair that realises a contact: catalogue index, hole index, reach (mm),
    angle (degrees), the convex pieces of its body (None without a part), a down clamp's lift (mm), a
    tilting side element's setting (degrees) and, where a swivel pad sits on the facet under the
    contact rather than on the contact's normal, that facet's inward normal."""

    element: int
    hole: int
    reach: float
    angle: float
    pieces: tuple | None
    lift: float = 0.0
    tilt: float = 0.0
    pad_normal: np.ndarray | None = None
    _model: collision.Model | None = field(default=None, init=False, repr=False)

    def model(self) -> collision.Model:
        """The BVH model of the body, built when the arrangement first compares it with another
        option (most options are never compared: the first that fits is usually taken)."""
        if self._model is None:
            self._model = collision.bvh_model(trimesh.util.concatenate(list(self.pieces)))
        return self._model


def _hole_reason(i: int, fits: np.ndarray, table, nearest: float, cfg) -> str:
    """Why no grid hole holds an element that fits contact ``i``, in words."""
    r = table["r"][fits]
    side = (table["direction"][fits] == "side") & ~table["pin"][fits]
    why = (f"contact {i}: no grid hole within reach of an element that fits (the nearest hole is {nearest:.1f} mm "
           f"away horizontally; those elements reach {r[:, 0].min():.1f} to {r[:, 1].max():.1f} mm")
    if side.all():
        widest = float(_tolerance(table, cfg)[fits].max())
        why += f", and a side element's hole must lie behind the contact within {widest:g}° of its normal"
    return why + ")"


def _facet_normal(part, point: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """The inward unit normal of the part's facet nearest ``point`` (None where it is the contact's own
    ``normal`` to within 0.1°: nothing to try)."""
    _, _, tri = trimesh.proximity.closest_point(part.mesh, point[None])
    facet = -np.asarray(part.mesh.face_normals[int(tri[0])], dtype=np.float64)
    return None if facet @ normal > np.cos(np.radians(0.1)) else facet


def _push(element: Element, reach: float, angle: float, tilt: float) -> np.ndarray:
    """(3,) the element's unit push direction for a contact at ``reach`` and ``angle`` (degrees) from its hole."""
    if element.direction == "up":
        return np.array([0.0, 0.0, 1.0])
    if element.direction == "down":
        return np.array([0.0, 0.0, -1.0])
    a, t = np.radians(angle), np.radians(tilt)
    return np.array([np.cos(t) * np.cos(a), np.cos(t) * np.sin(a), np.sin(t)])


def _clear_options(catalog, e_idx, h_i, reach, angle, tilt, hole_xy, point, normal, part, cfg, table) -> list[_Option]:
    """The preferred pairs (at most ``_OPTIONS``) whose body clears the part, in order of preference."""
    # a screen over every pair at once: a post whose axis runs through the part below its top
    # (one inside test per hole and height sample) cannot be clear; FCL decides the rest
    tops = _post_tops([catalog.elements[e] for e in e_idx], float(point[2]), reach, tilt)
    holes, inverse = np.unique(h_i, return_inverse=True)
    z = np.linspace(0.0, max(float(tops.max()), 0.0), _AXIS_SAMPLES + 1)[1:]
    samples = np.column_stack([np.repeat(hole_xy[holes], len(z), axis=0), np.tile(z, len(holes))])
    inside = part.mesh.contains(samples).reshape(len(holes), len(z))
    screened = np.any(inside[inverse] & (z[None, :] < tops[:, None]), axis=1)
    out: list[_Option] = []
    tols = _tolerance(table, cfg)
    facet: list = []                   # the facet's normal under the contact, found once when needed
    for k in np.flatnonzero(~screened)[:_SCANNED]:
        element = catalog.elements[e_idx[k]]
        # a down clamp's arm may rise on its spindle over a wall between the hole and the contact
        lifts = [0.0] + ([element.spindle * (j + 1) / _LIFTS for j in range(_LIFTS)] if element.spindle > 0 else [])
        found = None
        for lift in lifts:
            pieces = element_pieces(element, hole_xy[h_i[k]], point[2], reach[k], angle[k], backoff=cfg.backoff,
                                    normal=normal, lift=lift, tilt=tilt[k])
            if not piece_hits_part(pieces, part):
                found = (pieces, lift, None)
                break
        if found is None and element.swivel > 0 and element.tip != "sphere":
            if not facet:
                facet.append(_facet_normal(part, point, normal))
            push = _push(element, float(reach[k]), float(angle[k]), float(tilt[k]))
            axis = facet[0]
            # the pad swivels onto the facet only within its swivel of the push
            if axis is not None and axis @ push >= np.cos(np.radians(tols[e_idx[k]])) - 1e-9:
                for lift in lifts:
                    pieces = element_pieces(element, hole_xy[h_i[k]], point[2], reach[k], angle[k],
                                            backoff=cfg.backoff, normal=axis, lift=lift, tilt=tilt[k])
                    if not piece_hits_part(pieces, part):
                        found = (pieces, lift, axis)
                        break
        if found is not None:
            pieces, lift, axis = found
            out.append(_Option(int(e_idx[k]), int(h_i[k]), float(reach[k]), float(angle[k]), tuple(pieces), lift,
                               float(tilt[k]), axis))
        if len(out) == _OPTIONS:
            break
    return out


def _arrange(options: dict[int, list[_Option]], clearance: float) -> tuple[dict[int, int], dict[int, set]]:
    """One option per contact such that no two share a hole and every two bodies keep ``clearance``
    apart: a depth-first search, the contacts with the fewest options first, each contact's options
    in order of preference (so the first arrangement found is the greedy one when that works).

    Returns the arrangement (contact -> option index; the deepest partial one when the search fails
    or runs out of its ``_NODES``) and, for each contact the search could not place, the contacts
    whose choices stood in its way."""
    order = sorted(options, key=lambda i: (len(options[i]), i))
    clear: dict[tuple, bool] = {}

    def compatible(i: int, a: int, j: int, b: int) -> bool:
        oa, ob = options[i][a], options[j][b]
        if oa.hole == ob.hole:
            return False
        if oa.pieces is None or ob.pieces is None:
            return True
        key = (i, a, j, b) if i < j else (j, b, i, a)
        if key not in clear:
            clear[key] = collision.distance_many(oa.model(), np.eye(4)[None], ob.model())[0][0] >= clearance
        return clear[key]

    best: dict[int, int] = {}
    stuck: dict[int, set] = {}
    nodes = 0
    chosen: dict[int, int] = {}

    def search(depth: int) -> bool:
        nonlocal best, nodes
        if len(chosen) > len(best):
            best = dict(chosen)
        if depth == len(order):
            return True
        i = order[depth]
        blockers: set = set()
        for a in range(len(options[i])):
            nodes += 1
            if nodes > _NODES:
                return False
            against = [j for j, b in chosen.items() if not compatible(i, a, j, b)]
            if against:
                blockers.update(against)
                continue
            chosen[i] = a
            if search(depth + 1):
                return True
            del chosen[i]
            if nodes > _NODES:
                return False
        stuck.setdefault(i, set()).update(blockers)
        return False

    if search(0):
        return chosen, {}
    return best, {i: s for i, s in stuck.items() if i not in best}


def seat_lift(points: np.ndarray, normals: np.ndarray, roles, catalog: Catalog,
              config: HardwareConfig | None = None) -> float | None:
    """The least upward shift of the part that puts every contact in some fitting element's height range.

    The set-up pose decides where the part sits above the plate; rest buttons and pins come in
    fixed heights. Compose ``translate(0, 0, seat_lift(...))`` into the set-up transform so that
    the primary locators' contacts sit at heights the catalogue has.

    Parameters
    ----------
    points : (m, 3) float
        Contacts, plate coordinates, mm (the part resting on z = 0, say).
    normals : (m, 3) float
        Unit inward normals.
    roles : (m,) str
    catalog : Catalog
    config : HardwareConfig, optional

    Returns
    -------
    float or None
        The shift in mm (>= 0), or None when no single shift works (each contact still needs an
        element of its role and direction).
    """
    cfg = _config(config)
    points, normals, roles = _check_contacts(points, normals, roles)
    table = _table(catalog)
    masks = _fit(points, normals, roles, np.full(len(points), np.nan), table, cfg)
    usable = masks["direction"]                             # (m, E)
    if not usable.any(axis=1).all():
        return None
    good = good_lifts(points[:, 2], usable, table, cfg.position_tol)
    return float(good[0]) if len(good) else None


def good_lifts(z: np.ndarray, usable: np.ndarray, table: dict, tol: float) -> np.ndarray:
    """(L,) the lifts (mm, >= 0, ascending) that put every contact within the height range of one
    of its usable elements: contacts at heights ``z`` (k,), ``usable`` (k, E) from the elements'
    role and direction; the candidates are 0 and the lifts that bring a contact to a range's bound."""
    lifts = np.unique(np.concatenate([[0.0], (table["h"][None, :, 0] - z[:, None])[usable],
                                      (table["h"][None, :, 1] - z[:, None])[usable]]))
    lifts = lifts[lifts >= 0]
    zz = z[None, :, None] + lifts[:, None, None]            # (L, k, 1)
    inside = (zz >= table["h"][None, None, :, 0] - tol) & (zz <= table["h"][None, None, :, 1] + tol)
    return lifts[(inside & usable[None]).any(axis=2).all(axis=1)]
