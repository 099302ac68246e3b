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


def _cone_forces(normals, mu, sides):
    """(m, k, 3) the cone edges in world coordinates (unit normal component), documented frames."""
    n = np.asarray(normals, float)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    if mu == 0:
        return n[:, None, :]
    o, t = frames(n)
    ang = 2 * np.pi * np.arange(sides) / sides
    return n[:, None] + mu * (np.cos(ang)[None, :, None] * o[:, None] + np.sin(ang)[None, :, None] * t[:, None])


def clamp_lp(points, normals, roles, loads, mu=0.3, sides=8, fixed=None):
    """The least total clamp preload holding every load case, by HiGHS on dense matrices built here.

    Moments about the origin, in the loads' own units (no conditioning). With ``fixed`` (c,) the
    clamp preloads are those values and only feasibility is asked: returns (status, total,
    per-case feasible (L,) bool). ``status`` is scipy's (0 optimal, 2 infeasible).
    """
    from scipy.optimize import linprog

    p = np.asarray(points, float)
    roles = np.asarray(roles)
    F = _cone_forces(normals, mu, sides)                      # (m, k, 3)
    m, k, _ = F.shape
    M = np.cross(p[:, None, :], F)                            # moments about the origin
    G = np.concatenate([F, M], axis=2).reshape(m * k, 6).T    # (6, m k)
    clamps = np.flatnonzero(roles == "clamp")
    loads = np.atleast_2d(np.asarray(loads, float))
    if fixed is not None:
        ok = []
        for w in loads:
            A = [G]
            b = [-w]
            for j, c in enumerate(clamps):
                row = np.zeros(m * k)
                row[c * k:(c + 1) * k] = 1
                A.append(row[None])
                b.append([fixed[j]])
            res = linprog(np.zeros(m * k), A_eq=np.vstack(A), b_eq=np.concatenate(b), bounds=(0, None),
                          method="highs")
            ok.append(res.status == 0)
        return None, float(np.sum(fixed)), np.array(ok)
    L = len(loads)
    nv = L * m * k + len(clamps)
    A, b = [], []
    for case, w in enumerate(loads):
        block = np.zeros((6, nv))
        block[:, case * m * k:(case + 1) * m * k] = G
        A.append(block)
        b.append(-w)
        for j, c in enumerate(clamps):
            row = np.zeros(nv)
            row[case * m * k + c * k: case * m * k + (c + 1) * k] = 1
            row[L * m * k + j] = -1
            A.append(row[None])
            b.append([0.0])
    cost = np.concatenate([np.zeros(L * m * k), np.ones(len(clamps))])
    res = linprog(cost, A_eq=np.vstack(A), b_eq=np.concatenate(b), bounds=(0, None), method="highs")
    return res.status, (float(res.fun) if res.status == 0 else float("inf")), None


def locator_rank(points, normals):
    """Rank of the locators' Jacobian [n, (r - c) x n / s] by SVD (c the centroid, s the RMS spread),
    singular values below 1e-3 of the largest counted as zero (a motion a locator error of the
    tolerance moves the part along by a thousand tolerances is free in practice)."""
    p = np.asarray(points, float)
    n = np.asarray(normals, float)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    c = p.mean(axis=0)
    s = np.sqrt(((p - c) ** 2).sum(axis=1).mean()) or 1.0
    J = np.concatenate([n, np.cross(p - c, n) / s], axis=1)
    sv = np.linalg.svd(J, compute_uv=False)
    return int(np.sum(sv > 1e-3 * sv[0]))


def files_closed_and_held(points, normals, roles, summary, clamp_forces, mu=0.3, sides=8):
    """From a study's files: (closed, p) of its contacts by qhull, and whether the preloads
    ``clamp_forces`` hold every load case of summary.json's ``loads`` (:func:`clamp_lp`)."""
    closed, p = qhull_closure(points, normals, mu=mu, sides=sides)
    loads = np.array([[*case["force"], *case["moment"]] for case in summary["loads"]])
    _, _, held = clamp_lp(points, normals, roles, loads, mu=mu, sides=sides, fixed=clamp_forces)
    return closed, p, bool(np.all(held))
