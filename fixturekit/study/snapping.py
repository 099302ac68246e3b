"""Snapping the best fixtures to the baseplate grid, so that the best layout is also buildable.

The search puts contacts where the force-closure and clamping LPs like them; catalogue elements
stand in grid holes and reach only so far. :func:`snap_fixtures` takes the best
``hardware.snap_top`` fixtures of the chosen pose and, for each, the placements on the grid whose
contacts move least (:func:`fixturekit.hardware.placing.place_on_grid`: the part's turn about
the vertical, its offset over the grid, its seat height). Each contact moves within its face's
tangent plane and is projected back onto its face (:meth:`FaceSurface.project`, which refuses a
point within the inset of the face's edge); a placement whose contacts all stay on their faces
is refined towards a lighter clamping within the elements' ranges (the clamp-force refinement of
:mod:`fixturekit.planning.clamp_refine` on a surface that keeps every contact where an element
holds it at that placement) and gives a new layout, origin "snapped", scored with every check a
searched layout had (closure, access, locating rank, the clamping LP). The build (:mod:`fixturekit.study.build`) then realises
it with elements, and buildable layouts rank first.
"""

from __future__ import annotations

import numpy as np

from ..config import UNITS, StudyConfig
from ..hardware.catalog import Catalog
from ..hardware.placing import place_on_grid, snap_points
from ..planning.clamp_refine import refine_fixtures
from .evaluate import UNFIT, evaluate_contacts, fixture_keys, score_fixture
from .refining import RefineContext
from .setup import setup_transform

__all__ = ["face_points", "footprint", "layout_key", "setup_mm", "snap_fixtures"]

#: placements tried per fixture (least move first) until ``_KEEP`` keep every contact on its face
_PLACEMENTS = 12
#: snapped layouts kept per fixture (different placements)
_KEEP = 2
#: a snapped fixture is refined with this share of search.refine_rounds (it starts near an optimum)
_ROUNDS_SHARE = 2
#: snap -> project rounds (a curved face moves a snapped contact; planar ones need one round)
_ROUNDS = 3


def setup_mm(part, up) -> np.ndarray:
    """(4, 4) part coordinates -> the set-up frame in mm."""
    mm = UNITS[part.units]
    return np.diag([mm, mm, mm, 1.0]) @ setup_transform(part, up)


def _apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def footprint(part, M: np.ndarray) -> np.ndarray:
    """(n, 2) the part's convex outline in the frame of ``M`` (x, y)."""
    return _apply(M, np.asarray(part.mesh.convex_hull.vertices))[:, :2]


def layout_key(points: np.ndarray, part) -> bytes:
    """A layout's contacts (m, 3), part coordinates, as a key that survives the tables' round trip."""
    return np.round(np.asarray(points, dtype=float) / part.diagonal, 9).tobytes()


def face_points(part, faces, face: int, M: np.ndarray) -> np.ndarray:
    """(k, 3, 3) one face's triangles in the frame of ``M``."""
    tris = np.asarray(part.mesh.faces)[np.asarray(faces.triangle_face) == face]
    return _apply(M, np.asarray(part.mesh.vertices)[tris].reshape(-1, 3)).reshape(-1, 3, 3)


def _best_fixtures(records: list, top: int):
    """The ``top`` best fixtures (fit: they locate and hold) of the records: points, normals, faces, roles."""
    rows = []
    for rec, cset, _ in records:
        if len(rec) == 0 or rec.clamp_total is None or rec.roles is None:
            continue
        keys = fixture_keys(rec)
        for k in np.flatnonzero(keys < UNFIT):
            rows.append((float(keys[k]), cset, rec.layouts[k], rec.roles[k]))
    rows.sort(key=lambda r: r[0])
    return [(c.points[lay], c.normals[lay], c.face_id[lay], np.asarray(roles)) for _, c, lay, roles in rows[:top]]


def _onto_grid(surface, T: np.ndarray, inverse: np.ndarray, target: np.ndarray, face_id, roles, catalog: Catalog, hw):
    """Snapped contacts ``target`` (plate coordinates) projected onto their faces until they are on
    the grid and the faces at once: (points, normals) in part coordinates, or None."""
    for _ in range(_ROUNDS):
        projected, normals, ok = surface.project(_apply(inverse, target), face_id)
        if not ok.all():
            # a contact snapped a fraction of a raster cell too near its face's edge goes that far in
            projected, normals, ok = surface.project(surface.pull_in(projected, face_id), face_id)
        if not ok.all():
            return None
        plate_n = normals @ T[:3, :3].T
        plate_n /= np.linalg.norm(plate_n, axis=1, keepdims=True)
        snapped, moved, _, _ = snap_points(_apply(T, projected)[None], plate_n, roles, catalog, hw)
        target, moved = snapped[0], moved[0]
        if not np.isfinite(moved).all():
            return None
        if float(moved.max()) <= hw.position_tol:
            return projected, normals
    return None


