"""Placement tolerance: how far every contact may stray on its face with force closure kept.

Certificate. Take the primitive wrenches with moments about the contacts' centroid c over their
RMS spread L (:func:`fixturekit.wrenches.conditioned_wrenches`; force closure does not depend on
this linear map, and it is held fixed while the contacts move). The layout is force closure iff
the origin is inside the convex hull of the primitive wrenches; the Ferrari-Canny margin ``eps``
(:func:`fixturekit.wrenches.wrench_margin`) is the radius of the largest ball about the origin
inside it, so ``max_j u . w_j >= eps`` for every unit u. If no primitive wrench moves by more
than ``delta < eps``, then ``max_j u . w'_j >= eps - delta > 0`` for every u: the origin is
still inside, force closure is kept.

A contact moving a distance ``r`` over its face moves by ``|dr| <= r`` and its normal turns by at
most ``theta = kappa r`` (kappa the face's largest curvature: 0 planar, 1/R cylindrical and
spherical); its friction cone turns with it (the polygonal cone with the turned frame is inside
the true friction cone, so closure with it implies closure with Coulomb friction). A cone edge
``f`` (``|f| = sqrt(1 + mu^2)``) with arm ``a = r_i - c`` moves, in the conditioned coordinates, by

    |dw| <= |f| r sqrt(kappa^2 + ((1 + |a| kappa) / L)^2)

(force: ``|f' - f| <= theta |f|``; moment: ``a' x f' - a x f = da x f' + a x (f' - f)``), which is
linear in r. The guaranteed radius is therefore ``r = eps / max_i (|f| sqrt(kappa_i^2 +
((1 + |a_i| kappa_i) / L)^2))``: a certified lower bound, not the largest radius.
"""

from __future__ import annotations

import numpy as np

from .wrenches import characteristic_length, wrench_margin

__all__ = ["face_curvature", "placement_tolerance"]


def face_curvature(kind, radius) -> np.ndarray:
    """(F,) the largest curvature of each face: 0 planar, 1/R cylindrical or spherical, NaN otherwise.

    Parameters
    ----------
    kind : (F,) str
        Face kinds of :class:`fixturekit.faces.FaceSet`.
    radius : (F,) float
        Their radii (NaN where undefined).
    """
    kind = np.asarray(kind).astype(str)
    radius = np.asarray(radius, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        curved = np.where(np.isin(kind, ("cylindrical", "spherical")) & (radius > 0), 1.0 / radius, np.nan)
    return np.where(kind == "planar", 0.0, curved)


def placement_tolerance(points, normals, curvature=None, *, mu: float, cone_sides: int = 8) -> np.ndarray:
    """A guaranteed placement radius per layout: every contact anywhere within it keeps closure.

    Parameters
    ----------
    points, normals : (K, m, 3) array_like
        Contacts and unit inward normals of K layouts (length units).
    curvature : (K, m) array_like, optional
        The largest curvature of each contact's face (1 / length; 0 for planar faces, the
        default). NaN (unknown curvature) gives a NaN radius.
    mu, cone_sides : float, int
        As in :func:`fixturekit.ray_shooting_test`.

    Returns
    -------
    (K,) float
        The radius (length units): 0 for layouts that are not force closure, NaN where a face's
        curvature is unknown or the wrench hull is not 6-D.
    """
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.ndim != 3 or p.shape[-1] != 3 or n.shape != p.shape:
        raise ValueError(f"points and normals must have the same shape (K, m, 3), got {p.shape} and {n.shape}")
    kappa = np.zeros(p.shape[:2]) if curvature is None else np.asarray(curvature, dtype=float)
    if kappa.shape != p.shape[:2]:
        raise ValueError(f"curvature must have shape {p.shape[:2]}, got {kappa.shape}")
    if len(p) == 0:
        return np.zeros(0)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    eps = wrench_margin(p, n, mu=mu, cone_sides=cone_sides)
    centroid, length = characteristic_length(p)
    length = np.where(length > 0, length, 1.0)
    arm = np.linalg.norm(p - centroid[:, None, :], axis=-1)
    edge = np.sqrt(1.0 + mu**2)
    rate = edge * np.sqrt(kappa**2 + ((1.0 + arm * kappa) / length[:, None]) ** 2)     # (K, m)
    return eps / np.max(rate, axis=1)
