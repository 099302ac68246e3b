"""Placing a layout on the baseplate grid: where the part sits, and where its contacts must move.

Brost & Goldberg's modular-fixture planner enumerates the part's placements on a grid of holes;
this module does the same for a layout found by the study. The set-up pose fixes which way is up;
what is left is the part's turn about the vertical (its *yaw*), its position over the grid (an
offset within one pitch, since the grid repeats) and its *seat*, the height at which the
primary locators' contacts sit (rest buttons come in fixed heights). For each placement every
contact is *snapped*: moved to the nearest position that some catalogue element in some grid
hole realises, staying on its face's tangent plane (:func:`snap_points`). The placement whose
contacts move least wins.

- **Yaws** are those that turn a side contact's push direction onto a grid axis (a shop lines a
  part's datum faces up with the grid), plus the set-up frame's own.
- **Offsets** are a ``steps x steps`` grid over one pitch; the part's footprint must lie on the
  plate.
- **Seats** are the heights (the catalogue's height bounds) at which every up and down contact is
  within some fitting element's range; side contacts move up or down their face into range.

Everything here is in mm and plate coordinates (a hole at the origin, x and y along the grid,
z = 0 on the plate's top face, +z up); the layout comes in the set-up frame scaled to mm (+z up,
the origin under the centre of mass on the plane of the part's lowest point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from .catalog import Catalog
from .realise import _check_contacts, _config, _direction_ok, _setting, _table, direction_reason, good_lifts

__all__ = ["Placement", "Snap", "place_on_grid", "snap_contacts", "snap_points"]

#: offsets tried along each grid axis within one pitch (the placement's resolution: pitch / steps)
STEPS = 10
#: seats tried per yaw: the lowest heights at which the up and down contacts fit
_SEATS = 4
#: raster cells along a face's longer side (where a snapped contact may go on it)
_RASTER_CELLS = 64
#: yaws closer than this (degrees) are one yaw
_SAME_YAW_DEG = 1e-3
#: heights tried for a contact under a tilting element (a contact moving up its face changes its
#: reach, and with it the pivot's height: no closed form), then bisection steps towards the
#: contact's own height from the nearest that works
_PIVOT_SAMPLES, _PIVOT_BISECT = 17, 16

_ORDER = {"side": 0, "up": 1, "down": 2}


@dataclass(frozen=True)
class Placement:
    """A layout placed on the grid, its contacts snapped to where elements realise them.

    Attributes
    ----------
    transform : (4, 4) float
        The set-up frame (mm) -> plate coordinates: a turn of ``yaw_deg`` about +z, then a move by
        ``(x, y, seat)``.
    yaw_deg, seat : float
        The turn about the vertical, degrees, and the lift of the part off z = 0, mm.
    points, normals : (m, 3) float
        The snapped contacts and their unit inward normals, plate coordinates.
    moved : (m,) float
        How far each contact moved, mm.
    element : (m,) object
        The element each snapped position is for.
    """

    transform: np.ndarray
    yaw_deg: float
    seat: float
    points: np.ndarray
    normals: np.ndarray
    moved: np.ndarray
    element: np.ndarray

    @property
    def cost(self) -> float:
        """The total distance the contacts moved, mm."""
        return float(self.moved.sum())


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def snap_points(points: np.ndarray, normals: np.ndarray, roles: np.ndarray, catalog: Catalog, config=None, *,
                limits: np.ndarray | None = None, outside: np.ndarray | None = None, shapes: list | None = None,
                insets: np.ndarray | None = None):
    """Snap P copies of one layout (moved, not turned) to the grid, all at once.

    Why one long function: the contacts are snapped one after another on state that all of them
    share (the holes taken and the tips placed, per position); every element that fits a contact is
    tried at once, (E, P, H) arrays (:func:`_positions`), and each kind of element's geometry is its
    own function (:func:`_side_positions`, :func:`_ring_positions`); a tip that would meet an earlier
    contact's is checked only where it would be chosen (:func:`_nearest_apart`).

    Parameters
    ----------
    points : (P, m, 3) float
        The layout's contacts in P positions, plate coordinates, mm.
    normals : (m, 3) float
        Their unit inward normals (the same in every position).
    roles : (m,) str
    catalog : Catalog
    config : HardwareConfig, optional
    limits : (P, m, 2, 2) float, optional
        Where each contact may go: ``limits[..., 0, :]`` the lower and ``limits[..., 1, :]`` the
        upper bounds of its two coordinates of movement (a side contact: along its face's
        horizontal tangent, ``(-n_y, n_x) / |n_xy|``, and z; an up or down contact: x and y),
        for example its face's extent less an inset. A position outside them is not taken.
    shapes : list of (lower (P, 2), cell, (nx, ny) bool) or None, optional
        Per contact, its face as a raster in those two coordinates (:func:`_face_raster`, the
        lower corner in each position): a position off the face's cells is not taken.
    outside : (P, H) float, optional
        How far each hole's centre lies outside the part's outline in each position, mm
        (negative inside): a side or down element's post, which rises past the part's underside,
        must stand clear of the part by its radius and ``element_clearance`` (up elements stand
        under the part).
    insets : (m,) float, optional
        How far ``limits`` already lie inside each contact's face, mm: an element whose tip's half
        radius is larger keeps its tip that much further in (so a face narrower than one element's
        pad still takes an element with a smaller one).

    Returns
    -------
    targets : (P, m, 3) float
        The snapped contacts (the given ones where none is realisable).
    moved : (P, m) float
        How far each moved, mm (inf where no element in a free hole realises it).
    element : (P, m) int
        Index of the element in ``catalog.elements`` (-1 where none).
    hole : (P, m) int
        Index of its hole in ``catalog.plate.holes()`` (-1 where none).

    A side contact slides along its face's horizontal tangent until a hole behind it is within
    reach and its push direction (from the hole's centre to the contact) within
    ``angle_tol_deg`` of the normal (onto the hole's axis for a flat tip), and up or down into the
    element's height range; an up or down contact moves horizontally onto the ring of the
    element's reach around a hole, its height in the element's range; a pin's contact (a hole's
    wall) stays where it is, taken where no other element reaches it and some hole lies within
    its holder's reach (:func:`_pin_positions`). Contacts are snapped side ones first, each to a
    hole no earlier contact took.
    """
    cfg = _config(config)
    points = np.asarray(points, dtype=np.float64)
    P, m, _ = points.shape
    _, normals, roles = _check_contacts(points[0], normals, roles)
    table = _table(catalog)
    usable = _usable(normals, roles, table, cfg)
    setting = _setting(normals, table)
    _, all_xy = catalog.plate.holes()
    # only the holes some element could reach from some contact in some position
    reach_max = float(table["r"][:, 1].max()) if len(table["r"]) else 0.0
    lo, hi = points[..., :2].reshape(-1, 2).min(axis=0), points[..., :2].reshape(-1, 2).max(axis=0)
    near = np.flatnonzero(np.all((all_xy >= lo - reach_max - 1.0) & (all_xy <= hi + reach_max + 1.0), axis=1))
    hole_xy = all_xy[near]
    if outside is not None:
        outside = outside[:, near]
    tol = cfg.position_tol
    targets = points.copy()
    moved = np.full((P, m), np.inf)
    element = np.full((P, m), -1, dtype=np.int64)
    hole = np.full((P, m), -1, dtype=np.int64)
    taken = np.zeros((P, len(hole_xy)), dtype=bool)
    rows = np.arange(P)
    # a ball may push off the normal within the angle, a swivel pad within its turn
    tan_tol = np.tan(np.radians(np.where(table["sphere"], cfg.angle_tol_deg, table["swivel"])))
    # the tips of two elements must not meet: each tip a ball of its radius on its contact's normal
    tip = np.array([e.tip_radius for e in catalog.elements])
    centres = np.zeros((P, m, 3))
    radii = np.zeros((P, m))
    placed: list[int] = []
    kinds = [min((_ORDER[d] for d in table["direction"][usable[i]]), default=3) for i in range(m)]
    side = _side(normals, table, cfg)
    # where each contact could go does not depend on the others: all at once, then the contacts in turn
    positions = _positions(points, hole_xy, normals, table, usable, setting, tan_tol, tol, limits, tip, insets)
    for i in sorted(range(m), key=lambda k: (kinds[k], k)):
        es, cost, xyz = positions[i]
        best_hole = np.full(P, -1, dtype=np.int64)
        if len(es):
            cost[:, taken] = np.inf
            if shapes is not None and shapes[i] is not None:
                lo_i, cell, cells = shapes[i]
                c = np.stack([xyz[..., :2] @ _tangent(normals[i]), xyz[..., 2]], axis=-1) if side[i] else xyz[..., :2]
                cost[~_on_face(c, lo_i, cell, cells)] = np.inf
            if outside is not None:
                # a side or down element's post rises past the part's underside
                post = ((table["direction"][es] != "up") & ~table["pin"][es])[:, None, None]
                cost[post & (outside[None] < (table["radius"][es] + cfg.element_clearance)[:, None, None])] = np.inf
            # each element's nearest hole, then the first element of least cost (the catalogue's order breaks ties)
            k, c = _nearest_apart(cost, xyz, tip[es][:, None] * normals[i], tip[es], centres, radii, placed,
                                  cfg.element_clearance)                            # (E, P)
            pin = table["pin"][es]
            if pin.any():       # a pin (es lists them last) only where nothing else reaches
                c[np.ix_(pin, np.isfinite(c[~pin]).any(axis=0))] = np.inf
            best = np.argmin(np.where(np.isnan(c), np.inf, c), axis=0)              # (P,)
            c, k, e_best = c[best, rows], k[best, rows], es[best]
            ok = c < np.inf
            moved[ok, i] = c[ok]
            targets[ok, i] = xyz[best, rows, k][ok]
            element[ok, i] = e_best[ok]
            best_hole[ok] = k[ok]
            centres[ok, i] = targets[ok, i] - tip[e_best[ok]][:, None] * normals[i]
            radii[ok, i] = tip[e_best[ok]]
        ok = best_hole >= 0
        taken[rows[ok], best_hole[ok]] = True
        hole[:, i] = np.where(best_hole >= 0, near[np.maximum(best_hole, 0)], -1)
        placed.append(i)
    return targets, moved, element, hole


def _positions(points: np.ndarray, hole_xy: np.ndarray, normals: np.ndarray, table, usable: np.ndarray,
               setting: np.ndarray, tan_tol: np.ndarray, tol: float, limits: np.ndarray | None, tip: np.ndarray,
               insets: np.ndarray | None) -> list[tuple]:
    """Each contact's nearest positions in P positions for every element that fits it, one per hole:
    per contact (the elements ``es`` (E,), cost (E, P, H) in mm, inf where none; the positions
    (E, P, H, 3)), in the order of ``es``.

    Per contact, its up and down elements together (:func:`_ring_positions`), its side elements
    that do not tilt together (:func:`_side_positions`), its pins (last: :func:`_pin_positions`)
    together; the tilting ones of every contact at their
    settings (``setting`` (m, E) degrees, :func:`_setting`) together (:func:`_tilted_positions`).
    ``tan_tol`` (E,): the tan of each element's slack off the normal. With ``insets`` (m,) (see
    :func:`snap_points`) an element whose tip's half radius ``tip`` (E,) exceeds its contact's
    inset has the contact's ``limits`` that much further in, (E, P, 2, 2) per element.
    """
    out, tilted = [], []
    for i in range(len(normals)):
        # a pin last, and only where nothing else reaches (the realisation prefers a stop)
        es = np.array(sorted(np.flatnonzero(usable[i]), key=lambda e: table["pin"][e]), dtype=np.int64)
        p, lim = points[:, i], None if limits is None else limits[:, i]
        if lim is not None and insets is not None:
            grow = 0.5 * tip[es] > insets[i]
            lim = np.where(grow[:, None, None, None], lim[None] + ((0.5 * tip[es] - insets[i])[:, None, None]
                                                                   * np.array([[1.0], [-1.0]]))[:, None], lim[None])
        rel = p[:, None, :2] - hole_xy[None]               # (P, H, 2) from each hole to the contact
        cost = np.empty((len(es), len(p), len(hole_xy)))
        xyz = np.empty((*cost.shape, 3))
        pin = table["pin"][es]
        side = (table["direction"][es] == "side") & ~pin
        flat = side & (setting[i, es] == 0)
        ring = ~side & ~pin
        if ring.any():
            cost[ring], xyz[ring] = _ring_positions(p, hole_xy, table, es[ring], tol, _elements_limits(lim, ring))
        if pin.any():
            cost[pin], xyz[pin] = _pin_positions(p, hole_xy, table, es[pin], tol)
        if flat.any():
            cost[flat], xyz[flat] = _side_positions(p, rel, normals[i], table, es[flat], tan_tol[es[flat]], tol,
                                                    _elements_limits(lim, flat))
        for g in np.flatnonzero(side & ~flat):
            e = es[g]
            tilted.append((cost, xyz, g, p, rel, normals[i], e, _tilted_slack(normals[i], setting[i, e], tan_tol[e]),
                           float(setting[i, e]), _elements_limits(lim, g)))
        out.append((es, cost, xyz))
    if tilted:
        for (cost, xyz, g, *_), (c, x) in zip(tilted, _tilted_positions([t[3:] for t in tilted], table, tol),
                                              strict=True):
            cost[g], xyz[g] = c, x
    return out


def _elements_limits(lim: np.ndarray | None, which):
    """A contact's limits for some of its elements: shared (P, 2, 2) as they are, per element
    (E, P, 2, 2) those of ``which`` (a mask or an index)."""
    return lim if lim is None or lim.ndim == 3 else lim[which]


def _usable(normals: np.ndarray, roles: np.ndarray, table, cfg) -> np.ndarray:
    """(m, E) the elements whose role and direction fit each contact; a tilting side element only
    where no element that does not tilt fits (the realisation prefers fewer parts: a fixed stop
    wins where it fits, and the snap keeps to it)."""
    usable = (roles[:, None] == table["role"][None, :]) & _direction_ok(normals, table, cfg)
    tilting = np.any(table["tilt"] != 0.0, axis=1)
    return usable & ~(tilting[None, :] & (usable & ~tilting[None, :]).any(axis=1, keepdims=True))


def _tilted_slack(normal: np.ndarray, setting: float, tan_tol: float) -> float:
    """tan of the largest horizontal angle between a tilting element's push (at ``setting`` degrees
    above horizontal) and the normal's horizontal direction that keeps the push within
    ``arctan(tan_tol)`` of the normal; -1 where no angle does (a flat pad set off the normal)."""
    t, elevation = np.radians(setting), np.arcsin(np.clip(normal[2], -1.0, 1.0))
    c = (np.cos(np.arctan(tan_tol)) - np.sin(t) * np.sin(elevation)) / (np.cos(t) * np.cos(elevation))
    if c > 1 + 1e-9:
        return -1.0
    c = float(np.clip(c, 1e-6, 1.0))
    return float(np.sqrt(1 - c * c) / c)


def _lateral(d: np.ndarray, lateral: np.ndarray, slack_tan, rmin, rmax, tol: float, w0: np.ndarray,
             w1: np.ndarray) -> np.ndarray:
    """The side contact's new offset from each hole's axis nearest to ``lateral`` (NaN where none):
    within the push's slack ``d tan``, the reach range and the face's extent [w0, w1]. Elementwise:
    the arguments broadcast (for example (E, P, H) against (E, 1, 1) per element figures)."""
    slack = np.maximum(d, 0.0) * slack_tan
    with np.errstate(invalid="ignore"):
        hi = np.minimum(slack, np.sqrt((rmax + tol) ** 2 - d**2))
    hi = np.where(np.isnan(hi), -np.inf, hi)
    lo = np.sqrt(np.maximum((rmin - tol) ** 2 - d**2, 0.0))
    best_l = np.full_like(d, np.nan)
    for a_, b_ in ((lo, hi), (-hi, -lo)):
        a2, b2 = np.maximum(a_, w0), np.minimum(b_, w1)
        ok = (d > 0) & (a2 <= b2)
        cand = np.clip(lateral, a2, np.where(ok, b2, a2))
        take = ok & (np.isnan(best_l) | (np.abs(cand - lateral) < np.abs(best_l - lateral)))
        best_l = np.where(take, cand, best_l)
    return best_l


def _side_frame(p: np.ndarray, rel: np.ndarray, normal: np.ndarray, h: np.ndarray, lim: np.ndarray | None,
                tilted: bool = False):
    """A side contact's coordinates of movement in P positions in front of each hole: (u, t, slope,
    depth d0 (P, H), lateral offset (P, H), z0 (P, 1), the height range (E, P, 1) twice (that of the
    heights ``h`` (E, 2) and the face; the face's only when ``tilted``), the tangent range w0, w1
    (P, H)); see :func:`_side_positions`."""
    u = normal[:2] / np.linalg.norm(normal[:2])
    t = np.array([-u[1], u[0]])
    slope = -normal[2] / np.linalg.norm(normal[:2])
    d0 = rel @ u                               # (P, H) depth of the contact in front of the hole
    lateral = rel @ t                          # (P, H) its offset from the hole's axis
    z0 = p[:, 2][:, None]
    shape = (len(h), len(p))
    zlo = np.broadcast_to(-np.inf if tilted else h[:, :1], shape)
    zhi = np.broadcast_to(np.inf if tilted else h[:, 1:], shape)
    w0, w1 = np.full_like(d0, -np.inf), np.full_like(d0, np.inf)
    if lim is not None:
        shift_t = lateral - (p[:, :2] @ t)[:, None]      # l - (tangent coordinate)
        w0, w1 = lim[..., 0, 0][..., None] + shift_t, lim[..., 1, 0][..., None] + shift_t
        zlo, zhi = np.maximum(zlo, lim[..., 0, 1]), np.minimum(zhi, lim[..., 1, 1])
    return u, t, slope, d0, lateral, z0, zlo[..., None], zhi[..., None], w0, w1


def _side_moves(p: np.ndarray, u: np.ndarray, t: np.ndarray, slope, lateral: np.ndarray, z0: np.ndarray,
                z: np.ndarray, best_l: np.ndarray, feasible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cost (..., P, H) mm, inf where not ``feasible``; positions (..., P, H, 3)) of a side contact
    moved to height z and lateral offset ``best_l`` (:func:`_side_frame`'s coordinates)."""
    s = np.where(feasible, best_l - lateral, 0.0)
    dz = z - z0
    cost = np.where(feasible, np.hypot(s, dz * np.sqrt(1.0 + slope * slope)), np.inf)
    xy = p[:, None, :2] + s[..., None] * t + (slope * dz)[..., None] * u
    return cost, np.concatenate([xy, z[..., None]], axis=-1)


