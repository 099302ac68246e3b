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

from .catalog import Catalog
from .realise import _check_contacts, _config, _direction_ok, _fmt_n, _table

__all__ = ["Placement", "Snap", "place_on_grid", "snap_contacts", "snap_points"]

#: offsets tried along each grid axis within one pitch (the placement's resolution: pitch / steps)
STEPS = 10
#: seats tried per yaw: the lowest heights at which the up and down contacts fit
_SEATS = 4
#: yaws closer than this (degrees) are one yaw
_SAME_YAW_DEG = 1e-3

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
                limits: np.ndarray | None = None):
    """Snap P copies of one layout (moved, not turned) to the grid, all at once.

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

    A side contact slides along its face's horizontal tangent onto the axis of a hole behind it
    (at a reach in the element's range, pushing along the normal) and up or down into the
    element's height range; an up or down contact moves horizontally onto the ring of the
    element's reach around a hole, its height in the element's range. Contacts are snapped side
    ones first, each to a hole no earlier contact took.
    """
    cfg = _config(config)
    points = np.asarray(points, dtype=np.float64)
    P, m, _ = points.shape
    _, normals, roles = _check_contacts(points[0], normals, roles)
    table = _table(catalog)
    cos_tol, sin_tol = np.cos(np.radians(cfg.angle_tol_deg)), np.sin(np.radians(cfg.angle_tol_deg))
    usable = (roles[:, None] == table["role"][None, :]) & _direction_ok(normals, table, cos_tol, sin_tol)
    _, hole_xy = catalog.plate.holes()
    tol = cfg.position_tol
    targets = points.copy()
    moved = np.full((P, m), np.inf)
    element = np.full((P, m), -1, dtype=np.int64)
    hole = np.full((P, m), -1, dtype=np.int64)
    taken = np.zeros((P, len(hole_xy)), dtype=bool)
    rows = np.arange(P)
    # two contacts closer than two tips (and the clearance) would need one element
    apart = 2 * max(e.tip_radius for e in catalog.elements) + cfg.element_clearance
    placed: list[int] = []
    kinds = [min((_ORDER[d] for d in table["direction"][usable[i]]), default=3) for i in range(m)]
    for i in sorted(range(m), key=lambda k: (kinds[k], k)):
        p = points[:, i]                                   # (P, 3)
        rel = p[:, None, :2] - hole_xy[None]               # (P, H, 2) from each hole to the contact
        best_hole = np.full(P, -1, dtype=np.int64)
        for e in np.flatnonzero(usable[i]):
            (hmin, hmax), (rmin, rmax) = table["h"][e], table["r"][e]
            if table["direction"][e] == "side":
                u = normals[i, :2] / np.linalg.norm(normals[i, :2])
                t = np.array([-u[1], u[0]])
                d = rel @ u                                # (P, H) reach along the push
                s = -(rel @ t)                             # (P, H) slide along the face onto the axis
                z = np.clip(p[:, 2], hmin, hmax)
                cost = np.where((d >= rmin - tol) & (d <= rmax + tol), np.hypot(s, (z - p[:, 2])[:, None]), np.inf)
                cost[taken] = np.inf
                xyz = np.concatenate([p[:, None, :2] + s[..., None] * t, np.broadcast_to(z[:, None, None], (*s.shape, 1))],
                                     axis=2)                                  # (P, H, 3)
                if limits is not None:
                    along = (p[:, :2] @ t)[:, None] + s             # (P, H) the tangent coordinate
                    lim = limits[:, i]
                    cost[(along < lim[:, None, 0, 0]) | (along > lim[:, None, 1, 0])] = np.inf
                    cost[(z < lim[:, 0, 1]) | (z > lim[:, 1, 1])] = np.inf
                _keep_apart(cost, xyz, targets, placed, apart)
                k = np.argmin(cost, axis=1)
                target = xyz[rows, k]
            else:
                d = np.hypot(rel[..., 0], rel[..., 1])     # (P, H)
                r_star = np.clip(d, rmin, rmax)
                cost = np.abs(r_star - d)
                cost[(p[:, 2] < hmin - tol) | (p[:, 2] > hmax + tol)] = np.inf
                cost[taken] = np.inf
                safe = np.where(d > 0, d, 1.0)
                direction = np.where((d > 0)[..., None], rel / safe[..., None], np.array([1.0, 0.0]))
                xy = hole_xy[None] + r_star[..., None] * direction        # (P, H, 2)
                xyz = np.concatenate([xy, np.broadcast_to(p[:, None, 2:], (*xy.shape[:2], 1))], axis=2)
                if limits is not None:
                    lim = limits[:, i]
                    cost[np.any((xy < lim[:, None, 0]) | (xy > lim[:, None, 1]), axis=2)] = np.inf
                _keep_apart(cost, xyz, targets, placed, apart)
                k = np.argmin(cost, axis=1)
                target = xyz[rows, k]
            c = cost[rows, k]
            better = c < moved[:, i]
            moved[better, i] = c[better]
            targets[better, i] = target[better]
            element[better, i] = e
            best_hole[better] = k[better]
        ok = best_hole >= 0
        taken[rows[ok], best_hole[ok]] = True
        hole[:, i] = best_hole
        placed.append(i)
    return targets, moved, element, hole