class _GridSurface:
    """Where a snapped fixture's contacts may go while it is refined: on their faces (``surface``)
    and where the catalogue's elements reach at one placement on the grid (part -> plate ``T``).
    The ``project`` of :class:`~fixturekit.planning.refine.FaceSurface` for
    :func:`~fixturekit.planning.clamp_refine.refine_fixtures`: a step is taken only when every
    contact lands where an element holds it (an adjustable height or reach, a ball's tilt, an
    offset support's ring), so the refinement works within the elements' ranges."""

    def __init__(self, surface, T: np.ndarray, roles, catalog: Catalog, hw) -> None:
        self.surface, self.T, self.inverse = surface, T, np.linalg.inv(T)
        self.roles, self.catalog, self.hw = roles, catalog, hw

    def project(self, points, face):
        p, n, ok = self.surface.project(points, face)
        refused = np.zeros(len(p), dtype=bool)
        if not ok.all():
            return p, n, refused
        plate_n = n @ self.T[:3, :3].T
        plate_n /= np.linalg.norm(plate_n, axis=1, keepdims=True)
        target, moved, _, _ = snap_points(_apply(self.T, p)[None], plate_n, self.roles, self.catalog, self.hw)
        if not np.isfinite(moved).all():
            return p, n, refused
        out = _onto_grid(self.surface, self.T, self.inverse, target[0], face, self.roles, self.catalog, self.hw)
        if out is None:
            return p, n, refused
        return out[0], out[1], ~refused


def _snapped(surface, M: np.ndarray, placement, face_id, roles, catalog: Catalog, hw):
    """The placement's snapped contacts projected onto their faces (part coordinates), or None."""
    T = placement.transform @ M
    return _onto_grid(surface, T, np.linalg.inv(T), placement.points, face_id, roles, catalog, hw)


def _refined(surface, config: StudyConfig, T: np.ndarray, points, normals, face_id, roles, loads,
             catalog: Catalog, spacing: float, diagonal: float, symmetry=None):
    """A snapped fixture refined towards a lighter clamping within the elements' ranges: (points, normals)."""
    sc = config.search
    on_grid = _GridSurface(surface, T, roles, catalog, config.hardware)
    out = refine_fixtures(on_grid, points[None], normals[None], face_id[None], roles[None], loads,
                          mu=config.mu, cone_sides=config.cone_sides, step=spacing,
                          min_step=sc.refine_min_step * diagonal, iterations=max(1, sc.refine_rounds // _ROUNDS_SHARE),
                          symmetry=symmetry)
    return out.points[0], out.normals[0]


def _snap_one(part, faces, surface, inset: float, spacing: float, M: np.ndarray, outline: np.ndarray, fixture,
              config: StudyConfig, loads: np.ndarray, catalog: Catalog) -> list:
    """One fixture's snapped layouts, best placement first: [(points, normals, placement transform)].

    A pure function of its arguments (it runs on the study's workers)."""
    hw = config.hardware
    points, normals, face_id, roles = fixture
    pts = _apply(M, points)
    nrm = normals @ M[:3, :3].T
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    regions = [face_points(part, faces, f, M) for f in face_id]
    placements, _ = place_on_grid(pts, nrm, roles, catalog, hw, footprint=outline, regions=regions,
                                  inset=inset * UNITS[part.units], keep=_PLACEMENTS)
    out, seen = [], set()
    for placement in placements:
        if placement.cost <= hw.position_tol:
            break                           # on the grid already: the build realises it as it is
        snapped = _snapped(surface, M, placement, face_id, roles, catalog, hw)
        if snapped is None:
            continue
        if config.search.refine_rounds:
            snapped = _refined(surface, config, placement.transform @ M, *snapped, face_id, roles, loads, catalog,
                               spacing, part.diagonal, part.revolution)
        # placements that differ only in the seat height give the same contacts on the part
        key = layout_key(snapped[0], part)
        if key in seen:
            continue
        seen.add(key)
        out.append((snapped[0], snapped[1], placement.transform))
        if len(out) == _KEEP:
            break
    return out


def snap_fixtures(ctx: RefineContext, config: StudyConfig, records: list, loads: np.ndarray, up,
                  catalog: Catalog):
    """The best fixtures of ``records`` placed on the grid and snapped: their records, or None.

    Returns
    -------
    records : (LayoutRecords, CandidateSet, "snapped") or None
        The snapped layouts scored as fixtures; None when no fixture could be snapped.
    placements : dict
        The placement of each snapped layout (:func:`layout_key` of its contacts -> the (4, 4)
        set-up frame (mm) -> plate transform it was snapped for), for the build.
    """
    hw = config.hardware
    best = _best_fixtures(records, hw.snap_top)
    if not best:
        return None, {}
    M = setup_mm(ctx.part, up)
    outline = footprint(ctx.part, M)
    jobs = [(ctx.part, ctx.faces, ctx.surface, float(ctx.candidates.inset), float(ctx.candidates.spacing), M, outline,
             fixture, config, loads, catalog) for fixture in best]
    with ctx.timer("place"):
        found = ctx.workers.starmap(_snap_one, jobs) if ctx.workers is not None else [_snap_one(*j) for j in jobs]
    out_p, out_n, out_f, out_r = [], [], [], []
    placed: dict[bytes, np.ndarray] = {}
    for (_, _, face_id, roles), snapped in zip(best, found, strict=True):
        for points, normals, transform in snapped:
            key = layout_key(points, ctx.part)
            if key in placed:               # two fixtures snapped to one layout
                continue
            placed[key] = transform
            out_p.append(points)
            out_n.append(normals)
            out_f.append(face_id)
            out_r.append(roles)
    if not out_p:
        return None, {}
    pts, nrm, fid, roles = np.stack(out_p), np.stack(out_n), np.stack(out_f), np.stack(out_r)
    rec, contacts, origin = evaluate_contacts(ctx.part, len(ctx.faces.area), pts, nrm, fid, config, ctx.timer,
                                              ctx.keep_free_triangles, "snapped", ctx.workers, pin_faces=ctx.pin_faces)
    rec = rec.with_roles(roles)
    with ctx.timer("clamping"):
        rec = score_fixture(rec, pts, nrm, loads, config, workers=ctx.workers, symmetry=ctx.part.revolution)
    return (rec, contacts, origin), placed
