"""The baseplate snap as it was before it was vectorised over elements: the reference that
``tests/test_placing.py`` and ``benchmarks/bench_snap.py`` hold :func:`fixturekit.hardware.placing.snap_points`
to (the same targets, moves, elements and holes, bit for bit).

One element at a time per contact, each element's positions, filters and tip check its own
numpy pass: ``snap_points`` at ``fixturekit`` f3e7c94 (with the locating pins and each element's own inset).
"""

from __future__ import annotations

import numpy as np

from fixturekit.hardware.catalog import Catalog
from fixturekit.hardware.placing import (
    _ORDER,
    _PIVOT_BISECT,
    _PIVOT_SAMPLES,
    _lateral,
    _side,
    _tangent,
    _tilted_slack,
    _usable,
)
from fixturekit.hardware.realise import _check_contacts, _config, _setting, _table


def snap_points_reference(points: np.ndarray, normals: np.ndarray, roles: np.ndarray, catalog: Catalog, config=None,
                          *, limits: np.ndarray | None = None, outside: np.ndarray | None = None,
                          shapes: list | None = None, insets: np.ndarray | None = None):
    """:func:`fixturekit.hardware.placing.snap_points` (same arguments, same returns), one element at a time."""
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
    for i in sorted(range(m), key=lambda k: (kinds[k], k)):
        p = points[:, i]                                   # (P, 3)
        rel = p[:, None, :2] - hole_xy[None]               # (P, H, 2) from each hole to the contact
        best_hole = np.full(P, -1, dtype=np.int64)
        # a pin last, and only where nothing else reaches (the realisation prefers a stop)
        for e in sorted(np.flatnonzero(usable[i]), key=lambda e: table["pin"][e]):
            lim = None if limits is None else limits[:, i]
            if lim is not None and insets is not None and 0.5 * tip[e] > insets[i]:
                lim = lim + (0.5 * tip[e] - insets[i]) * np.array([[1.0], [-1.0]])
            if table["pin"][e]:
                cost, xyz = _pin_positions(p, hole_xy, table, e, tol)
                cost[np.isfinite(moved[:, i])] = np.inf
            elif table["direction"][e] == "side":
                slack = tan_tol[e] if setting[i, e] == 0 else _tilted_slack(normals[i], setting[i, e], tan_tol[e])
                cost, xyz = _side_positions(p, rel, normals[i], table, e, slack, tol, lim, setting[i, e])
            else:
                cost, xyz = _ring_positions(p, hole_xy, table, e, tol, lim)
            cost[taken] = np.inf
            if shapes is not None and shapes[i] is not None:
                lo_i, cell, cells = shapes[i]
                c = np.stack([xyz[..., :2] @ _tangent(normals[i]), xyz[..., 2]], axis=-1) if side[i] else xyz[..., :2]
                cost[~_on_face(c, lo_i, cell, cells)] = np.inf
            if outside is not None and table["direction"][e] != "up" and not table["pin"][e]:
                cost[outside < table["radius"][e] + cfg.element_clearance] = np.inf
            _keep_apart(cost, xyz - tip[e] * normals[i], tip[e], centres, radii, placed, cfg.element_clearance)
            k = np.argmin(cost, axis=1)
            target = xyz[rows, k]
            c = cost[rows, k]
            better = c < moved[:, i]
            moved[better, i] = c[better]
            targets[better, i] = target[better]
            element[better, i] = e
            best_hole[better] = k[better]
            centres[better, i] = target[better] - tip[e] * normals[i]
            radii[better, i] = tip[e]
        ok = best_hole >= 0
        taken[rows[ok], best_hole[ok]] = True
        hole[:, i] = np.where(best_hole >= 0, near[np.maximum(best_hole, 0)], -1)
        placed.append(i)
    return targets, moved, element, hole