def _keep_apart(cost: np.ndarray, xyz: np.ndarray, targets: np.ndarray, placed: list[int], apart: float) -> None:
    """Refuse (cost inf) positions (P, H, 3) within ``apart`` of a contact snapped before."""
    for j in placed:
        near = np.linalg.norm(xyz - targets[:, j][:, None, :], axis=2) < apart
        cost[near] = np.inf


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


def _seats(points: np.ndarray, normals: np.ndarray, roles: np.ndarray, table, cfg) -> np.ndarray:
    """The lowest lifts (mm, >= 0) at which every up and down contact is in a fitting element's range."""
    cos_tol, sin_tol = np.cos(np.radians(cfg.angle_tol_deg)), np.sin(np.radians(cfg.angle_tol_deg))
    usable = (roles[:, None] == table["role"][None, :]) & _direction_ok(normals, table, cos_tol, sin_tol)
    if not usable.any(axis=1).all():
        return np.zeros(0)
    vertical = table["direction"] != "side"
    fixed = np.flatnonzero((usable & vertical[None]).any(axis=1) & ~(usable & ~vertical[None]).any(axis=1))
    z = points[fixed, 2]
    use = usable[fixed] & vertical[None]
    lifts = np.unique(np.concatenate([[0.0], (table["h"][None, :, 0] - z[:, None])[use],
                                      (table["h"][None, :, 1] - z[:, None])[use]]))
    lifts = lifts[lifts >= 0]
    tol = cfg.position_tol
    zz = z[None, :, None] + lifts[:, None, None]
    inside = (zz >= table["h"][None, None, :, 0] - tol) & (zz <= table["h"][None, None, :, 1] + tol)
    good = (inside & use[None]).any(axis=2).all(axis=1)
    return lifts[good][:_SEATS]


def _side(normals: np.ndarray, cfg) -> np.ndarray:
    return np.abs(normals[:, 2]) <= np.sin(np.radians(cfg.angle_tol_deg))


def _tangent(n: np.ndarray) -> np.ndarray:
    u = n[:2] / np.linalg.norm(n[:2])
    return np.array([-u[1], u[0]])


def _limits(regions, R: np.ndarray, normals: np.ndarray, inset: float, cfg) -> np.ndarray:
    """(m, 2, 2) each contact's face extent along its two coordinates of movement, less the inset
    (turned by R, before any move)."""
    side = _side(normals, cfg)
    out = np.empty((len(normals), 2, 2))
    for i, verts in enumerate(regions):
        v = np.asarray(verts, dtype=float) @ R.T
        coords = np.column_stack([v[:, :2] @ _tangent(normals[i]), v[:, 2]]) if side[i] else v[:, :2]
        out[i, 0], out[i, 1] = coords.min(axis=0) + inset, coords.max(axis=0) - inset
    return out


