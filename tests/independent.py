"""Independent checks the tests use to re-verify results, sharing no code with fixturekit.

* :func:`qhull_closure`: force closure and p from the facets of conv(W) (scipy's qhull), not from
  an LP: the origin is interior iff every facet offset is strictly negative, and
  p = gauge of (conv W - w_c) at -w_c = max over facets of a.(-w_c) / b.
* :func:`axis_clear`: a fixel's approach axis is free of the part, by trimesh ray casts.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The documented contact frame: o along n x e (e the coordinate axis least aligned with n),
    t = n x o. p depends on the tangents only through the polygonal cone's phase, so comparing p
    with fixturekit needs the same convention (not the same code)."""
    n = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    e = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
    o = np.cross(n, e)
    o /= np.linalg.norm(o, axis=-1, keepdims=True)
    t = np.cross(n, o)
    return o, t


def wrenches(points, normals, mu, sides, tangents=None):
    """Primitive wrenches (6, m*n), moments about the contacts' centroid / RMS radius."""
    points = np.asarray(points, float)
    n = np.asarray(normals, float)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    o, t = frames(n) if tangents is None else tangents
    if mu == 0:
        forces = n[:, None, :]
    else:
        ang = 2 * np.pi * np.arange(1, sides + 1) / sides
        forces = n[:, None] + mu * (np.cos(ang)[:, None, None] * o[None] + np.sin(ang)[:, None, None] * t[None]).transpose(1, 0, 2)
    c = points.mean(axis=0)
    r = points - c
    scale = np.sqrt((r ** 2).sum(axis=1).mean()) or 1.0
    moments = np.cross(r[:, None, :], forces) / scale
    return np.concatenate([forces, moments], axis=2).reshape(-1, 6).T


def qhull_closure(points, normals, mu=0.3, sides=8, tangents=None, tol=1e-9):
    """(force_closure, p) from the hull's facets; p is None when the hull is below 6-D."""
    W = wrenches(points, normals, mu, sides, tangents)
    wc = W.mean(axis=1)
    T = W - wc[:, None]
    s = np.linalg.svd(T, compute_uv=False)
    if s[-1] <= 1e-9 * s[0]:
        return False, None
    try:
        hull = ConvexHull(T.T)
    except QhullError:
        return False, None
    a, b = hull.equations[:, :6], -hull.equations[:, 6]  # a.x <= b on conv(W) - w_c
    p = float(np.max(a @ (-wc) / b))
    return p < 1 - 1e-6, p


def axis_clear(mesh, point, outward, length, offset):
    """True when a ray from just outside ``point`` along ``outward`` meets nothing within ``length``."""
    origin = np.asarray(point, float) + offset * np.asarray(outward, float)
    locs, _, _ = mesh.ray.intersects_location([origin], [outward], multiple_hits=True)
    if len(locs) == 0:
        return True
    return bool(np.min(np.linalg.norm(locs - origin, axis=1)) > length)