def _side_positions(p: np.ndarray, rel: np.ndarray, normal: np.ndarray, table, es: np.ndarray, tan_tol: np.ndarray,
                    tol: float, lim: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Side elements' nearest positions for one contact in P positions, one per hole: (cost (E, P, H)
    in mm, inf where none; the positions (E, P, H, 3)) for the elements ``es`` (E,) that do not
    tilt, each with its push's slack ``tan_tol`` (E,).

    The contact slides along its face's horizontal tangent by s and up or down its face (staying
    on the face's plane: a rise dz moves it ``-dz n_z / |n_xy|`` along the normal's horizontal
    direction, which changes its depth d in front of the hole) into the height range. A ball may
    push off the normal within the angle, a flat pad must face the face squarely; the reach
    sqrt(d^2 + l^2) must be in range, so the new offset l from the hole's axis lies in [lo, hi] or
    [-hi, -lo], and (with ``lim``) within the face's extent along the tangent, [w0, w1]. A tilting
    element: :func:`_tilted_positions`.
    """
    r = table["r"][es]                                                     # (E, 2)
    u, t, slope, d0, lateral, z0, zlo, zhi, w0, w1 = _side_frame(p, rel, normal, table["h"][es], lim)
    z = np.broadcast_to(np.clip(z0, zlo, np.maximum(zlo, zhi)), (len(es), *d0.shape))
    d = d0 + slope * (z - z0)
    best_l = _lateral(d, lateral, tan_tol[:, None, None], r[:, 0, None, None], r[:, 1, None, None], tol, w0, w1)
    return _side_moves(p, u, t, slope, lateral, z0, z, best_l, np.isfinite(best_l) & (zlo <= zhi))


def _tilted_positions(pairs: list[tuple], table, tol: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Tilting side elements' nearest positions, one contact and element per pair (p (P, 3), rel
    (P, H, 2), its normal, the element, its slack's tan, its setting in degrees above horizontal, the
    contact's limits or None): per pair (cost (P, H) mm, inf where none; positions (P, H, 3)).

    As :func:`_side_positions`, but the element's pivot ``reach tan(setting)`` below the contact,
    not the contact, must lie in the height range (:func:`_tilted_heights`, every pair's holes at once).
    """
    frames, columns = [], []
    for p, rel, normal, e, tan_tol, setting, lim in pairs:
        frame = _side_frame(p, rel, normal, table["h"][[e]], lim, tilted=True)
        u, t, slope, d0, lateral, z0, zlo, zhi, w0, w1 = frame
        frames.append((p, u, t, slope, lateral, z0, d0.shape))
        (hmin, hmax), (rmin, rmax) = table["h"][e], table["r"][e]
        per_hole = [np.broadcast_to(a, d0.shape).ravel() for a in (d0, lateral, z0, zlo[0], zhi[0], w0, w1)]
        rise = float(np.tan(np.radians(setting)))
        columns.append(per_hole + [np.full(d0.size, v) for v in (slope, rise, hmin, hmax, rmin, rmax, tan_tol)])
    z, best_l, feasible = _tilted_heights(*(np.concatenate(c) for c in zip(*columns, strict=True)), tol)
    out, start = [], 0
    for p, u, t, slope, lateral, z0, shape in frames:
        n = int(np.prod(shape))
        piece = (a[start:start + n].reshape(shape) for a in (z, best_l, feasible))
        out.append(_side_moves(p, u, t, slope, lateral, z0, *piece))
        start += n
    return out


