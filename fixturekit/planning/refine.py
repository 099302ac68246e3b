"""Continuous refinement of layouts on the part's surface: the paper's eq. (37).

The discrete search chooses the faces and rough positions of a layout's contacts from the
candidates; this stage moves every contact continuously over its own smooth face to lower p, as
the paper's iterative procedure does on a parametric surface (section 5.3 and Example 2).

Descent direction
    The gradient of p with respect to the primitive wrenches comes from the LP's primal and dual
    solutions (:func:`fixturekit.closure.ray_shooting_gradient`). It is carried to each contact's
    two surface coordinates by the chain rule, with the wrenches' change along the surface taken by
    a small step on the mesh (position, interpolated normal and contact frame all follow the
    surface), so no LP is solved for the derivative.

Steps
    All contacts move at once along the negative gradient in their tangent planes, scaled so that
    the contact that moves most moves ``step``. A batched line search tries a few step lengths in
    one LP batch and keeps the best that lowers p; when none does (p is only piecewise smooth: a
    kink of the LP value stops a gradient step), each contact is tried alone along its own
    gradient and along the two tangent axes (a pattern search). A successful step doubles
    ``step`` (up to its first value), a failed one quarters it; refinement stops when the step is
    below ``min_step``, after ``iterations`` rounds, or when p is below ``p_floor``.

Staying on the face
    A moved contact is projected onto its face's triangles (the nearest point of that face), takes
    the normal interpolated from the face's own vertex normals (the fitted normal on a plane), and
    must stay at least the candidates' inset from the face's boundary, so the fixel's tip lies on
    the face; a move that would leave the face is refused. Access is not checked here: the study
    re-checks every refined layout with the same FCL checks as the candidates.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..closure.ray_shooting import ray_shooting_batch, ray_shooting_gradient
from ..closure.wrenches import primitive_wrenches
from ..geometry.candidates import face_vertex_normals

__all__ = ["FaceSurface", "RefineOutcome", "refine_layouts"]

log = logging.getLogger(__name__)

#: faces with at most this many triangles are searched whole for the nearest point
_BRUTE_TRIANGLES = 48
#: nearest triangle centroids searched on larger faces
_NEAR_TRIANGLES = 24
#: step lengths tried per line search, as fractions of the current step
_LINE_FRACTIONS = (1.0, 0.5, 0.25, 0.125)
#: random moves of all contacts together tried per round (p is only piecewise smooth: where a kink
#: stops the gradient and single-contact moves, a joint move may still descend)
_RANDOM_MOVES = 8
#: damping factors (relative to the Jacobian's norm) of the Gauss-Newton moves towards w_c = 0
_DAMPING = (1e-3, 1e-2, 1e-1)


class FaceSurface:
    """Points on the part's smooth faces: projection onto a face, normals, distance to its edge.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    faces : FaceSet
    inset : float
        Least distance from a contact to its face's boundary (the candidates' inset).
    """

    def __init__(self, mesh: trimesh.Trimesh, faces, inset: float) -> None:
        self.mesh = mesh
        self.faces = faces
        self.inset = float(inset)
        self.triangles = np.asarray(mesh.triangles, dtype=np.float64)
        self.corner_normals = face_vertex_normals(mesh, np.asarray(faces.triangle_face))
        order = np.argsort(faces.triangle_face, kind="stable")
        start = np.searchsorted(np.asarray(faces.triangle_face)[order], np.arange(len(faces.area) + 1))
        self._tris = [order[start[f]:start[f + 1]] for f in range(len(faces.area))]
        self._trees: dict[int, cKDTree] = {}
        self._segments = [np.asarray(mesh.vertices, dtype=np.float64)[b] for b in faces.boundary]
        self._guards: dict[int, tuple[cKDTree, np.ndarray]] = {}
        # every face's triangles and boundary segments end to end (face f's are [start[f], start[f + 1])),
        # so that one pass over (point, triangle) and (point, segment) pairs serves every face at once
        self._tri_order = order
        self._tri_start = start
        segments = np.concatenate([s.reshape(-1, 2, 3) for s in self._segments]) if self._segments else \
            np.zeros((0, 2, 3))
        self._seg_start = np.concatenate([[0], np.cumsum([len(s) for s in self._segments])]).astype(np.int64)
        self._seg_a = segments[:, 0]
        self._seg_d = segments[:, 1] - segments[:, 0]
        dd = np.einsum("ij,ij->i", self._seg_d, self._seg_d)
        self._seg_dd = np.where(dd > 0, dd, 1.0)
        self._inward = -np.asarray(faces.normal, dtype=np.float64)
        self._planar = np.asarray(faces.kind) == "planar"

    def guarded(self, points: np.ndarray, face_id: np.ndarray, usable: np.ndarray) -> FaceSurface:
        """A copy that also refuses points whose nearest candidate on their face is not usable.

        The candidates' own access checks (FCL) then steer the refinement away from walls,
        pockets and kept-free corridors before the refined layout's exact re-check.

        Parameters
        ----------
        points : (n, 3) float
        face_id : (n,) int
        usable : (n,) bool
            The candidates, their faces, and which passed their access checks.
        """
        out = object.__new__(FaceSurface)
        out.__dict__.update(self.__dict__)
        out._guards = {}
        for f in np.unique(face_id):
            rows = np.flatnonzero(face_id == f)
            out._guards[int(f)] = (cKDTree(points[rows]), np.asarray(usable, dtype=bool)[rows])
        return out

    def _triangle_pairs(self, points: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The triangles to test for each point, as (point, triangle) pairs grouped by point.

        A face of at most ``_BRUTE_TRIANGLES`` triangles is searched whole, a larger one at the
        ``_NEAR_TRIANGLES`` triangles whose centroids are nearest the point (each point's in order).

        Returns
        -------
        first : (k + 1,) int
            Point i's pairs are ``[first[i], first[i + 1])``.
        triangle : (P,) int
        """
        counts = np.diff(self._tri_start)[face]
        large = counts > _BRUTE_TRIANGLES
        counts = np.where(large, np.minimum(counts, _NEAR_TRIANGLES), counts)
        first = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        # the brute faces' pairs: the face's triangles in order (the large faces' are written below)
        local = np.arange(first[-1]) - np.repeat(first[:-1], counts)
        triangle = self._tri_order[np.minimum(np.repeat(self._tri_start[face], counts) + local, len(self._tri_order) - 1)]
        for f in np.unique(face[large]):
            rows = np.flatnonzero(face == f)
            tris = self._tris[f]
            tree = self._trees.get(int(f))
            if tree is None:
                tree = cKDTree(self.triangles[tris].mean(axis=1))
                self._trees[int(f)] = tree
            _, near = tree.query(points[rows], k=min(_NEAR_TRIANGLES, len(tris)))
            near = near.reshape(len(rows), -1)
            triangle[first[rows][:, None] + np.arange(near.shape[1])] = tris[near]
        return first, triangle

    def _segment_gaps(self, points: np.ndarray, face: np.ndarray):
        """Each point's (point, boundary segment) pairs on its face: (the points that have segments
        (k,) bool, the first pair of each (n,), the gap from each pair's nearest segment point to
        its point (P, 3), its square (P,)), or None where no point's face has a segment."""
        counts = np.diff(self._seg_start)[face]
        has = counts > 0
        if not has.any():
            return None
        counts = counts[has]
        first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
        segment = np.repeat(self._seg_start[face[has]], counts) + np.arange(counts.sum()) - np.repeat(first, counts)
        rel = np.repeat(points[has], counts, axis=0) - self._seg_a[segment]
        d = self._seg_d[segment]
        t = np.clip(np.einsum("ij,ij->i", rel, d) / self._seg_dd[segment], 0.0, 1.0)
        gap = rel - t[:, None] * d
        return has, first, gap, np.einsum("ij,ij->i", gap, gap)

    def _edge_distance(self, points: np.ndarray, face: np.ndarray) -> np.ndarray:
        """(k,) least distance from each point to its face's boundary segments (inf for a face without)."""
        out = np.full(len(points), np.inf)
        pairs = self._segment_gaps(points, face)
        if pairs is not None:
            has, first, _, sq = pairs
            out[has] = np.sqrt(np.minimum.reduceat(sq, first))
        return out

    def _edge_away(self, points: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(k,) each point's least distance to its face's boundary segments and (k, 3) the unit vector
        from the nearest segment point to it (distance inf and a zero vector for a face without)."""
        dist, away = np.full(len(points), np.inf), np.zeros_like(points)
        pairs = self._segment_gaps(points, face)
        if pairs is None:
            return dist, away
        has, first, gap, sq = pairs
        low = np.minimum.reduceat(sq, first)
        owner = np.repeat(np.arange(len(first)), np.diff(np.append(first, len(sq))))
        hits = np.flatnonzero(sq == low[owner])
        best = hits[np.searchsorted(hits, first)]
        dist[has] = np.sqrt(low)
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = gap[best] / dist[has][:, None]
        away[has] = np.where(np.isfinite(unit), unit, 0.0)
        return dist, away

    def pull_in(self, points: np.ndarray, face: np.ndarray, rounds: int = 3) -> np.ndarray:
        """Points on their faces moved in from the edge: each one nearer its face's boundary than the
        inset goes away from the nearest boundary point to 1.05 insets, and back onto its face.

        Snapping rasters a face in cells (:func:`fixturekit.hardware.placing._face_raster`), so a
        snapped contact may land a fraction of a cell nearer the edge than :meth:`project` allows;
        this takes it that far in (a few rounds, for a corner). (k, 3) points.
        """
        p = np.array(points, dtype=np.float64).reshape(-1, 3)
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        for _ in range(rounds):
            dist, away = self._edge_away(p, face)
            near = (dist < self.inset) & (np.abs(away).sum(axis=1) > 0)
            if not near.any():
                break
            p[near] += (1.05 * self.inset - dist[near])[:, None] * away[near]
            p[near] = self.project(p[near], face[near])[0]
        return p

    def project(self, points: np.ndarray, face: np.ndarray):
        """The nearest points of the given faces, their inward normals, and whether they may hold a contact.

        Parameters
        ----------
        points : (k, 3) float
        face : (k,) int

        Returns
        -------
        points : (k, 3) float
            On the face's triangles.
        normals : (k, 3) float
            Unit inward normals (NaN where undefined).
        ok : (k,) bool
            False where the point lies closer than the inset to the face's boundary or has no
            defined normal.
        """
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        face = np.asarray(face, dtype=np.int64).reshape(-1)
        k = len(points)
        if k == 0:
            return np.empty_like(points), np.full_like(points, np.nan), np.zeros(0, dtype=bool)
        first, triangle = self._triangle_pairs(points, face)
        owner = np.repeat(np.arange(k), np.diff(first))
        q = points[owner]
        closest = trimesh.triangles.closest_point(self.triangles[triangle], q)
        dist = np.linalg.norm(closest - q, axis=1)
        # each point's nearest pair, the first of equals (and the first NaN where there is one, as argmin)
        nan = np.isnan(dist)
        low = np.minimum.reduceat(dist, first[:-1])
        hits = np.flatnonzero((dist == low[owner]) | nan)
        best = hits[np.searchsorted(hits, first[:-1])]
        tri, p = triangle[best], closest[best]
        normals = np.full_like(points, np.nan)
        planar = self._planar[face]
        normals[planar] = self._inward[face[planar]]
        curved = np.flatnonzero(~planar)
        if len(curved):
            bary = trimesh.triangles.points_to_barycentric(self.triangles[tri[curved]], p[curved])
            bary = np.clip(bary, 0.0, 1.0)
            with np.errstate(invalid="ignore", divide="ignore"):
                n = -np.einsum("ij,ijk->ik", bary, self.corner_normals[tri[curved]])
                n /= np.linalg.norm(n, axis=1, keepdims=True)
            normals[curved] = n
        inside = self._edge_distance(p, face) >= self.inset
        for f in np.unique(face):
            guard = self._guards.get(int(f))
            if guard is not None:
                rows = np.flatnonzero(face == f)
                _, nearest = guard[0].query(p[rows])
                inside[rows] &= guard[1][nearest]
        return p, normals, inside & np.isfinite(normals).all(axis=1)


@dataclass(frozen=True)
class RefineOutcome:
    """Refined layouts, one row per layout given.

    Attributes
    ----------
    points, normals : (K, m, 3) float
        Refined contacts (the given ones where nothing improved).
    face_id : (K, m) int
        Faces of the contacts (unchanged by refinement).
    p_start, p : (K,) float
        p before and after.
    iterations : (K,) int
        Rounds that lowered p.
    evaluated : int
        Layouts scored by the line searches (LP solves).
    converged : (K,) bool
        True where the step shrank below ``min_step`` (no improving move left at that scale),
        False where ``iterations`` ran out first.
    history : (h, 2) float
        (layouts scored so far, best p so far) after each round.
    """

    points: np.ndarray
    normals: np.ndarray
    face_id: np.ndarray
    p_start: np.ndarray
    p: np.ndarray
    iterations: np.ndarray
    evaluated: int
    converged: np.ndarray
    history: np.ndarray


def _objective(batch) -> np.ndarray:
    """p where it measures closure (full rank), +inf elsewhere."""
    p = np.asarray(batch.p, dtype=float)
    full = (np.asarray(batch.rank) == 6) & np.isfinite(p)
    return np.where(full, p, np.inf)


def _tangents(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (..., 3) orthogonal to each normal and to each other."""
    axis = np.eye(3)[np.argmin(np.abs(normals), axis=-1)]
    e1 = np.cross(normals, axis)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    return e1, np.cross(normals, e1)


def _surface_gradient(surface: FaceSurface, points, normals, face_id, gradient, centroid, length,
                      mu, cone_sides, h) -> np.ndarray:
    """The gradient of p along each contact's tangent plane, and the centroid's Jacobian.

    Returns the gradient (k, m, 3) (zero where undefined), d w_c / d(surface coordinates)
    (k, 6, m, 2), the centroid w_c (k, 6), and the tangents e1, e2 (k, m, 3) of the coordinates.
    """
    k, m, _ = points.shape
    sides = 1 if mu == 0 else cone_sides
    e1, e2 = _tangents(normals)
    # one surface step of length h along each tangent, for every contact: (k, m, 2, 3)
    trial = points[:, :, None, :] + h * np.stack([e1, e2], axis=2)
    moved, moved_n, ok = surface.project(trial.reshape(-1, 3), np.repeat(face_id.reshape(-1), 2))
    moved = moved.reshape(k, m, 2, 3)
    moved_n = moved_n.reshape(k, m, 2, 3)
    ok = ok.reshape(k, m, 2)
    # the primitive wrenches of each contact alone, moments about the layout's reference
    ref = np.broadcast_to(centroid[:, None, None, :], (k, m, 2, 3))
    lng = np.broadcast_to(length[:, None, None], (k, m, 2))
    safe_n = np.where(np.isfinite(moved_n), moved_n, normals[:, :, None, :])
    w1 = primitive_wrenches(moved[..., None, :], safe_n[..., None, :], mu=mu, cone_sides=cone_sides,
                            reference=ref, length=lng)                    # (k, m, 2, 6, sides)
    w0 = primitive_wrenches(points[..., None, :], normals[..., None, :], mu=mu, cone_sides=cone_sides,
                            reference=centroid[:, None, :], length=length[:, None])  # (k, m, 6, sides)
    g = gradient.reshape(k, 6, m, sides).transpose(0, 2, 1, 3)            # (k, m, 6, sides)
    dist = np.linalg.norm(moved - points[:, :, None, :], axis=-1)          # actual step on the surface
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.einsum("kmcs,kmdcs->kmd", g, w1 - w0[:, :, None]) / dist
    slope = np.where(ok & (dist > 0) & np.isfinite(slope), slope, 0.0)
    # d w_c / d(surface coordinates): the mean of the wrenches' change, (k, 6, m, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        dwc = (w1 - w0[:, :, None]).sum(axis=-1) / (m * sides) / dist[..., None]   # (k, m, 2, 6)
    dwc = np.where((ok & (dist > 0))[..., None] & np.isfinite(dwc), dwc, 0.0)
    w_c = w0.sum(axis=(1, 3)) / (m * sides)                                           # (k, 6)
    return slope[..., 0, None] * e1 + slope[..., 1, None] * e2, dwc.transpose(0, 3, 1, 2), w_c, e1, e2


def refine_layouts(surface: FaceSurface, points, normals, face_id, *, mu: float, cone_sides: int,
                   closure_config, step: float, min_step: float, iterations: int = 40,
                   p_floor: float = 0.0, seed: int = 0, first_index: int = 0) -> RefineOutcome:
    """Move every contact of K layouts over its face to lower p (eq. 37 of the paper).

    Why one long function: one vectorised loop over rounds; its step control, acceptance test and
    stopping rule share the K layouts' state arrays.

    Parameters
    ----------
    surface : FaceSurface
    points, normals : (K, m, 3) float
        Starting contacts on the surface (unit inward normals).
    face_id : (K, m) int
        The face of each contact; contacts stay on it.
    mu, cone_sides : float, int
        The friction model of the study.
    closure_config : ClosureConfig
    step : float
        First (and largest) distance the most-moved contact travels in a step (length units).
    min_step : float
        Refinement of a layout stops when its step falls below this (length units).
    iterations : int
        At most this many rounds per layout.
    p_floor : float
        A layout whose p is at or below this is not refined further.
    seed : int
        Seed of the random joint moves (the result is deterministic for a given seed).
    first_index : int
        Index of the first layout in a larger list: layout k's random moves are seeded by
        (seed, first_index + k), so refining a list in pieces (in parallel) gives the same result.

    Returns
    -------
    RefineOutcome
    """
    P = np.array(points, dtype=np.float64)
    N = np.array(normals, dtype=np.float64)
    F = np.asarray(face_id, dtype=np.int64)
    K, m, _ = P.shape
    cc = closure_config
    p = _objective(ray_shooting_batch(P, N, mu=mu, cone_sides=cone_sides, config=cc)) if K else np.zeros(0)
    p_start = p.copy()
    steps = np.full(K, float(step))
    rounds = np.zeros(K, dtype=np.int64)
    evaluated = K
    history = [(evaluated, float(np.min(p)) if K else np.inf)]
    h = 1e-3 * float(min_step) if min_step > 0 else 1e-9
    rngs = [np.random.default_rng([seed, first_index + k]) for k in range(K)]
    for _ in range(int(iterations)):
        active = np.flatnonzero((steps >= min_step) & np.isfinite(p) & (p > p_floor))
        if len(active) == 0:
            break
        _, grad, centroid, length = ray_shooting_gradient(P[active], N[active], mu=mu, cone_sides=cone_sides,
                                                          config=cc)
        evaluated += len(active)
        G, J, w_c, e1, e2 = _surface_gradient(surface, P[active], N[active], F[active], np.nan_to_num(grad),
                                              centroid, length, mu, cone_sides, h)
        moves = [np.concatenate([_moves(G[j], N[k], steps[k], rngs[k]),
                                 _centroid_moves(J[j], w_c[j], e1[j], e2[j], steps[k])])
                 for j, k in enumerate(active)]
        owner = np.repeat(active, [len(mv) for mv in moves])
        trial = P[owner] + np.concatenate(moves)                              # (t, m, 3)
        tp, tn, ok = surface.project(trial.reshape(-1, 3), F[owner].reshape(-1))
        ok = ok.reshape(-1, m).all(axis=1)
        tp, tn, owner = tp.reshape(-1, m, 3)[ok], tn.reshape(-1, m, 3)[ok], owner[ok]
        improved = np.zeros(K, dtype=bool)
        if len(tp):
            value = _objective(ray_shooting_batch(tp, tn, mu=mu, cone_sides=cone_sides, config=cc))
            evaluated += len(tp)
            for k in np.unique(owner):
                rows = np.flatnonzero(owner == k)
                best = rows[np.argmin(value[rows])]
                if value[best] < p[k] - 1e-12 * max(1.0, p[k]):
                    P[k], N[k], p[k] = tp[best], tn[best], value[best]
                    improved[k] = True
        grow = improved[active]
        steps[active[grow]] = np.minimum(2.0 * steps[active[grow]], step)
        steps[active[~grow]] *= 0.25
        rounds[active[grow]] += 1
        history.append((evaluated, float(np.min(p))))
    converged = (steps < min_step) | (p <= p_floor) | ~np.isfinite(p)
    return RefineOutcome(points=P, normals=N, face_id=F, p_start=p_start, p=p, iterations=rounds,
                         evaluated=evaluated, converged=converged, history=np.asarray(history, dtype=float))


def _moves(gradient: np.ndarray, normals: np.ndarray, step: float, rng: np.random.Generator) -> np.ndarray:
    """Trial displacements (t, m, 3) of one layout: a line search along -gradient, pattern moves
    of one contact at a time, and a few seeded random moves of all contacts together."""
    m = len(gradient)
    moves = []
    e1, e2 = _tangents(normals)
    for _ in range(_RANDOM_MOVES):
        a = rng.normal(size=(m, 2))
        a /= np.max(np.linalg.norm(a, axis=1))
        moves.append(step * (a[:, :1] * e1 + a[:, 1:] * e2))
    size = np.linalg.norm(gradient, axis=1)
    if size.max() > 0:
        direction = -gradient / size.max()
        moves.extend(frac * step * direction for frac in _LINE_FRACTIONS)
    # one contact at a time: along its own gradient and along its tangent axes
    for i in range(m):
        axes = [e1[i], -e1[i], e2[i], -e2[i]]
        if size[i] > 0:
            axes.insert(0, -gradient[i] / size[i])
        for a in axes:
            move = np.zeros((m, 3))
            move[i] = step * a
            moves.append(move)
    return np.stack(moves)


def _centroid_moves(jacobian: np.ndarray, w_c: np.ndarray, e1: np.ndarray, e2: np.ndarray,
                    step: float) -> np.ndarray:
    """Gauss-Newton moves (t, m, 3) towards w_c = 0, where p = 0 (damped, at most ``step`` long).

    p falls to 0 exactly when the centroid of the primitive wrenches reaches the origin; near
    there p's kinks stall first-order moves, while the centroid is a smooth function of the
    contacts' positions that a Gauss-Newton step drives to zero.
    """
    m = e1.shape[0]
    A = jacobian.reshape(6, 2 * m)
    moves = []
    scale = np.linalg.norm(A, 2) if A.size else 0.0
    if scale == 0 or not np.isfinite(scale):
        return np.zeros((0, m, 3))
    for damping in _DAMPING:
        # Levenberg-Marquardt: (A^T A + (d s)^2 I) x = -A^T w_c
        lhs = A.T @ A + (damping * scale) ** 2 * np.eye(2 * m)
        x = np.linalg.solve(lhs, -A.T @ w_c).reshape(m, 2)
        move = x[:, :1] * e1 + x[:, 1:] * e2
        longest = np.max(np.linalg.norm(move, axis=1))
        if longest > step:
            move *= step / longest
        moves.append(move)
    return np.stack(moves)
