"""Refine and rescore: the best layouts move on the surface (paper eq. 37), then are checked again.

One step serves the free search and the schemes: :func:`refine_and_rescore` refines layouts given
as contacts with :func:`fixturekit.planning.refine.refine_layouts` (on the study's workers), keeps
those that got better (and, for layouts with roles, whose locators still fix the part), and scores
them again with every check a searched layout had (:func:`~fixturekit.study.evaluate.evaluate_contacts`),
so a refined layout is reported only as what the exact checks say of it.
:func:`refine_choice` picks which searched layouts the free search refines.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import StudyConfig
from ..fixture.locating import locating_analysis
from ..planning.refine import FaceSurface, RefineOutcome
from .evaluate import INACCESSIBLE, Timer, evaluate_contacts
from .workers import StudyWorkers

__all__ = ["RefineContext", "refine_and_rescore", "refine_choice"]

#: the free search screens this many times search.refine_top layouts with a quarter of the rounds
SCREEN = 4


@dataclass(frozen=True)
class RefineContext:
    """What refining needs of the study: the part, its surface, the candidates and where to run."""

    part: Any
    faces: Any
    candidates: Any
    usable: np.ndarray
    surface: FaceSurface
    keep_free_triangles: np.ndarray
    timer: Timer
    workers: StudyWorkers
    #: faces whose contacts a locating pin from the plate reaches (bolt holes a scheme's spin stop
    #: uses): a refined or snapped contact on one is checked for a pin as its candidates were
    pin_faces: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def refine_choice(outcome, candidates, config: StudyConfig) -> np.ndarray:
    """(k, m) searched layouts to refine: the best of each of the best face multisets first.

    Discrete p is a poor guide to where refinement ends, so ``SCREEN`` times ``search.refine_top``
    layouts are taken, on different faces rather than near-copies of one layout.
    """
    ok = np.flatnonzero(outcome.keys < INACCESSIBLE)
    order = ok[np.argsort(outcome.keys[ok], kind="stable")]
    wanted = SCREEN * config.search.refine_top
    chosen, signatures = [], set()
    for i in order:
        sig = np.sort(candidates.face_id[outcome.layouts[i]]).tobytes()
        if sig not in signatures:
            signatures.add(sig)
            chosen.append(i)
        if len(chosen) >= wanted:
            break
    taken = set(chosen)
    for i in order:
        if len(chosen) >= wanted:
            break
        if i not in taken:
            chosen.append(i)
    return outcome.layouts[np.asarray(chosen, dtype=np.int64)] if chosen else \
        np.zeros((0, outcome.layouts.shape[1]), dtype=np.int64)


def refine_and_rescore(ctx: RefineContext, config: StudyConfig, points: np.ndarray, normals: np.ndarray,
                       face_id: np.ndarray, *, roles: np.ndarray | None = None, screen: bool = False):
    """Refine (K, m) layouts on the surface and score the improved ones again.

    Parameters
    ----------
    ctx : RefineContext
    config : StudyConfig
        ``search.refine_rounds`` rounds, ``search.refine_min_step`` (times the diagonal).
    points, normals : (K, m, 3) float
    face_id : (K, m) int
    roles : (K, m) str, optional
        The layouts' roles: a refined layout is kept only while its locators fix the part (rank 6).
    screen : bool
        Refine all K with a quarter of the rounds, then only the best ``search.refine_top`` to the end.

    Returns
    -------
    records : (LayoutRecords, CandidateSet, "refined") or None
        The kept layouts, scored as :func:`evaluate_contacts` scores them; None when none improved.
    outcome : RefineOutcome or None
        The refinement of the kept layouts (None when none).
    """
    if len(points) == 0:
        return None, None
    if roles is not None and screen:
        raise ValueError("layouts with roles are refined to the end, not screened")
    sc = config.search
    cand = ctx.candidates
    # moves towards a candidate that failed its access checks are refused (the exact check follows)
    usable = np.zeros(len(cand.face_id), dtype=bool)
    usable[ctx.usable] = True
    surface = ctx.surface.guarded(cand.points, cand.face_id, usable)
    options = dict(mu=config.mu, cone_sides=config.cone_sides, closure_config=config.closure,
                   step=float(cand.spacing), min_step=sc.refine_min_step * ctx.part.diagonal,
                   p_floor=config.closure.certificate_tol, seed=config.seed)
    with ctx.timer("refine"):
        result = _refine(ctx.workers, surface, points, normals, face_id, sc, screen, options)
    keep = result.p < result.p_start
    if roles is not None:
        locators = np.asarray(roles[0]) == "locator"
        rank = np.array([locating_analysis(p[locators], n[locators], symmetry=ctx.part.revolution).rank
                         for p, n in zip(result.points, result.normals, strict=True)])
        keep &= rank == 6
    if not keep.any():
        return None, None
    kept = _take(result, keep)
    rec, contacts, origin = evaluate_contacts(ctx.part, len(ctx.faces.area), kept.points, kept.normals,
                                              kept.face_id, config, ctx.timer, ctx.keep_free_triangles,
                                              "refined", ctx.workers, pin_faces=ctx.pin_faces)
    if roles is not None:
        rec = rec.with_roles(np.asarray(roles)[keep])
    return (rec, contacts, origin), kept


def _refine(workers, surface, points, normals, face_id, sc, screen: bool, options) -> RefineOutcome:
    if not screen:
        return workers.refine(surface, points, normals, face_id, iterations=sc.refine_rounds, **options)
    screen_rounds = max(1, sc.refine_rounds // 4)
    result = workers.refine(surface, points, normals, face_id, iterations=screen_rounds, **options)
    if len(points) > sc.refine_top and sc.refine_rounds > screen_rounds:
        # the best refine_top after screening go on (from where they are, at the screen's step)
        best = np.argsort(np.where(np.isfinite(result.p), result.p, np.inf), kind="stable")[: sc.refine_top]
        more = workers.refine(surface, result.points[best], result.normals[best], result.face_id[best],
                              iterations=sc.refine_rounds - screen_rounds, **options)
        result = dataclasses.replace(
            more, p_start=result.p_start[best], iterations=more.iterations + result.iterations[best],
            evaluated=more.evaluated + result.evaluated)
    return result


def _take(result: RefineOutcome, keep: np.ndarray) -> RefineOutcome:
    return dataclasses.replace(result, points=result.points[keep], normals=result.normals[keep],
                               face_id=result.face_id[keep], p_start=result.p_start[keep],
                               p=result.p[keep], iterations=result.iterations[keep],
                               converged=result.converged[keep])
