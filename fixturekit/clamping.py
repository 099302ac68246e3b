"""Clamp forces for machining loads: the smallest preloads that hold every load case.

A fixture's *locators* are passive: each pushes on the part along its inward normal with whatever
force the balance needs (never pulls), plus Coulomb friction. A *clamp* is active: it presses with
its preload P_c, the same in every load case (a clamp is set once, before the cut), plus friction.
For load wrenches ``w_l`` (force; moment about the part's origin) the linear program is

    min  sum_c P_c
    s.t. for every load case l:  sum_i G_i f_li + w_l = 0,
         f_li in the polyhedral friction cone of contact i (``cone_sides`` edges),
         normal part of f_li = P_c for clamp c, >= 0 for a locator,
         0 <= P_c <= rating_c (when ratings are given).

A load pushed straight into a locator is taken by that locator and needs no clamp force. This is
the second module that imports cvxpy (the first is :mod:`fixturekit.closure`): both are adapters
of that one library, and nothing else imports it.

The LP is solved with moments about the contacts' centroid over their RMS spread and forces over
the largest load force, so its numbers are of order one whatever the units.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from .wrenches import characteristic_length, primitive_wrenches

__all__ = ["ClampingResult", "clamping_forces"]

log = logging.getLogger(__name__)

#: solvers tried in turn (interior point first: no banner on stdout, accurate duals)
_SOLVERS = ("CLARABEL", "HIGHS")
#: a capacity factor at this bound is reported as unbounded (inf)
_CAPACITY_CAP = 1e6
#: a locator force above this fraction of the largest load force "carries" the load
_CARRY_RTOL = 1e-6

ROLES = ("locator", "clamp")


@dataclass(frozen=True)
class ClampingResult:
    """The clamp preloads that hold a set of load cases (:func:`clamping_forces`).

    Attributes
    ----------
    status : str
        "optimal", "infeasible" (no preloads within the ratings hold every load case) or
        "solver_failed".
    holds : bool
        Every load case is balanced with preloads within the ratings.
    clamp_forces : (c,) float
        The preload of each clamp, in the order the clamps appear in ``roles`` (force units; NaN
        unless ``holds``).
    total_clamp_force : float
        Their sum (NaN unless ``holds``).
    locator_forces : (L, l) float
        Each locator's normal force in each load case (NaN unless ``holds``).
    carrying : (L, l) bool
        Which locators carry each load case (normal force above a small fraction of the load).
    capacity : float
        The largest factor t such that t times every load is held with preloads within the ratings
        (NaN without ratings; inf when no clamp force is needed at all; 0 when even a small load is
        not held).
    clamp_index, locator_index : (c,) int, (l,) int
        The positions of the clamps and locators in the input.
    """

    status: str
    holds: bool
    clamp_forces: np.ndarray
    total_clamp_force: float
    locator_forces: np.ndarray
    carrying: np.ndarray
    capacity: float
    clamp_index: np.ndarray
    locator_index: np.ndarray


def _validate(points, normals, roles, loads, mu, cone_sides, ratings):
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f"points must have shape (m, 3), got {p.shape}")
    if n.shape != p.shape:
        raise ValueError(f"normals must have shape {p.shape}, got {n.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise ValueError("points and normals must be finite")
    r = np.asarray(roles, dtype=object)
    if r.shape != (len(p),):
        raise ValueError(f"roles must have shape ({len(p)},), got {r.shape}")
    bad = sorted({str(x) for x in r if x not in ROLES})
    if bad:
        raise ValueError(f"roles must be 'locator' or 'clamp', got {', '.join(map(repr, bad))}")
    w = np.asarray(loads, dtype=float)
    if w.ndim == 1:
        w = w[None]
    if w.ndim != 2 or w.shape[1] != 6 or len(w) == 0:
        raise ValueError(f"loads must have shape (L, 6), got {np.shape(loads)}")
    if not np.all(np.isfinite(w)):
        raise ValueError("loads must be finite")
    if not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"mu must be >= 0, got {mu!r}")
    if mu > 0 and (int(cone_sides) != cone_sides or cone_sides < 3):
        raise ValueError(f"cone_sides must be an integer >= 3, got {cone_sides!r}")
    n_clamps = int(np.sum(r == "clamp"))
    rt = None
    if ratings is not None:
        rt = np.broadcast_to(np.asarray(ratings, dtype=float), (n_clamps,)).copy()
        if not np.all(rt >= 0) or np.any(np.isnan(rt)):
            raise ValueError("ratings must be >= 0 (one per clamp, or one for all)")
    return p, n, r, w, rt


def clamping_forces(points, normals, roles, loads, *, mu: float, cone_sides: int = 8,
                    ratings=None) -> ClampingResult:
    """The smallest clamp preloads that hold every load case, cutting forces going into locators.

    Parameters
    ----------
    points : (m, 3) array_like
        Contact points (length units).
    normals : (m, 3) array_like
        Inward normals (into the material; normalised here).
    roles : (m,) sequence of str
        "locator" or "clamp" per contact.
    loads : (L, 6) array_like
        Load wrenches acting on the part: force (N), then moment about the part's origin
        (N x length unit). A (6,) array is one load case.
    mu : float
        Coulomb friction at every contact (0: frictionless).
    cone_sides : int
        Sides of the polyhedral cone inscribed in each friction cone (the friction force is
        therefore slightly under-estimated, on the safe side).
    ratings : float or (c,) array_like, optional
        The largest preload each clamp can apply (force units). With ratings, ``holds`` requires
        preloads within them and ``capacity`` is computed.

    Returns
    -------
    ClampingResult

    Raises
    ------
    ValueError
        Bad shapes, roles or values, naming the argument.
    """
    p, n, r, w, rt = _validate(points, normals, roles, loads, mu, cone_sides, ratings)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    clamp_idx = np.flatnonzero(r == "clamp")
    loc_idx = np.flatnonzero(r == "locator")
    L = len(w)
    centroid, length = characteristic_length(p[None])
    centroid, length = centroid[0], float(length[0]) or 1.0
    force_scale = float(np.max(np.linalg.norm(w[:, :3], axis=1)))
    moment_scale = float(np.max(np.linalg.norm(w[:, 3:], axis=1))) / length
    scale = max(force_scale, moment_scale) or 1.0
    sides = 1 if mu == 0 else int(cone_sides)
    W = primitive_wrenches(p, n, mu=mu, cone_sides=sides, reference=centroid, length=length)   # (6, m*k)
    # the loads with moments about the centroid over the length, in units of `scale`
    moments = w[:, 3:] - np.cross(centroid, w[:, :3])
    load = np.concatenate([w[:, :3], moments / length], axis=1) / scale                   # (L, 6)
    nan_c = np.full(len(clamp_idx), np.nan)
    nan_l = np.full((L, len(loc_idx)), np.nan)
    rt = None if rt is None else rt / scale
    result = _solve(W, load, len(p), sides, clamp_idx, rt, None)
    if result is None:
        return ClampingResult("solver_failed", False, nan_c, float("nan"), nan_l, np.zeros((L, len(loc_idx)), bool),
                              float("nan"), clamp_idx, loc_idx)
    status, P, normal = result
    capacity = float("nan")
    if rt is not None:
        cap = _solve(W, load, len(p), sides, clamp_idx, rt, _CAPACITY_CAP)
        if cap is not None:
            capacity = float(cap[1]) if cap[0] == "optimal" else 0.0
            if capacity >= _CAPACITY_CAP * (1 - 1e-6):
                capacity = float("inf")
    if status != "optimal":
        return ClampingResult(status, False, nan_c, float("nan"), nan_l, np.zeros((L, len(loc_idx)), bool),
                              capacity, clamp_idx, loc_idx)
    # solver noise below the carrying threshold is zero force
    clamp_forces = np.where(P > _CARRY_RTOL, P, 0.0) * scale
    loc_forces = np.where(normal[:, loc_idx] > _CARRY_RTOL, normal[:, loc_idx], 0.0) * scale
    carrying = loc_forces > 0
    return ClampingResult("optimal", True, clamp_forces, float(np.sum(clamp_forces)), loc_forces, carrying,
                          capacity, clamp_idx, loc_idx)


def _solve(W, load, m, sides, clamp_idx, ratings, cap):
    """Minimum total preload (``cap`` None) or the largest load factor up to ``cap``.

    Returns ``(status, P or t, normal forces (L, m))`` or None when every solver failed.
    """
    L = len(load)
    lam = cp.Variable((L, m * sides), nonneg=True)
    P = cp.Variable(len(clamp_idx), nonneg=True)
    # the normal force of contact i in case l: the sum of its cone-edge coefficients
    S = np.kron(np.eye(m), np.ones((1, sides)))                     # (m, m*k)
    normal = lam @ S.T                                              # (L, m)
    t = cp.Variable(nonneg=True) if cap is not None else None
    cons = []
    target = -load if t is None else None
    for case in range(L):
        rhs = target[case] if t is None else -t * load[case]
        cons.append(W @ lam[case] == rhs)
    if len(clamp_idx):
        cons.append(normal[:, clamp_idx] == np.ones((L, 1)) @ cp.reshape(P, (1, len(clamp_idx)), order="C"))
        if ratings is not None:
            cons.append(P <= ratings)
    if t is not None:
        cons.append(t <= cap)
    objective = cp.Minimize(cp.sum(P)) if t is None else cp.Maximize(t)
    problem = cp.Problem(objective, cons)
    for solver in _SOLVERS:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                problem.solve(solver=solver)
        except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
            log.debug("%s failed on a clamping LP: %s", solver, exc)
            continue
        if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return "infeasible", None, None
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            value = P.value if t is None else t.value
            if value is None:
                continue
            return "optimal", np.asarray(value, dtype=float) if t is None else float(value), \
                np.asarray(normal.value, dtype=float)
    return None
