"""Refining fixtures: contacts move over their faces towards the least total clamp preload.

The fixture's objective is the clamping LP's optimum (:mod:`fixturekit.fixture.clamping`): the
least total clamp preload, in N, that holds every load case. Its sensitivity to every contact's
position comes from the LP's duals (:func:`~fixturekit.fixture.clamping.clamp_force_gradient`), as
p's comes from the ray-shooting LP's. :func:`refine_fixtures` takes steps against that gradient,
projected onto each contact's face (:class:`~fixturekit.planning.refine.FaceSurface`: on the face,
inset from its edge, away from candidates that failed their access checks), keeps a step only when
the total really falls and the locators still fix the part about as well (their conditioning
kept within ``_CONDITIONING_KEPT`` of the start's; a contact on a curved face keeps its normal
within ``_NORMAL_KEPT_DEG`` of where it started), and grows or halves the step. The
caller checks every refined layout again (closure, access) before it reports it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fixture.clamping import clamp_force_gradient
from ..fixture.locating import locator_conditioning, locator_rank
from .refine import FaceSurface

__all__ = ["ClampRefineOutcome", "refine_fixtures"]

#: a step is kept only when it lowers the total by more than this fraction (LP noise)
_DECREASE_RTOL = 1e-6
#: a step may not make the locators' conditioning worse than this fraction of the start's (a
#: lighter clamping bought with a near-singular locator set is no better fixture)
_CONDITIONING_KEPT = 0.7
#: a contact's normal may turn at most this far (degrees) from its start: on a curved face (a flat
#: side running into its fillets) a datum's locator stays on the flat patch it was put on, where
#: its push direction is the one the scheme chose and an element can push along it
_NORMAL_KEPT_DEG = 5.0


@dataclass(frozen=True)
class ClampRefineOutcome:
    """Refined fixtures, one row per layout given.

    Attributes
    ----------
    points, normals : (K, m, 3) float
    face_id : (K, m) int
    total_start, total : (K,) float
        The least total clamp preload before and after, N (inf: no preloads hold).
    iterations : (K,) int
        Accepted steps.
    evaluated : int
        Clamping LPs solved.
    """

    points: np.ndarray
    normals: np.ndarray
    face_id: np.ndarray
    total_start: np.ndarray
    total: np.ndarray
    iterations: np.ndarray
    evaluated: int


def refine_fixtures(surface: FaceSurface, points, normals, face_id, roles, loads, *, mu: float,
                    cone_sides: int, step: float, min_step: float, iterations: int,
                    symmetry=None) -> ClampRefineOutcome:
    """Move each layout's contacts over their faces to lower its least total clamp preload.

    Parameters
    ----------
    surface : FaceSurface
        Where contacts may stand (a guarded one refuses moves towards failed candidates).
    points, normals : (K, m, 3) float
        Contacts and unit inward normals.
    face_id : (K, m) int
        Each contact's face (contacts stay on it: the datums keep their locators).
    roles : (K, m) str
        "locator" | "clamp".
    loads : (L, 6) float
        Load cases (N; N x length about the origin).
    mu, cone_sides : float, int
    step : float
        The first step: the largest distance a contact moves (length).
    min_step : float
        Stop once the step falls below this (length).
    iterations : int
        At most this many trial steps per layout.
    symmetry : (point, direction), optional
        The part's axis of revolution (``Part.revolution``): the locators must keep the part
        located up to its spin.

    Returns
    -------
    ClampRefineOutcome
    """
    points = np.array(points, dtype=float)
    normals = np.array(normals, dtype=float)
    face_id = np.asarray(face_id, dtype=np.int64)
    roles = np.asarray(roles, dtype=object)
    K = len(points)
    start = np.full(K, np.inf)
    final = np.full(K, np.inf)
    accepted = np.zeros(K, dtype=np.int64)
    evaluated = 0
    for k in range(K):
        x, n, f = points[k], normals[k], face_id[k]
        n_start = n.copy()
        locators = roles[k] == "locator"
        floor = _CONDITIONING_KEPT * float(locator_conditioning(x[locators], n[locators], symmetry))
        total, grad = clamp_force_gradient(x, n, roles[k], loads, mu=mu, cone_sides=cone_sides)
        evaluated += 1
        start[k] = final[k] = total
        if not np.isfinite(total):
            continue
        h = float(step)
        for _ in range(iterations):
            if h < min_step:
                break
            tangent = grad - np.sum(grad * n, axis=1, keepdims=True) * n
            size = float(np.max(np.linalg.norm(tangent, axis=1)))
            if not np.isfinite(size) or size == 0:
                break
            trial, trial_n, ok = surface.project(x - h * tangent / size, f)
            # a contact whose normal would turn too far stays where it is
            ok &= np.sum(trial_n * n_start, axis=1) >= np.cos(np.radians(_NORMAL_KEPT_DEG))
            trial[~ok], trial_n[~ok] = x[~ok], n[~ok]
            if not ok.any() or locator_rank(trial[locators], trial_n[locators], symmetry) != 6 or \
                    locator_conditioning(trial[locators], trial_n[locators], symmetry) < floor:
                h *= 0.5
                continue
            t_total, t_grad = clamp_force_gradient(trial, trial_n, roles[k], loads, mu=mu, cone_sides=cone_sides)
            evaluated += 1
            if np.isfinite(t_total) and t_total < total * (1 - _DECREASE_RTOL):
                x, n, total, grad = trial, trial_n, t_total, t_grad
                accepted[k] += 1
                h *= 1.5
            else:
                h *= 0.5
        points[k], normals[k], final[k] = x, n, total
    return ClampRefineOutcome(points, normals, face_id, start, final, accepted, evaluated)