def _ring_positions(p: np.ndarray, hole_xy: np.ndarray, table, e: int, tol: float,
                    lim: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """An up or down element's nearest positions for one contact in P positions, one per hole:
    (cost (P, H) in mm, inf where none; the positions (P, H, 3)).

    The contact moves into its face's extent first (a contact at the edge moves in), then
    horizontally onto the ring of the element's reach around the hole; its height must be in the
    element's range.
    """
    (hmin, hmax), (rmin, rmax) = table["h"][e], table["r"][e]
    start = p[:, :2] if lim is None else np.clip(p[:, :2], lim[:, 0], lim[:, 1])
    rel_in = start[:, None, :] - hole_xy[None]
    d = np.hypot(rel_in[..., 0], rel_in[..., 1])     # (P, H)
    r_star = np.clip(d, rmin, rmax)
    safe = np.where(d > 0, d, 1.0)
    direction = np.where((d > 0)[..., None], rel_in / safe[..., None], np.array([1.0, 0.0]))
    xy = hole_xy[None] + r_star[..., None] * direction        # (P, H, 2)
    cost = np.linalg.norm(xy - p[:, None, :2], axis=2)
    cost[(p[:, 2] < hmin - tol) | (p[:, 2] > hmax + tol)] = np.inf
    if lim is not None:
        cost[np.any((xy < lim[:, None, 0] - tol) | (xy > lim[:, None, 1] + tol), axis=2)] = np.inf
    xyz = np.concatenate([xy, np.broadcast_to(p[:, None, 2:], (*xy.shape[:2], 1))], axis=2)
    return cost, xyz


def _pin_positions(p: np.ndarray, hole_xy: np.ndarray, table, e: int, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """A pin's positions for one contact in P positions, one per hole: (cost (P, H), 0 where the
    contact, where it is, lies within the holder's reach of the hole and the pin's height range,
    inf elsewhere; the positions (P, H, 3), the contact's own). A pin touches a hole's wall, which
    it cannot slide along as a stop slides along a flat; its holder turns to any hole in reach."""
    (hmin, hmax), (rmin, rmax) = table["h"][e], table["r"][e]
    d = np.linalg.norm(p[:, None, :2] - hole_xy[None], axis=2)            # (P, H)
    ok = (d >= rmin - tol) & (d <= rmax + tol) & ((p[:, 2] >= hmin - tol) & (p[:, 2] <= hmax + tol))[:, None]
    return np.where(ok, 0.0, np.inf), np.broadcast_to(p[:, None, :], (*d.shape, 3))


def _keep_apart(cost: np.ndarray, centres_here: np.ndarray, radius: float, centres: np.ndarray, radii: np.ndarray,
                placed: list[int], clearance: float) -> None:
    """Refuse (cost inf) positions whose tip, a ball of ``radius`` centred at ``centres_here``
    (P, H, 3), would come within ``clearance`` of the tip of a contact snapped before."""
    rows, cols = np.nonzero(np.isfinite(cost))
    if not len(rows) or not placed:
        return
    here = centres_here[rows, cols]                                   # (k, 3)
    for j in placed:
        gap = radius + radii[rows, j] + clearance
        delta = here - centres[rows, j]
        near = np.einsum("ij,ij->i", delta, delta) < gap * gap
        cost[rows[near], cols[near]] = np.inf


def _on_face(coords: np.ndarray, lo: np.ndarray, h: float, cells: np.ndarray) -> np.ndarray:
    """(P, H) whether positions ``coords`` (P, H, 2) fall in a raster's face cells (``lo`` (P, 2):
    its lower corner in each position)."""
    idx = np.floor((coords - lo[:, None, :]) / h).astype(np.int64)
    inside = (idx >= 0).all(axis=2) & (idx[..., 0] < cells.shape[0]) & (idx[..., 1] < cells.shape[1])
    out = np.zeros(idx.shape[:2], dtype=bool)
    out[inside] = cells[idx[..., 0][inside], idx[..., 1][inside]]
    return out


def _side_positions(p: np.ndarray, rel: np.ndarray, normal: np.ndarray, table, e: int, tan_tol: float, tol: float,
                    lim: np.ndarray | None, setting: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A side element's nearest positions for one contact in P positions, one per hole: (cost (P, H)
    in mm, inf where none; the positions (P, H, 3)).

    The contact slides along its face's horizontal tangent by s and up or down its face (staying
    on the face's plane: a rise dz moves it ``-dz n_z / |n_xy|`` along the normal's horizontal
    direction, which changes its depth d in front of the hole) into the height range. A ball may
    push off the normal within the angle, a flat pad must face the face squarely; the reach
    sqrt(d^2 + l^2) must be in range, so the new offset l from the hole's axis lies in [lo, hi] or
    [-hi, -lo], and (with ``lim``) within the face's extent along the tangent, [w0, w1]. A tilting
    element set ``setting`` degrees above horizontal has its pivot ``reach tan(setting)`` below the
    contact: the pivot, not the contact, must lie in the height range (:func:`_tilted_heights`).
    """
    (hmin, hmax), (rmin, rmax) = table["h"][e], table["r"][e]
    P = len(p)
    u = normal[:2] / np.linalg.norm(normal[:2])
    t = np.array([-u[1], u[0]])
    slope = -normal[2] / np.linalg.norm(normal[:2])
    d0 = rel @ u                               # (P, H) depth of the contact in front of the hole
    lateral = rel @ t                          # (P, H) its offset from the hole's axis
    z0 = p[:, 2][:, None]
    zlo, zhi = np.full(P, -np.inf if setting else hmin), np.full(P, np.inf if setting else hmax)
    w0, w1 = np.full_like(d0, -np.inf), np.full_like(d0, np.inf)
    if lim is not None:
        shift_t = lateral - (p[:, :2] @ t)[:, None]      # l - (tangent coordinate)
        w0, w1 = lim[:, None, 0, 0] + shift_t, lim[:, None, 1, 0] + shift_t
        zlo, zhi = np.maximum(zlo, lim[:, 0, 1]), np.minimum(zhi, lim[:, 1, 1])
    zlo, zhi = zlo[:, None], zhi[:, None]
    if not setting:
        z = np.broadcast_to(np.clip(z0, zlo, np.maximum(zlo, zhi)), d0.shape)
        d = d0 + slope * (z - z0)
        best_l = _lateral(d, lateral, tan_tol, rmin, rmax, tol, w0, w1)
        feasible = np.isfinite(best_l) & (zlo <= zhi)
    else:
        z, best_l, feasible = _tilted_heights(d0, lateral, z0, zlo, zhi, w0, w1, slope, setting, table, e, tan_tol,
                                              tol)
    s = np.where(feasible, best_l - lateral, 0.0)
    dz = z - z0
    cost = np.where(feasible, np.hypot(s, dz * np.sqrt(1.0 + slope * slope)), np.inf)
    xy = p[:, None, :2] + s[..., None] * t + (slope * dz)[..., None] * u
    xyz = np.concatenate([xy, z[..., None]], axis=2)
    return cost, xyz


def _tilted_heights(d0, lateral, z0, zlo, zhi, w0, w1, slope: float, setting: float, table, e: int, tan_tol: float,
                    tol: float):
    """A tilting side element's contact heights for :func:`_side_positions`: (z, offset l, feasible),
    each (P, H). The pivot ``z - reach tan(setting)`` must lie in the height range while the reach
    changes with z (the contact moves up its face): no closed form, so the heights the contact can
    have at all (the pivot range plus ``reach tan(setting)``) are sampled, and the nearest sample
    that works is bisected towards the contact's own height. Only the holes from which some of
    those heights is within reach are tried."""
    (hmin, hmax), (rmin, rmax) = table["h"][e], table["r"][e]
    rise = float(np.tan(np.radians(setting)))
    shape = d0.shape
    top = np.broadcast_to(np.minimum(zhi, hmax + max(rmin * rise, rmax * rise)), shape)
    bottom = np.broadcast_to(np.maximum(zlo, hmin + min(rmin * rise, rmax * rise)), shape)
    target = np.clip(np.broadcast_to(z0, shape), bottom, np.maximum(bottom, top))
    z, best_l, feasible = target.copy(), np.full(shape, np.nan), np.zeros(shape, dtype=bool)
    near = (top >= bottom) & (np.hypot(d0, lateral) <= rmax + tol + abs(slope) * (top - bottom))
    if not near.any():
        return z, best_l, feasible
    idx = np.nonzero(near)
    D0, L, Z0 = d0[idx], lateral[idx], np.broadcast_to(z0, shape)[idx]
    ZLO, ZHI = np.broadcast_to(zlo, shape)[idx], np.broadcast_to(zhi, shape)[idx]
    W0, W1 = np.broadcast_to(w0, shape)[idx], np.broadcast_to(w1, shape)[idx]
    B, T, goal = bottom[idx], top[idx], target[idx]

    def at(zz):
        """(feasible, offset l) of the contact moved up its face to height zz."""
        d = D0 + slope * (zz - Z0)
        lz = _lateral(d, L, tan_tol, rmin, rmax, tol, W0, W1)
        pivot = zz - np.hypot(d, lz) * rise
        # the pivot inside its range itself: the realisation's tolerance is left for the projection
        return (np.isfinite(lz) & (zz >= ZLO - 1e-9) & (zz <= ZHI + 1e-9) & (pivot >= hmin)
                & (pivot <= hmax)), lz

    ok, _ = at(goal)
    found = np.where(ok, goal, np.nan)
    if not ok.all():
        zk = B + np.linspace(0.0, 1.0, _PIVOT_SAMPLES)[:, None] * (T - B)          # (K, n) all at once
        ok_k, _ = at(zk)
        k = np.argmin(np.where(ok_k, np.abs(zk - Z0), np.inf), axis=0)
        cols = np.arange(len(goal))
        found = np.where(np.isnan(found) & ok_k[k, cols], zk[k, cols], found)
        good, bad = np.where(np.isfinite(found), found, goal), goal.copy()
        for _ in range(_PIVOT_BISECT):
            mid = 0.5 * (good + bad)
            ok, _ = at(mid)
            good, bad = np.where(ok, mid, good), np.where(ok, bad, mid)
        found = np.where(np.isfinite(found), good, np.nan)
    zz = np.where(np.isfinite(found), found, goal)
    ok, lz = at(zz)
    z[idx], best_l[idx], feasible[idx] = zz, lz, ok & np.isfinite(found)
    return z, best_l, feasible