def _tilted_heights(d0, lateral, z0, zlo, zhi, w0, w1, slope, rise, hmin, hmax, rmin, rmax, tan_tol, tol: float):
    """Tilting side elements' contact heights for :func:`_tilted_positions`: (z, offset l,
    feasible), each (N,) like every argument (a contact in front of a hole, and its element's
    figures: ``rise`` the tan of its setting). The pivot ``z - reach rise`` must lie in the height
    range while the reach changes with z (the contact moves up its face): no closed form, so the
    heights the contact can have at all (the pivot range plus ``reach rise``) are sampled, and the
    nearest sample that works is bisected towards the contact's own height. Only the holes from
    which some of those heights is within reach are tried."""
    top = np.minimum(zhi, hmax + np.maximum(rmin * rise, rmax * rise))
    bottom = np.maximum(zlo, hmin + np.minimum(rmin * rise, rmax * rise))
    target = np.clip(z0, bottom, np.maximum(bottom, top))
    z, best_l, feasible = target.copy(), np.full(len(d0), np.nan), np.zeros(len(d0), dtype=bool)
    near = (top >= bottom) & (np.hypot(d0, lateral) <= rmax + tol + np.abs(slope) * (top - bottom))
    if not near.any():
        return z, best_l, feasible
    idx = np.flatnonzero(near)
    D0, L, Z0, ZLO, ZHI, W0, W1 = d0[idx], lateral[idx], z0[idx], zlo[idx], zhi[idx], w0[idx], w1[idx]
    S, RISE, HMIN, HMAX, RMIN, RMAX, TAN = slope[idx], rise[idx], hmin[idx], hmax[idx], rmin[idx], rmax[idx], tan_tol[idx]
    B, T, goal = bottom[idx], top[idx], target[idx]

    def at(zz, sel=slice(None)):
        """(feasible, offset l) of the contacts ``sel`` moved up their faces to heights zz."""
        d = D0[sel] + S[sel] * (zz - Z0[sel])
        lz = _lateral(d, L[sel], TAN[sel], RMIN[sel], RMAX[sel], tol, W0[sel], W1[sel])
        pivot = zz - np.hypot(d, lz) * RISE[sel]
        # the pivot inside its range itself: the realisation's tolerance is left for the projection
        return (np.isfinite(lz) & (zz >= ZLO[sel] - 1e-9) & (zz <= ZHI[sel] + 1e-9) & (pivot >= HMIN[sel])
                & (pivot <= HMAX[sel])), lz

    ok, _ = at(goal)
    found = np.where(ok, goal, np.nan)
    if not ok.all():
        # only where the contact's own height does not work: the samples, then the bisection where one does
        off = np.flatnonzero(~ok)
        zk = B[off] + np.linspace(0.0, 1.0, _PIVOT_SAMPLES)[:, None] * (T[off] - B[off])     # (K, n) all at once
        ok_k, _ = at(zk, off)
        k = np.argmin(np.where(ok_k, np.abs(zk - Z0[off]), np.inf), axis=0)
        cols = np.arange(len(off))
        found[off] = np.where(ok_k[k, cols], zk[k, cols], np.nan)
        bisect = off[np.isfinite(found[off])]
        good, bad = found[bisect], goal[bisect]
        for _ in range(_PIVOT_BISECT):
            mid = 0.5 * (good + bad)
            ok, _ = at(mid, bisect)
            good, bad = np.where(ok, mid, good), np.where(ok, bad, mid)
        found[bisect] = good
    zz = np.where(np.isfinite(found), found, goal)
    ok, lz = at(zz)
    z[idx], best_l[idx], feasible[idx] = zz, lz, ok & np.isfinite(found)
    return z, best_l, feasible


