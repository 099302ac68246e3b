"""Candidate contacts: :func:`sample_candidates`, :class:`CandidateSet` and keep-free selectors.

Every usable face gets points spread over it at about ``candidates.spacing``, at least
``contact_radius(fixel) + candidates.inset_margin`` from the face's boundary (the tip radius of a
pin, the pad radius of a rest or clamp: :func:`fixturekit.fixels.contact_radius`; so that a
fixel's tip or pad lies wholly on one smooth face), at most ``candidates.max_per_face`` of them. Each point comes
with the unit normal pointing INTO the material, as the force-closure test wants it.

Which faces are usable
    Faces of at least ``faces.min_area_fraction`` of the part's area, not kept free
    (``candidates.keep_free``). Faces of kind 'other' (smooth, but no plane, cylinder, cone or
    sphere fits them: the jar of the paper's Example 2, free-form blends) are used when
    ``candidates.other_faces`` is true, the default: they are smooth by construction (no edge
    inside them is sharper than ``faces.dihedral_deg``), their normals come from the face's own
    vertex normals, and the area threshold keeps out the small patches (fillet corners) whose
    normals would be least reliable. Set it false to contact only fitted surfaces.

How points are placed
    A dense, seeded random sample of the face (area-weighted over its triangles) is cut back to
    the points at least the inset from the face's boundary, then thinned by farthest-point
    sampling, starting from the point nearest the face's centroid, until the next point would lie
    closer than ``spacing`` to one already chosen or ``max_per_face`` are chosen. The random
    stream of a face depends only on ``config.seed`` and the face id, so the candidates of one
    face do not change when another face's settings do.

Normals
    Planar faces use the fitted plane's normal. On curved faces the normal is interpolated
    (barycentrically) from vertex normals computed only from the face's own triangles, weighted
    by their corner angles, so it approximates the true surface rather than a facet and is never
    blended across a sharp edge into a neighbouring face.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import trimesh

from ..access.fixels import contact_radius
from ..config import SIDES, StudyConfig, parse_face_selector, resolve_lengths
from ..errors import ConfigError
from ..io.part import Part
from .faces import FaceSet

__all__ = [
    "KEEP_FREE_ANGLE_DEG",
    "CandidateSet",
    "face_vertex_normals",
    "face_widths",
    "keep_free_faces",
    "sample_candidates",
]

log = logging.getLogger(__name__)

#: a direction selector ("+z") picks the planar faces whose outward normal lies within this many
#: degrees of the axis
KEEP_FREE_ANGLE_DEG = 5.0

#: dense samples per spacing^2 of face area before thinning, and their bounds per face
DENSE_PER_SPACING2 = 24.0
MIN_DENSE, MAX_DENSE = 64, 4096

#: boundary distances are computed this many point-segment pairs at a time (memory bound)
_CHUNK = 2_000_000


@dataclass(frozen=True, eq=False)
class CandidateSet:
    """Candidate contact points, one row each.

    Attributes
    ----------
    points : (n, 3) float
        On the part's surface (units).
    normals : (n, 3) float
        Unit normals pointing INTO the material (what the closure test uses).
    face_id : (n,) int
        The face each point lies on.
    spacing : float
        Target spacing used (units).
    inset : float
        Least distance from every point to its face's boundary (units).
    usable : (F,) bool
        Faces that could receive candidates (size, kind and keep-free rules); a usable face may
        still get none when it is narrower than twice the inset.
    """

    points: np.ndarray
    normals: np.ndarray
    face_id: np.ndarray
    spacing: float
    inset: float
    usable: np.ndarray

    def __len__(self) -> int:
        return len(self.face_id)

    def per_face(self) -> np.ndarray:
        """(F,) int: the number of candidates on each face."""
        return np.bincount(self.face_id, minlength=len(self.usable))


def keep_free_faces(faces: FaceSet, selectors: tuple[str, ...] | list[str],
                    *, angle_deg: float = KEEP_FREE_ANGLE_DEG) -> np.ndarray:
    """The face ids named by keep-free selectors.

    Parameters
    ----------
    faces : FaceSet
    selectors : sequence of str
        Face ids ("12") or outward-normal directions ("+x", "-x", "+y", "-y", "+z", "-z"); a
        direction names every planar face whose outward normal is within ``angle_deg`` of it.
    angle_deg : float
        Angular tolerance of direction selectors, degrees.

    Returns
    -------
    (k,) int
        Sorted, unique face ids.

    Raises
    ------
    ConfigError
        An unknown selector or a face id the part does not have, named in the message.
    """
    if not isinstance(faces, FaceSet):
        raise TypeError(f"faces must be a FaceSet (from segment_faces), got {type(faces).__name__}")
    if isinstance(selectors, str):
        selectors = (selectors,)
    chosen: list[np.ndarray] = []
    cos_tol = np.cos(np.radians(angle_deg))
    for selector in selectors:
        face = parse_face_selector(selector)
        if isinstance(face, int):
            if face >= len(faces):
                raise ConfigError(f"candidates.keep_free: face id {face} does not exist "
                                  f"(the part has faces 0 to {len(faces) - 1})")
            chosen.append(np.array([face]))
        else:
            with np.errstate(invalid="ignore"):
                hit = faces.normal @ np.array(SIDES[face], dtype=np.float64) >= cos_tol
            chosen.append(np.flatnonzero(hit & (faces.kind == "planar")))
    if not chosen:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.concatenate(chosen)).astype(np.int64)


def sample_candidates(part: Part, faces: FaceSet, config: StudyConfig | None = None, *,
                      kept_free: np.ndarray | None = None) -> CandidateSet:
    """Candidate contacts on the usable faces of a part.

    Why one long function: the face-by-face spacing, inset and thinning rules read as one
    recipe over the same per-face arrays, in the order they apply.

    Parameters
    ----------
    part : Part
    faces : FaceSet
        ``segment_faces(part, ...)``.
    config : StudyConfig or None
        Uses ``candidates.*``, ``faces.min_area_fraction``, ``fixel.kind``, ``fixel.tip_radius``
        or ``fixel.pad_radius``, and ``seed``. Lengths left relative (None) are resolved against
        ``part.diagonal`` (a configuration already resolved is used as it is, at no cost).
    kept_free : (k,) int, optional
        The faces kept free, when the caller already has ``keep_free_faces(faces,
        config.candidates.keep_free)``; None computes them from the selectors.

    Returns
    -------
    CandidateSet
    """
    if not isinstance(part, Part):
        raise TypeError(f"part must be a Part (from load_part), got {type(part).__name__}")
    if not isinstance(faces, FaceSet):
        raise TypeError(f"faces must be a FaceSet (from segment_faces), got {type(faces).__name__}")
    if len(faces.triangle_face) != len(part.mesh.faces):
        raise ConfigError("faces were segmented from a different part (triangle counts differ)")
    if config is None:
        config = StudyConfig(units=part.units)
    if not isinstance(config, StudyConfig):
        raise ConfigError(f"config must be a StudyConfig or None, got {type(config).__name__}")
    config = resolve_lengths(config, part.diagonal)
    cand = config.candidates
    spacing = float(cand.spacing)
    inset = contact_radius(config.fixel) + float(cand.inset_margin)
    if kept_free is None:
        kept_free = keep_free_faces(faces, cand.keep_free)
    else:
        kept_free = np.asarray(kept_free)
        if kept_free.ndim != 1 or (kept_free.size and (not np.issubdtype(kept_free.dtype, np.integer)
                                                       or kept_free.min() < 0 or kept_free.max() >= len(faces))):
            raise ConfigError(f"kept_free must be a 1-D array of face ids from 0 to {len(faces) - 1}")

    usable = (faces.area >= config.faces.min_area_fraction * part.area) & (faces.area > 0)
    if not cand.other_faces:
        usable &= faces.kind != "other"
    usable[kept_free] = False

    mesh = part.mesh
    corner_normals = face_vertex_normals(mesh, faces.triangle_face)
    triangles = np.asarray(mesh.triangles, dtype=np.float64)
    tri_area = np.asarray(mesh.area_faces, dtype=np.float64)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    order = np.argsort(faces.triangle_face, kind="stable")
    start = np.searchsorted(faces.triangle_face[order], np.arange(len(faces) + 1))

    points, normals, face_ids = [], [], []
    # one face at a time: faces need different sample counts, and they are few
    for f in np.flatnonzero(usable):
        tris = order[start[f]:start[f + 1]]
        rng = np.random.default_rng([config.seed, int(f)])
        spacing_f = _face_spacing(faces, f, tris, triangles, corner_normals, spacing, cand)
        n_dense = int(np.clip(np.ceil(DENSE_PER_SPACING2 * faces.area[f] / spacing_f**2), MIN_DENSE, MAX_DENSE))
        weights = tri_area[tris] / tri_area[tris].sum()
        pick = tris[rng.choice(len(tris), size=n_dense, p=weights)]
        bary = _uniform_barycentric(rng, n_dense)
        p = np.einsum("ij,ijk->ik", bary, triangles[pick])
        segments = vertices[faces.boundary[f]]
        far = _distance_to_segments(p, segments) >= inset if len(segments) else np.ones(len(p), bool)
        if not far.any():
            continue
        p, pick, bary = p[far], pick[far], bary[far]
        chosen = _farthest_points(p, faces.centroid[f], spacing_f, cand.max_per_face)
        if faces.kind[f] == "planar":
            n = np.repeat(-faces.normal[f][None], len(chosen), axis=0)
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                n = -np.einsum("ij,ijk->ik", bary[chosen], corner_normals[pick[chosen]])
                n /= np.linalg.norm(n, axis=1, keepdims=True)
            # a normal that cancels out (opposite corner normals) is no contact normal: drop it
            defined = np.isfinite(n).all(axis=1)
            chosen, n = chosen[defined], n[defined]
        points.append(p[chosen])
        normals.append(n)
        face_ids.append(np.full(len(chosen), f, dtype=np.int64))

    if part.revolution is not None:
        ring = _ring_candidates(part, faces, usable, corner_normals, inset, spacing)
        if ring is not None:
            points.append(ring[0])
            normals.append(ring[1])
            face_ids.append(ring[2])
    if points:
        out = (np.concatenate(points), np.concatenate(normals), np.concatenate(face_ids))
    else:
        out = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int64))
    for arr in (*out, usable):
        arr.flags.writeable = False
    result = CandidateSet(points=out[0], normals=out[1], face_id=out[2], spacing=spacing, inset=inset,
                          usable=usable)
    log.debug("%s: %d candidates on %d of %d faces", part.name, len(result),
             len(np.unique(result.face_id)), len(faces))
    return result


#: a body of revolution's round side gets candidates on rings this many degrees apart around
#: its axis, at most this many rings (the widest first), where its normal is within this angle of
#: square to the axis
_RING_STEP_DEG, _RINGS, _RING_SQUARE_DEG = 15.0, 3, 5.0


def _ring_candidates(part: Part, faces: FaceSet, usable: np.ndarray, corner_normals: np.ndarray, inset: float,
                     spacing: float):
    """Candidates around a body of revolution's round side: (points, inward normals, face ids) or None.

    A turned part is located by a V on its round side (two stops 90 degrees apart at one height,
    :mod:`fixturekit.planning.schemes`); the spread samples of a face rarely give such pairs, so
    the rings where the side is square to the axis (a cylinder, a barrel's widest girth) get a
    candidate every ``_RING_STEP_DEG``, on the surface hit by a ray towards the axis.
    """
    c, a = part.revolution
    mesh = part.mesh
    tri_n = np.asarray(mesh.face_normals, dtype=float)
    square = np.abs(tri_n @ a) <= np.sin(np.radians(_RING_SQUARE_DEG))
    square &= usable[faces.triangle_face]
    if not square.any():
        return None
    corners = np.asarray(mesh.triangles, dtype=float)[square] - c          # (t, 3, 3)
    height = corners @ a                                                    # (t, 3)
    radius = np.linalg.norm(corners - height[..., None] * a, axis=2).max(axis=1)
    lo, hi = height.min(axis=1), height.max(axis=1)
    # bands: the square triangles of one radius (within a fiftieth of the spacing: a faceted
    # side's triangles share their corners' radius), widest first; their rings spread evenly
    # over each band's height, whatever its triangles
    rings: list[float] = []
    todo = np.ones(len(radius), dtype=bool)
    while todo.any() and len(rings) < _RINGS:
        widest = float(radius[todo].max())
        band = todo & (np.abs(radius - widest) <= spacing / 50.0)
        todo &= ~band
        b_lo, b_hi = float(lo[band].min()), float(hi[band].max())
        n = int(min(_RINGS - len(rings), max(1, np.floor((b_hi - b_lo) / spacing))))
        rings += [b_lo + (k + 0.5) * (b_hi - b_lo) / n for k in range(n)]
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    turns = np.radians(np.arange(0.0, 360.0, _RING_STEP_DEG))
    spokes = np.cos(turns)[:, None] * u + np.sin(turns)[:, None] * v         # (t, 3) outward
    far = 2.0 * float(np.max(np.linalg.norm(np.asarray(mesh.vertices) - c, axis=1))) + spacing
    out_p, out_n, out_f = [], [], []
    for h in rings:
        origins = c + h * a + far * spokes
        hits, rays, tris = mesh.ray.intersects_location(origins, -spokes, multiple_hits=False)
        for hit, ray, tri in zip(hits, rays, tris, strict=True):
            f = int(faces.triangle_face[tri])
            if not usable[f]:
                continue
            segments = np.asarray(mesh.vertices)[faces.boundary[f]]
            if len(segments) and _distance_to_segments(hit[None], segments)[0] < inset:
                continue
            bary = trimesh.triangles.points_to_barycentric(mesh.triangles[[tri]], hit[None])[0]
            n = -(bary @ corner_normals[tri]) if faces.kind[f] != "planar" else np.asarray(faces.normal[f], float) * -1
            norm = float(np.linalg.norm(n))
            if not np.isfinite(norm) or norm == 0 or float(n / norm @ spokes[ray]) > -np.cos(np.radians(_RING_SQUARE_DEG)):
                continue
            out_p.append(hit)
            out_n.append(n / norm)
            out_f.append(f)
    if not out_p:
        return None
    return np.array(out_p), np.array(out_n), np.array(out_f, dtype=np.int64)


def face_widths(part: Part, faces: FaceSet, face_ids: np.ndarray, *, seed: int = 0) -> np.ndarray:
    """(k,) how wide each face is: twice the largest distance from a point of it to its boundary.

    A face gets candidates only where it is at least the inset (``contact_radius + inset_margin``)
    from its boundary, so a face narrower than twice the inset gets none: this is the width to
    compare (a strip's width, a disc's diameter). Estimated from :data:`MAX_DENSE` seeded samples
    of the face (a slight underestimate); part units.
    """
    face_ids = np.asarray(face_ids, dtype=np.int64)
    out = np.zeros(len(face_ids))
    triangles = np.asarray(part.mesh.triangles, dtype=np.float64)
    vertices = np.asarray(part.mesh.vertices, dtype=np.float64)
    tri_area = np.asarray(part.mesh.area_faces, dtype=np.float64)
    for i, f in enumerate(face_ids):
        tris = np.flatnonzero(faces.triangle_face == f)
        segments = vertices[faces.boundary[f]]
        if len(tris) == 0 or tri_area[tris].sum() <= 0:
            continue
        if len(segments) == 0:  # a closed face (a sphere): no boundary limits the inset
            out[i] = np.inf
            continue
        rng = np.random.default_rng([seed, int(f)])
        pick = tris[rng.choice(len(tris), size=MAX_DENSE, p=tri_area[tris] / tri_area[tris].sum())]
        p = np.einsum("ij,ijk->ik", _uniform_barycentric(rng, MAX_DENSE), triangles[pick])
        out[i] = 2.0 * float(_distance_to_segments(p, segments).max())
    return out


def face_vertex_normals(mesh: trimesh.Trimesh, triangle_face: np.ndarray) -> np.ndarray:
    """Per-face vertex normals at every triangle corner.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    triangle_face : (n_tri,) int
        Face id of every triangle.

    Returns
    -------
    (n_tri, 3, 3) float
        ``[t, k]`` is the outward unit normal at corner ``k`` of triangle ``t``: the corner-angle
        weighted mean of the normals of the triangles of the SAME face around that vertex.
    """
    n_tri = len(mesh.faces)
    n_vert = len(mesh.vertices)
    keys = triangle_face.repeat(3) * n_vert + mesh.faces.reshape(-1)
    unique, inverse = np.unique(keys, return_inverse=True)
    weighted = np.asarray(mesh.face_normals).repeat(3, axis=0) * np.asarray(mesh.face_angles).reshape(-1, 1)
    sums = np.stack([np.bincount(inverse.reshape(-1), weights=weighted[:, j], minlength=len(unique))
                     for j in range(3)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        sums /= np.linalg.norm(sums, axis=1, keepdims=True)
    return sums[inverse.reshape(-1)].reshape(n_tri, 3, 3)


def _face_spacing(faces: FaceSet, f: int, tris: np.ndarray, triangles: np.ndarray, corner_normals: np.ndarray,
                  spacing: float, cand) -> float:
    """The spacing of one face's candidates: ``spacing``, made finer on small and on curved faces.

    A face gets room for at least ``candidates.min_per_face`` points (spacing at most
    sqrt(area / min_per_face)), and on a curved face neighbouring candidates' normals differ by at
    most ``candidates.max_angle_deg`` (spacing at most that angle times the radius of curvature:
    the fitted radius of a cylinder or sphere, else the smallest radius the face's own vertex
    normals show over its triangles).
    """
    s = min(spacing, math.sqrt(faces.area[f] / cand.min_per_face))
    if faces.kind[f] == "planar":
        return s
    angle = math.radians(cand.max_angle_deg)
    radius = float(faces.radius[f]) if np.isfinite(faces.radius[f]) else np.nan
    if not np.isfinite(radius):
        # curvature seen by the face's own normals: corner-normal turn over the triangle's size
        n = corner_normals[tris]
        turn = np.arccos(np.clip(np.einsum("tij,tkj->tik", n, n).min(axis=(1, 2)), -1.0, 1.0))
        size = np.linalg.norm(triangles[tris] - triangles[tris].mean(axis=1, keepdims=True), axis=2).max(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            curvature = np.where(size > 0, turn / (2 * size), 0.0)
        kappa = float(np.nanpercentile(curvature, 90)) if len(curvature) else 0.0
        radius = 1.0 / kappa if kappa > 0 else np.inf
    return min(s, angle * radius) if np.isfinite(radius) and radius > 0 else s


def _uniform_barycentric(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) barycentric coordinates uniform over a triangle."""
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return np.column_stack([1 - u - v, u, v])


def _distance_to_segments(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(n,) least distance from each of (n, 3) points to (s, 2, 3) segments."""
    a, d = segments[:, 0], segments[:, 1] - segments[:, 0]
    dd = np.einsum("ij,ij->i", d, d)
    dd = np.where(dd > 0, dd, 1.0)
    out = np.empty(len(points))
    step = max(1, _CHUNK // max(len(segments), 1))
    for i in range(0, len(points), step):
        rel = points[i:i + step, None, :] - a[None]
        t = np.clip(np.einsum("ijk,jk->ij", rel, d) / dd, 0.0, 1.0)
        gap = rel - t[:, :, None] * d[None]
        out[i:i + step] = np.sqrt(np.einsum("ijk,ijk->ij", gap, gap).min(axis=1))
    return out


def _farthest_points(points: np.ndarray, centre: np.ndarray, spacing: float, limit: int) -> np.ndarray:
    """Indices of up to ``limit`` points, each at least ``spacing`` from those before it."""
    first = int(np.argmin(np.linalg.norm(points - centre, axis=1)))
    chosen = [first]
    gap = np.linalg.norm(points - points[first], axis=1)
    while len(chosen) < limit:
        nxt = int(np.argmax(gap))
        if gap[nxt] < spacing:
            break
        chosen.append(nxt)
        gap = np.minimum(gap, np.linalg.norm(points - points[nxt], axis=1))
    return np.array(chosen, dtype=np.int64)
