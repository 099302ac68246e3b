"""Scoring layouts: exact pruning, the force-closure LP and the per-layout access checks.

:class:`Evaluator` is what the search calls on each batch of candidate layouts: it keeps every
batch's :class:`~fixturekit.study.records.LayoutRecords` and returns the search key of each layout
(smaller is better). :func:`evaluate_contacts` scores layouts given as contact points off the
candidate set (refined layouts, warm starts, a user's layouts), with the same per-candidate checks.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .. import status
from ..access.checks import check_candidates, check_layouts, pin_reach, with_pins
from ..closure.ray_shooting import lp_attempts
from ..config import StudyConfig
from ..fixture.locating import locator_rank
from ..geometry.candidates import CandidateSet
from ..planning.search import prune_layouts
from .records import LayoutRecords
from .workers import StudyWorkers

__all__ = ["INACCESSIBLE", "UNFIT", "Evaluator", "Timer", "evaluate_contacts", "fixture_keys", "score_fixture"]

#: the search key of a layout that fails an access check is its p plus this (so every accessible
#: layout comes first)
INACCESSIBLE = 1e6


#: the fixture key of a layout that is not a fixture (not accessible force closure, not
#: deterministic, or not holding every load case) is at least this (fixtures' keys are their
#: total clamp preload in N, far below it)
UNFIT = 1e12


class Timer:
    """Wall-clock seconds per stage: ``with timer("search"): ...`` adds to ``timings["search"]``."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}

    def __call__(self, stage: str):
        timer = self

        class _Stage:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                timer.timings[stage] = timer.timings.get(stage, 0.0) + time.perf_counter() - self.t0

        return _Stage()


class Evaluator:
    """Scores layouts (exact pruning, closure, per-layout access) and keeps every record.

    Parameters
    ----------
    candidates : CandidateSet
        What the layouts' indices point into.
    access : CandidateAccess
        The per-candidate access verdicts of those candidates.
    config : StudyConfig
    timer : Timer
    prune : bool
        Reject degenerate layouts before the LP (a user's layout gets the full test instead).
    workers : StudyWorkers, optional
        Where the LP batches run (this process by default).
    """

    def __init__(self, candidates, access, config: StudyConfig, timer: Timer, *, prune: bool = True,
                 workers: StudyWorkers | None = None):
        self.prune = prune
        self.workers = StudyWorkers(1) if workers is None else workers
        self.candidates = candidates
        self.access = access
        self.config = config
        self.timer = timer
        self.records: list[LayoutRecords] = []
        #: layouts that reached the LP, and those on which every solver failed (SolverFailed check)
        self.lp_attempted = 0
        self.lp_failed = 0

    def __call__(self, layouts: np.ndarray) -> np.ndarray:
        """Score (K, m) layouts; returns their (K,) search keys (smaller is better)."""
        rec = self.score(layouts)
        self.records.append(rec)
        # search key: smaller is better; accessible layouts first, then by p. Only full-rank
        # layouts (c, d) have a p that measures closure: category b's LP value may be < 1 too.
        accessible = rec.access_status == status.OK
        full_rank = np.isin(rec.category, ("c", "d")) & np.isfinite(rec.p)
        return np.where(full_rank, rec.p, np.inf) + np.where(accessible, 0.0, INACCESSIBLE)

    def score(self, layouts: np.ndarray) -> LayoutRecords:
        """The records of (K, m) layouts (not kept)."""
        cfg = self.config
        layouts = np.asarray(layouts, dtype=np.int64)
        K, _m = layouts.shape
        pts = self.candidates.points[layouts]
        nrm = self.candidates.normals[layouts]
        if self.prune:
            with self.timer("prune"):
                keep, prune_reason = prune_layouts(pts, nrm, mu=cfg.mu, cone_sides=cfg.cone_sides,
                                                   angle_tol=cfg.closure.rank_rtol)
        else:
            keep, prune_reason = np.ones(K, dtype=bool), np.full(K, "", dtype=object)
        rec = LayoutRecords.unscored(layouts, ~keep, prune_reason)
        idx = np.flatnonzero(keep)
        if len(idx):
            with self.timer("closure"):
                res = self.workers.closure(pts[idx], nrm[idx], mu=cfg.mu, cone_sides=cfg.cone_sides,
                                           config=cfg.closure)
            attempted, failed = lp_attempts(res)
            self.lp_attempted += attempted
            self.lp_failed += failed
            for name, value in (("category", res.category), ("wrench_rank", res.rank),
                                ("residual", res.residual), ("p", np.asarray(res.p, dtype=float)),
                                ("p_is_bound", res.p_is_bound), ("force_closure", res.force_closure),
                                ("on_boundary", res.on_boundary), ("safety_factor", res.safety_factor),
                                ("sigma", res.sigma), ("normal_forces", res.normal_forces),
                                ("xi_bound", res.xi_bound), ("closure_status", res.status),
                                ("closure_reason", res.reason)):
                getattr(rec, name)[idx] = value
        with self.timer("layout_access"):
            lacc = check_layouts(self.access, layouts, cfg)
        return dataclasses.replace(
            rec, access_status=np.asarray(lacc.status, dtype=object),
            access_reason=np.asarray(lacc.reason, dtype=object),
            min_clearance=np.asarray(lacc.min_clearance, dtype=float),
            accessibility=np.asarray(lacc.accessibility, dtype=float))

    def merged(self) -> LayoutRecords:
        """Every batch's records, in order."""
        return LayoutRecords.concat(self.records, self.config.contacts)