def _ring_positions(p: np.ndarray, hole_xy: np.ndarray, table, es: np.ndarray, tol: float,
                    lim: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Up or down elements' nearest positions for one contact in P positions, one per hole:
    (cost (E, P, H) in mm, inf where none; the positions (E, P, H, 3)) for the elements ``es`` (E,).

    The contact moves into its face's extent first (a contact at the edge moves in), then
    horizontally onto the ring of the element's reach around the hole; its height must be in the
    element's range.
    """
    h, r = table["h"][es], table["r"][es]                                  # (E, 2)
    start = p[:, :2] if lim is None else np.clip(p[:, :2], lim[..., 0, :], lim[..., 1, :])
    rel_in = start[..., None, :] - hole_xy
    d = np.hypot(rel_in[..., 0], rel_in[..., 1])     # (P, H), or (E, P, H) with limits per element
    r_star = np.clip(d, r[:, 0, None, None], r[:, 1, None, None])          # (E, P, H)
    safe = np.where(d > 0, d, 1.0)
    direction = np.where((d > 0)[..., None], rel_in / safe[..., None], np.array([1.0, 0.0]))
    xy = hole_xy[None] + r_star[..., None] * direction        # (E, P, H, 2)
    cost = np.linalg.norm(xy - p[:, None, :2], axis=-1)
    cost[(p[:, 2] < h[:, :1] - tol) | (p[:, 2] > h[:, 1:] + tol)] = np.inf
    if lim is not None:
        cost[np.any((xy < lim[..., None, 0, :] - tol) | (xy > lim[..., None, 1, :] + tol), axis=-1)] = np.inf
    xyz = np.concatenate([xy, np.broadcast_to(p[:, None, 2:], (*xy.shape[:-1], 1))], axis=-1)
    return cost, xyz


def _pin_positions(p: np.ndarray, hole_xy: np.ndarray, table, es: np.ndarray,
                   tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Pins' positions for one contact in P positions, one per hole: (cost (E, P, H), 0 where the
    contact, where it is, lies within the holder's reach of the hole and the pin's height range,
    inf elsewhere; the positions (E, P, H, 3), the contact's own) for the pins ``es`` (E,). A pin
    touches a hole's wall, which it cannot slide along as a stop slides along a flat; its holder
    turns to any hole in reach."""
    h, r = table["h"][es], table["r"][es]                                  # (E, 2)
    d = np.linalg.norm(p[:, None, :2] - hole_xy[None], axis=2)            # (P, H)
    ok = ((d >= r[:, :1, None] - tol) & (d <= r[:, 1:, None] + tol)
          & ((p[:, 2] >= h[:, :1] - tol) & (p[:, 2] <= h[:, 1:] + tol))[..., None])
    return np.where(ok, 0.0, np.inf), np.broadcast_to(p[:, None, :], (len(es), *d.shape, 3))


def _nearest_apart(cost: np.ndarray, xyz: np.ndarray, offset: np.ndarray, radius: np.ndarray, centres: np.ndarray,
                   radii: np.ndarray, placed: list[int], clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """Each element's least-cost hole in each position among those whose tip, a ball of the
    element's ``radius`` (E,) centred ``offset`` (E, 3) below the position ``xyz`` (E, P, H, 3),
    keeps ``clearance`` from the tip of every contact snapped before (``placed``; their tips'
    ``centres`` (P, m, 3) and ``radii`` (P, m)): (hole (E, P), its cost (E, P), inf where none).

    Only the holes that would be chosen are checked: one that fails is refused (its ``cost`` set to
    inf) and the next is taken, until each choice passes, which is the least cost over the holes that
    pass (the first of equal ones) without checking every hole.
    """
    k = np.argmin(cost, axis=2)
    c = np.take_along_axis(cost, k[..., None], axis=2)[..., 0]
    if not placed:
        return k, c
    ee, rows = np.nonzero(np.isfinite(c))
    while len(ee):
        kk = k[ee, rows]
        here = xyz[ee, rows, kk] - offset[ee]                             # (n, 3)
        r = radius[ee]
        near = np.zeros(len(ee), dtype=bool)
        for j in placed:
            gap = r + radii[rows, j] + clearance
            delta = here - centres[rows, j]
            near |= np.einsum("ij,ij->i", delta, delta) < gap * gap
        ee, rows = ee[near], rows[near]
        cost[ee, rows, kk[near]] = np.inf
        k[ee, rows] = np.argmin(cost[ee, rows], axis=1)
        c[ee, rows] = cost[ee, rows, k[ee, rows]]
        keep = np.isfinite(c[ee, rows])
        ee, rows = ee[keep], rows[keep]
    return k, c


@dataclass(frozen=True)
class Snap:
    """Contacts moved to the nearest position an element can realise (plate coordinates, mm).

    Attributes
    ----------
    points : (m, 3) float
        The snapped contacts (the given point where none is realisable).
    moved : (m,) float
        How far each contact moved, mm (inf where none is realisable).
    element : (m,) object
        The element the snapped position is for ("" where none).
    hole_index : (m, 2) int
        Its hole (-1 where none).
    """

    points: np.ndarray
    moved: np.ndarray
    element: np.ndarray
    hole_index: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return np.isfinite(self.moved)


def snap_contacts(points: np.ndarray, normals: np.ndarray, roles, catalog: Catalog, config=None) -> Snap:
    """Move each contact of one layout, where it is, to the nearest position an element realises.

    :func:`snap_points` for one position of the layout (see there for how contacts move; a
    search projects a snapped contact back onto a curved face). Preloads are not considered.

    Parameters
    ----------
    points : (m, 3) float
        Contacts, plate coordinates, mm.
    normals : (m, 3) float
        Unit inward normals.
    roles : (m,) str
    catalog : Catalog
    config : HardwareConfig, optional

    Returns
    -------
    Snap
    """
    points, normals, roles = _check_contacts(points, normals, roles)
    targets, moved, element, hole = snap_points(points[None], normals, roles, catalog, config)
    index, _ = catalog.plate.holes()
    ids = np.array([catalog.elements[e].id if e >= 0 else "" for e in element[0]], dtype=object)
    hole_index = np.where((hole[0] >= 0)[:, None], index[np.maximum(hole[0], 0)], -1)
    out = Snap(points=targets[0], moved=moved[0], element=ids, hole_index=hole_index)
    for arr in (out.points, out.moved, out.element, out.hole_index):
        arr.flags.writeable = False
    return out


def _yaws(normals: np.ndarray) -> list[float]:
    """Turns (radians) that put a side contact's push direction on a grid axis, and no turn."""
    yaws = [0.0]
    for n in normals:
        if np.hypot(n[0], n[1]) < 0.5:
            continue
        phi = float(np.arctan2(n[1], n[0]))
        yaws += [k * np.pi / 2 - phi for k in range(4)]
    out: list[float] = []
    for y in yaws:
        y = float(np.mod(y + np.pi, 2 * np.pi) - np.pi)
        if not any(abs(np.mod(y - o + np.pi, 2 * np.pi) - np.pi) < np.radians(_SAME_YAW_DEG) for o in out):
            out.append(y)
    return out


def _seats(points: np.ndarray, usable: np.ndarray, table, tol: float) -> np.ndarray:
    """The lowest lifts (mm, >= 0) at which every up and down contact is in a fitting element's
    range (``usable`` (m, E): role and direction match); side contacts move into range."""
    vertical = table["direction"] != "side"
    fixed = np.flatnonzero((usable & vertical[None]).any(axis=1) & ~(usable & ~vertical[None]).any(axis=1))
    return good_lifts(points[fixed, 2], usable[fixed] & vertical[None], table, tol)[:_SEATS]


def _outside(outline: np.ndarray, offsets: np.ndarray, hole_xy: np.ndarray) -> np.ndarray | None:
    """(P, H) how far each hole lies outside the part's convex outline (n, 2) moved by each offset
    (P, 2), mm: the largest of its distances past the outline's edges (exact inside and beside an
    edge, less than the distance near a corner: on the safe side)."""
    try:
        hull = ConvexHull(outline)
    except QhullError:                   # a flat outline (a part seen edge on) covers no hole
        return None
    eq = hull.equations                                          # (E, 3): unit n . x + c <= 0 inside
    rel = hole_xy[None, :, :] - offsets[:, None, :]              # (P, H, 2)
    return np.max(rel @ eq[:, :2].T + eq[:, 2], axis=2)


def _side(normals: np.ndarray, table, cfg) -> np.ndarray:
    """(m,) which contacts move as side contacts (along their face's horizontal tangent and up or
    down the face): a normal within the tolerance of some side element's push (near-horizontal, or
    within a tilting element's range)."""
    sides = table["direction"] == "side"
    if not sides.any():
        return np.abs(normals[:, 2]) <= np.sin(np.radians(cfg.angle_tol_deg))
    return _direction_ok(normals, table, cfg)[:, sides].any(axis=1)


def _tangent(n: np.ndarray) -> np.ndarray:
    u = n[:2] / np.linalg.norm(n[:2])
    return np.array([-u[1], u[0]])


def _limits(regions, R: np.ndarray, normals: np.ndarray, side: np.ndarray, insets: np.ndarray, edge: float):
    """Where each contact may go along its two coordinates of movement (turned by R, before any
    move): (m, 2, 2) its face's extent less its inset (m,), and per contact the face's raster
    (:func:`_face_raster`, ``edge`` in from the face's edges: the projection back onto the face
    refuses points nearer) where the region is given as triangles, else None. ``side`` (m,):
    :func:`_side`."""
    out = np.empty((len(normals), 2, 2))
    rasters: list = []
    done: dict[tuple, tuple] = {}          # contacts on one flat face share its raster
    for i, verts in enumerate(regions):
        v = np.asarray(verts, dtype=float) @ R.T
        c = np.stack([v[..., :2] @ _tangent(normals[i]), v[..., 2]], axis=-1) if side[i] else v[..., :2]
        flat = c.reshape(-1, 2)
        out[i, 0], out[i, 1] = flat.min(axis=0) + insets[i], flat.max(axis=0) - insets[i]
        if v.ndim == 3:
            key = (c.shape, c.tobytes())
            if key not in done:
                done[key] = _face_raster(c, edge)
        rasters.append(done[key] if v.ndim == 3 else None)
    return out, rasters


def _face_raster(tris: np.ndarray, inset: float) -> tuple[np.ndarray, float, np.ndarray]:
    """A face as a raster in its 2-D coordinates of movement: (lower corner (2,), cell size, (nx, ny)
    bool cells whose centre lies on the face at least ``inset`` from its edge). An L-shaped face,
    or one with a hole, keeps a snapped contact off the notch or the hole (to within a cell)."""
    lo, hi = tris.reshape(-1, 2).min(axis=0), tris.reshape(-1, 2).max(axis=0)
    h = max(float((hi - lo).max()) / _RASTER_CELLS, 1e-9)
    n = np.maximum(np.ceil((hi - lo) / h).astype(int), 1)
    cx, cy = lo[0] + (np.arange(n[0]) + 0.5) * h, lo[1] + (np.arange(n[1]) + 0.5) * h
    covered = np.zeros(n[0] * n[1], dtype=bool)
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    keep = np.abs(det) > 1e-12 * h * h
    a, b, c, det = a[keep], b[keep], c[keep], det[keep]
    # each triangle against the cells of its bounding box only (a cell more on each side), as
    # (triangle, cell) pairs: a finely meshed face has many triangles, each over a few cells
    t_lo = np.minimum(np.minimum(a, b), c)
    t_hi = np.maximum(np.maximum(a, b), c)
    i0 = np.clip(np.floor((t_lo - lo) / h - 0.5).astype(np.int64) - 1, 0, n - 1)
    i1 = np.clip(np.ceil((t_hi - lo) / h - 0.5).astype(np.int64) + 1, 0, n - 1)
    span = i1 - i0 + 1                                      # (t, 2) cells along x and y
    count = span[:, 0] * span[:, 1]
    tri = np.repeat(np.arange(len(a)), count)
    k = np.arange(len(tri)) - np.repeat(np.cumsum(count) - count, count)
    ix = i0[tri, 0] + k // span[tri, 1]
    iy = i0[tri, 1] + k % span[tri, 1]
    rx = cx[ix] - a[tri, 0]
    ry = cy[iy] - a[tri, 1]
    u = ((c[tri, 1] - a[tri, 1]) * rx - (c[tri, 0] - a[tri, 0]) * ry) / det[tri]
    w = ((b[tri, 0] - a[tri, 0]) * ry - (b[tri, 1] - a[tri, 1]) * rx) / det[tri]
    inside = (u >= -1e-9) & (w >= -1e-9) & (u + w <= 1 + 1e-9)
    covered[ix[inside] * n[1] + iy[inside]] = True
    cells = covered.reshape(n[0], n[1])
    k = int(np.floor(inset / h))
    if k > 0:
        offsets = np.arange(-k, k + 1)
        disk = np.hypot(*np.meshgrid(offsets, offsets, indexing="ij")) <= inset / h
        cells = ndimage.binary_erosion(cells, structure=disk, border_value=0)
    return lo, h, cells


def _on_face(coords: np.ndarray, lo: np.ndarray, h: float, cells: np.ndarray) -> np.ndarray:
    """(..., P, H) whether positions ``coords`` (..., P, H, 2) fall in a raster's face cells (``lo``
    (P, 2): its lower corner in each position)."""
    idx = np.floor((coords - lo[:, None, :]) / h).astype(np.int64)
    inside = (idx >= 0).all(axis=-1) & (idx[..., 0] < cells.shape[0]) & (idx[..., 1] < cells.shape[1])
    out = np.zeros(idx.shape[:-1], dtype=bool)
    out[inside] = cells[idx[..., 0][inside], idx[..., 1][inside]]
    return out


def _limit_shift(shift: np.ndarray, normals: np.ndarray, side: np.ndarray) -> np.ndarray:
    """(P, m, 1, 2): how a move by ``shift`` (P, 3) moves each contact's limits (``side``: :func:`_side`)."""
    out = np.empty((len(shift), len(normals), 1, 2))
    for i, n in enumerate(normals):
        out[:, i, 0] = np.column_stack([shift[:, :2] @ _tangent(n), shift[:, 2]]) if side[i] else shift[:, :2]
    return out


def place_on_grid(points: np.ndarray, normals: np.ndarray, roles, catalog: Catalog, config=None, *,
                  footprint: np.ndarray | None = None, regions: list[np.ndarray] | None = None,
                  inset: float = 0.0, steps: int = STEPS, keep: int = 3) -> tuple[list[Placement], str]:
    """The best placements of a layout on the grid: its contacts moved least to where elements realise them.

    Why one long function: the turns, seats and offsets are one enumeration whose candidates are
    pooled, sorted and thinned together, and the reason when none is found needs all three.

    Parameters
    ----------
    points : (m, 3) float
        The contacts in the set-up frame, mm (+z up, z = 0 on the part's lowest point).
    normals : (m, 3) float
        Unit inward normals, set-up frame.
    roles : (m,) str
    catalog : Catalog
    config : HardwareConfig, optional
    footprint : (n, 2) float, optional
        The part's outline in the set-up frame (its convex hull's vertices, x and y, mm): a
        placement must keep it on the plate.
    regions : list of (k, 3) or (k, 3, 3) float, optional
        Each contact's face, set-up frame, mm: as points (its vertices), and a contact moves only
        within the face's extent along the directions it moves in, less its inset; or as
        triangles, and it also stays on the face itself (a raster of the triangles ``inset`` in
        from their edges, :func:`_face_raster`: off an L-shaped face's notch and a face's holes).
        (To within a raster cell: the caller projects the snapped contacts back onto their faces.)
    inset : float
        mm; each contact keeps at least this, and half its element's tip radius, from the extent's edge.
    steps : int
        Offsets tried along each grid axis within one pitch.
    keep : int
        At most this many placements are returned.

    Returns
    -------
    placements : list of Placement
        Least total move first (a pin counting one pitch, so that placements with fewer pins come
        first), then the lower seat; the best of each (yaw, seat); only placements where every
        contact has an element.
    reason : str
        "" when some placement was found, else why none was, in words.
    """
    cfg = _config(config)
    points, normals, roles = _check_contacts(points, normals, roles)
    table = _table(catalog)
    plate = catalog.plate
    usable = _usable(normals, roles, table, cfg)
    side = _side(normals, table, cfg)
    for i in np.flatnonzero(~usable.any(axis=1)):
        return [], direction_reason(i, normals[i], roles[i], table, cfg)
    # a tip stays half its radius inside its face's extent (a pad mostly on the face; a ball beside
    # a wall would touch the wall): the projection onto the face decides the rest. The limits keep
    # the smallest fitting tip's inset and snap_points each larger tip's own: the largest for all
    # would refuse a narrow edge face (a 6 mm plate edge) an element with a small pad
    tips = np.array([e.tip_radius for e in catalog.elements])
    insets = np.maximum(inset, [0.5 * float(tips[usable[i]].min()) for i in range(len(points))])
    seats = np.unique(np.round(_seats(points, usable, table, cfg.position_tol), 9))
    if len(seats) == 0:
        return [], "no seat height puts every up and down contact within an element's height range"
    nx, ny = plate.grid_shape
    centre = np.array([(nx // 2) * plate.pitch, (ny // 2) * plate.pitch])
    grid = (np.arange(steps) / steps) * plate.pitch
    offsets = centre + np.stack(np.meshgrid(grid, grid, indexing="ij"), axis=-1).reshape(-1, 2)   # (P, 2)
    lower, upper = plate.bounds[:, :2]
    _, hole_xy = plate.holes()
    found, fits = [], False
    reached = np.zeros(len(points), dtype=bool)          # contacts some placement snapped
    for yaw in _yaws(normals):
        R = _rz(yaw)
        p_rot, n_rot = points @ R.T, normals @ R.T
        on_plate = np.ones(len(offsets), dtype=bool)
        if footprint is not None and len(footprint):
            f = np.asarray(footprint, dtype=float)[:, :2] @ R[:2, :2].T
            on_plate = np.all(offsets + f.min(axis=0) >= lower, axis=1) & np.all(offsets + f.max(axis=0) <= upper, axis=1)
        if not on_plate.any():
            continue
        fits = True
        outside = None if footprint is None or len(footprint) < 3 else _outside(f, offsets[on_plate], hole_xy)
        base, rasters = (None, None) if regions is None else _limits(regions, R, n_rot, side, insets, inset)
        # every seat's offsets in one snap (the positions are snapped independently of each other)
        n_off = int(on_plate.sum())
        shift = np.column_stack([np.tile(offsets[on_plate], (len(seats), 1)), np.repeat(seats, n_off)])   # (S P, 3)
        moved_pts = p_rot[None] + shift[:, None, :]
        moves = _limit_shift(shift, n_rot, side)
        limits = None if base is None else base[None] + moves
        shapes = None if rasters is None else [
            None if r is None else (r[0][None] + moves[:, i, 0], r[1], r[2]) for i, r in enumerate(rasters)]
        targets, moved, element, _ = snap_points(moved_pts, n_rot, roles, catalog, cfg, limits=limits, shapes=shapes,
                                                 outside=None if outside is None else np.tile(outside, (len(seats), 1)),
                                                 insets=insets)
        reached |= np.isfinite(moved).any(axis=0)
        # a placement that needs a pin where it could do with stops comes after: a pitch per pin
        pins = (element >= 0) & table["pin"][np.maximum(element, 0)]
        total = moved.sum(axis=1) + plate.pitch * pins.sum(axis=1)
        for k in np.flatnonzero(np.isfinite(total)):
            found.append((float(total[k]), float(shift[k, 2]), yaw, offsets[on_plate][k % n_off], targets[k], moved[k],
                          element[k], n_rot))
    found.sort(key=lambda f: (round(f[0], 6), f[1]))
    # the best of each (yaw, seat): neighbouring offsets are near-copies of one placement
    best, seen = [], set()
    for f in found:
        key = (round(f[2], 9), f[1])
        if key not in seen:
            seen.add(key)
            best.append(f)
    out = []
    for _total, seat, yaw, xy, targets, moved, element, n_rot in best[:keep]:
        T = np.eye(4)
        T[:3, :3] = _rz(yaw)
        T[:3, 3] = [xy[0], xy[1], seat]
        ids = np.array([catalog.elements[e].id for e in element], dtype=object)
        out.append(Placement(transform=T, yaw_deg=float(np.degrees(yaw)), seat=seat, points=targets,
                             normals=n_rot, moved=moved, element=ids))
    if out:
        return out, ""
    if not fits:
        size = np.ptp(np.asarray(footprint, dtype=float)[:, :2], axis=0)
        return [], (f"the part ({size[0]:.0f} x {size[1]:.0f} mm) does not fit on the plate "
                    f"({plate.size[0]:.0f} x {plate.size[1]:.0f} mm) in any turn tried")
    never = np.flatnonzero(~reached)
    if len(never) and len(never) < len(points):
        return [], (f"in no placement on the grid does every contact reach an element in a free hole "
                    f"(contact {', '.join(map(str, never))} reaches none in any placement)")
    return [], "in no placement on the grid does every contact reach an element in a free hole"