def _limit_shift(shift: np.ndarray, normals: np.ndarray, cfg) -> np.ndarray:
    """(P, m, 1, 2): how a move by ``shift`` (P, 3) moves each contact's limits."""
    side = _side(normals, cfg)
    out = np.empty((len(shift), len(normals), 1, 2))
    for i, n in enumerate(normals):
        out[:, i, 0] = np.column_stack([shift[:, :2] @ _tangent(n), shift[:, 2]]) if side[i] else shift[:, :2]
    return out


def place_on_grid(points: np.ndarray, normals: np.ndarray, roles, catalog: Catalog, config=None, *,
                  footprint: np.ndarray | None = None, regions: list[np.ndarray] | None = None,
                  inset: float = 0.0, steps: int = STEPS, keep: int = 3) -> tuple[list[Placement], str]:
    """The best placements of a layout on the grid: its contacts moved least to where elements realise them.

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
    regions : list of (k, 3) float, optional
        Each contact's face as points (its vertices), set-up frame, mm: a contact moves only
        within its face's extent along the directions it moves in, less ``inset``. (An extent,
        not the face: the caller projects the snapped contacts back onto their faces.)
    inset : float
        mm.
    steps : int
        Offsets tried along each grid axis within one pitch.
    keep : int
        At most this many placements are returned.

    Returns
    -------
    placements : list of Placement
        Least total move first (then the lower seat), the best of each (yaw, seat); only
        placements where every contact has an element.
    reason : str
        "" when some placement was found, else why none was, in words.
    """
    cfg = _config(config)
    points, normals, roles = _check_contacts(points, normals, roles)
    table = _table(catalog)
    plate = catalog.plate
    cos_tol, sin_tol = np.cos(np.radians(cfg.angle_tol_deg)), np.sin(np.radians(cfg.angle_tol_deg))
    usable = (roles[:, None] == table["role"][None, :]) & _direction_ok(normals, table, cos_tol, sin_tol)
    for i in np.flatnonzero(~usable.any(axis=1)):
        dirs = sorted(set(table["direction"][table["role"] == roles[i]]))
        return [], (f"contact {i}: no {roles[i]} pushes within {cfg.angle_tol_deg:g}° of its inward normal "
                    f"{_fmt_n(normals[i])} (the catalogue's {roles[i]}s push {', '.join(dirs) or 'nowhere'})")
    seats = np.unique(np.round(_seats(points, normals, roles, table, cfg), 9))
    if len(seats) == 0:
        return [], "no seat height puts every up and down contact within an element's height range"
    nx, ny = plate.grid_shape
    centre = np.array([(nx // 2) * plate.pitch, (ny // 2) * plate.pitch])
    grid = (np.arange(steps) / steps) * plate.pitch
    offsets = centre + np.stack(np.meshgrid(grid, grid, indexing="ij"), axis=-1).reshape(-1, 2)   # (P, 2)
    lower, upper = plate.bounds[:, :2]
    found, fits = [], False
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
        base = None if regions is None else _limits(regions, R, n_rot, inset, cfg)
        for seat in seats:
            shift = np.column_stack([offsets[on_plate], np.full(on_plate.sum(), seat)])      # (P, 3)
            moved_pts = p_rot[None] + shift[:, None, :]
            limits = None if base is None else base[None] + _limit_shift(shift, n_rot, cfg)
            targets, moved, element, _ = snap_points(moved_pts, n_rot, roles, catalog, cfg, limits=limits)
            total = moved.sum(axis=1)
            for k in np.flatnonzero(np.isfinite(total)):
                found.append((float(total[k]), float(seat), yaw, offsets[on_plate][k], targets[k], moved[k],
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
    return [], "in no placement on the grid does every contact reach an element in a free hole"