def evaluate_contacts(part, n_faces: int, points, normals, face_id, config: StudyConfig, timer: Timer,
                      keep_free_triangles: np.ndarray, origin: str, workers: StudyWorkers | None = None,
                      pin_faces=None):
    """Score and access-check layouts given as contacts (K, m, 3) off the candidate set.

    Returns ``(records, candidate set, origin)`` for :func:`fixturekit.study.tabulate.layout_tables`;
    every contact gets the same per-candidate FCL checks as the candidates had: on ``pin_faces``
    (:attr:`RefineContext.pin_faces <fixturekit.study.refining.RefineContext>`) a contact the fixel
    cannot reach is reached if a pin from the plate is (:func:`~fixturekit.access.checks.pin_reach`).
    """
    K, m, _ = points.shape
    flat_p = np.ascontiguousarray(points.reshape(-1, 3))
    flat_n = np.ascontiguousarray(normals.reshape(-1, 3))
    usable = np.zeros(n_faces, dtype=bool)
    usable[np.unique(face_id)] = True
    contacts = CandidateSet(points=flat_p, normals=flat_n, face_id=face_id.reshape(-1).astype(np.int64),
                            spacing=float("nan"), inset=0.0, usable=usable)
    with timer("access"):
        access = check_candidates(part.mesh, flat_p, flat_n, config, keep_free_triangles=keep_free_triangles)
        if pin_faces is not None and len(pin_faces):
            shut = np.flatnonzero(np.isin(contacts.face_id, pin_faces)
                                  & np.isin(np.asarray(access.status), (status.COLLIDES, status.NO_ACCESS)))
            access = with_pins(access, shut[pin_reach(part.mesh, flat_p[shut], flat_n[shut], config)])
    evaluator = Evaluator(contacts, access, config, timer, prune=False, workers=workers)
    evaluator(np.arange(K * m, dtype=np.int64).reshape(K, m))
    return evaluator.merged(), contacts, origin


def score_fixture(rec: LayoutRecords, points: np.ndarray, normals: np.ndarray, loads: np.ndarray,
                  config: StudyConfig, *, workers: StudyWorkers | None = None, symmetry=None) -> LayoutRecords:
    """The records with each accessible force-closure layout's fixture scores.

    Parameters
    ----------
    rec : LayoutRecords
        With ``roles``.
    points, normals : (K, m, 3) float
        The layouts' contacts.
    loads : (L, 6) float
        The load cases (N; N x length about the origin).
    config : StudyConfig
    workers : StudyWorkers, optional
        Where the clamping LPs run (this process by default).
    symmetry : (point, direction), optional
        The part's axis of revolution (``Part.revolution``), whose spin locators need not fix.

    Returns
    -------
    LayoutRecords
        ``locating_rank`` (rank of the locators' Jacobian) and ``clamp_total`` (the least total
        clamp preload holding every case, N; inf where none does) for the layouts whose status
        would be OK; -1 and NaN for the others. Layouts that do not locate (rank < 6) get no LP.
    """
    K = len(rec)
    lrank = np.full(K, -1, dtype=np.int64)
    total = np.full(K, np.nan)
    ok = np.flatnonzero((rec.access_status == status.OK) & rec.force_closure & ~rec.on_boundary)
    if len(ok) == 0 or rec.roles is None:
        return rec.with_fixture(lrank, total)
    roles = np.asarray(rec.roles)
    loc = roles[ok] == "locator"
    if (loc == loc[0]).all():   # one role pattern (a scheme's layouts): one batched SVD
        lrank[ok] = locator_rank(points[ok][:, loc[0]], normals[ok][:, loc[0]], symmetry)
    else:
        lrank[ok] = [int(locator_rank(points[k][m], normals[k][m], symmetry)) for k, m in zip(ok, loc, strict=True)]
    located = ok[lrank[ok] == 6]
    if len(located) and len(loads):
        workers = StudyWorkers(1) if workers is None else workers
        total[located] = workers.clamp_totals(points[located], normals[located], roles[located], loads,
                                              mu=config.mu, cone_sides=config.cone_sides)
    return rec.with_fixture(lrank, total)


def fixture_keys(rec: LayoutRecords) -> np.ndarray:
    """(K,) the fixture search key: a fixture's total clamp preload (N); UNFIT plus p for a layout
    that is accessible force closure but does not locate or hold; INACCESSIBLE-scale beyond."""
    fit = np.isfinite(rec.clamp_total) & (rec.locating_rank == 6)
    ok = (rec.access_status == status.OK) & rec.force_closure
    p = np.where(np.isfinite(rec.p), rec.p, 1.0)
    return np.where(fit, rec.clamp_total, np.where(ok, UNFIT * (1 + p), UNFIT * 10 * (1 + p)))
