"""The study pipeline: from a part file to ranked, explained, accessible force-closure layouts.

``run_study`` chains the stages (load, segment, sample, per-candidate access, search with exact
pruning, closure scoring and per-layout access, refinement, ranking, the fixture analysis) and
returns a :class:`~fixturekit.study.results.StudyResult` holding the tables that the report files
hold. The free search and the 3-2-1 / N-2-1 schemes share one evaluator and one refine-and-rescore
step; ``check_layouts_given`` (:mod:`fixturekit.study.check`) scores layouts a user supplies.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .. import status
from ..access.checks import pin_reach, with_baseplate, with_pins
from ..closure.ray_shooting import check_solver_health
from ..config import StudyConfig
from ..errors import ConfigError
from ..fixture.columns import fixture_columns, fixture_details, load_wrenches
from ..hardware.catalog import SMALL_CATALOG, load_catalog
from ..planning.refine import FaceSurface
from ..planning.schemes import scheme_layouts
from ..planning.search import search_layouts
from ..progress import Progress
from .build import build_fixtures
from .evaluate import INACCESSIBLE, UNFIT, Evaluator, Timer, evaluate_contacts, fixture_keys, score_fixture
from .prepare import prepare_part
from .ranking import rerank_analysed
from .records import LayoutRecords
from .refining import RefineContext, refine_and_rescore, refine_choice
from .results import StudyResult
from .seeds import best_layouts, extend_layouts, seed_contacts, snap_to_candidates
from .setup import candidate_poses, pose_order, setup_transform, with_pose
from .snapping import footprint, setup_mm, snap_fixtures
from .tabulate import (
    faces_table,
    layout_tables,
    part_reference,
    rank1_build,
    scheme_stop_reason,
    search_info,
    study_counts,
    study_summary,
    verdict,
)
from .workers import StudyWorkers

__all__ = ["run_study", "score_layouts"]

log = logging.getLogger(__name__)

#: a scheme refines at most this many of its best fixtures (each clamping LP is ~10 ms)
_FIXTURE_REFINE_TOP = 8


def run_study(part_or_path, config: StudyConfig | None = None, *,
              progress: Progress | None = None, seed_layouts: pd.DataFrame | None = None,
              workers: int = 1, face_ids=None) -> StudyResult:
    """Design fixture layouts for one part.

    Parameters
    ----------
    part_or_path : Part or str or Path
        A loaded part, or a part file (STL, OBJ, PLY, OFF, 3MF; STEP or IGES, whose B-rep faces
        are its faces) loaded with ``config.units``.
    config : StudyConfig, optional
        Defaults to ``StudyConfig()``. Relative lengths are resolved against the part.
    progress : callable, optional
        ``progress(done, total, info)`` during the search (:mod:`fixturekit.progress`;
        ``info["stage"]`` is ``"search (M fixels)"``).
    seed_layouts : DataFrame, optional
        Warm starts: layouts with columns ``layout_id, x, y, z`` (``contact`` optional; normals
        are ignored: each contact is moved to the nearest point of the part's surface and takes
        the surface's normal there), for example the best layouts of another study. Each seed is
        scored under this study's configuration and reported (origin "seed"), starts a local
        search and a continuous refinement, so the best layout reported is never worse than an
        accessible seed. Seeds whose size is not searched are ignored; at most the first 64
        layouts are used.
    workers : int
        Processes that run the study's per-candidate and per-layout work: access checks, closure
        and clamping LPs, both refinements, the fixture analysis and the build
        (:mod:`fixturekit.study.workers`; 1: this process only). The result does not depend on it.
    face_ids : str, Path or (n,) int array, optional
        With a mesh file: the CAD face of every triangle (one integer per triangle, in the file's
        triangle order), used as the part's faces instead of a segmentation.

    Returns
    -------
    StudyResult

    Raises
    ------
    PartError
        The part file cannot be used.
    ConfigError
        A bad configuration (for example an unknown keep-free selector or solver).
    """
    config = StudyConfig() if config is None else config
    if not isinstance(config, StudyConfig):
        raise ConfigError(f"config must be a StudyConfig, got {type(config).__name__}")
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    with StudyWorkers(workers) as pool:
        return _run_study(part_or_path, config, progress, seed_layouts, pool, face_ids)


def _run_study(part_or_path, config: StudyConfig, progress, seed_layouts, pool: StudyWorkers,
               face_ids) -> StudyResult:
    """The stages of :func:`run_study` in order.

    Why one long function: it is the pipeline end to end (prepare, poses, search or scheme, refine,
    snap, tables, fixture analysis, build, summary), each stage a call on the same dozen locals, so
    that the order of the stages reads in one place.
    """
    timer = Timer()
    t0 = time.perf_counter()
    # read before the part and the search, so that a bad catalogue file fails at once
    catalogs = _catalogs(config)
    part, config, faces, candidates, kept = prepare_part(part_or_path, config, timer, face_ids=face_ids)
    log.debug("%s: %d triangles, %d faces, %d candidates", part.name, len(part.mesh.faces),
              len(faces.area), len(candidates.face_id))
    keep_tris = np.flatnonzero(np.isin(faces.triangle_face, kept))
    surface = FaceSurface(part.mesh, faces, candidates.inset)
    poses = candidate_poses(part, config, faces)
    t_search = time.perf_counter()
    seeds = seed_contacts(part, faces, surface, seed_layouts) if seed_layouts is not None else {}
    tried, runs, lp = [], [], np.zeros(2, dtype=np.int64)
    # the free scheme (a grasp) takes the first pose for its weight; a scheme tries each pose
    # every check but the baseplate's is the same in each pose: the candidates are checked once
    with timer("access"):
        unplated = pool.access(part.mesh, candidates.points, candidates.normals,
                               config.replace(**{"access.baseplate": False}), keep_free_triangles=keep_tris)
    for pose in poses[:1] if config.fixture.scheme == "free" else poses:
        pose_config = with_pose(config, pose)
        with timer("access"):
            cand_access = with_baseplate(unplated, part.mesh, pose_config)
        usable = np.flatnonzero(np.asarray(cand_access.status) == status.OK)
        ctx = RefineContext(part, faces, candidates, usable, surface, keep_tris, timer, pool)
        if config.fixture.scheme == "free":
            run = _free_search(ctx, cand_access, pose_config, seeds, progress)
        else:
            # a scheme builds its own layouts; the free search does not run
            with timer("scheme"):
                run = _scheme_records(ctx, cand_access, pose_config)
            if run.access is not None:
                # its layouts stop the spin with a pin in a hole: those candidates are usable now
                cand_access = run.access
                usable = np.flatnonzero(np.asarray(cand_access.status) == status.OK)
                ctx = dataclasses.replace(ctx, usable=usable, pin_faces=run.pin_faces)
        score = _best_key(run.records, pose_config)
        tried.append({"up": list(pose.up), "source": pose.source, "probability": pose.probability,
                      "layouts": int(sum(len(r) for r, _, _ in run.records)),
                      "best_key": None if not np.isfinite(score) else float(score), "built": None})
        lp += run.lp
        runs.append((score, pose, pose_config, cand_access, usable, run, ctx))
    # a broken solver is an error, not "no layout found"
    check_solver_health(int(lp[0]), int(lp[1]), config.closure)
    # the poses in order (pose_order: the least clamp force, a pose the part seldom rests in only
    # when clearly better); the first is refined and built, and the next when it builds nothing,
    # up to setup.build_poses
    order = pose_order([r[1] for r in runs], [r[0] for r in runs], config.setup.seldom_pose_margin)
    chosen = None
    for n, i in enumerate(order[: config.setup.build_poses]):
        if n and not np.isfinite(runs[i][0]):
            break
        _, pose_i, config_i, access_i, usable_i, run_i, ctx_i = runs[i]
        run_i = _refined_run(ctx_i, config_i, run_i)
        timer.timings["search"] = time.perf_counter() - t_search
        staged_i, catalogs_i = _build_stages(ctx_i, config_i, run_i, pose_i, catalogs, part, t_search)
        built = staged_i[-1] is not None
        if catalogs:
            tried[i]["built"] = built
        if chosen is None or built:
            chosen = (pose_i, config_i, access_i, usable_i, ctx_i, staged_i, catalogs_i)
        if built or not catalogs or staged_i[1]["rank"].notna().sum() == 0:
            break
    pose, config, cand_access, usable, ctx, staged, tried_catalogs = chosen
    run, table, contacts, fixture_info, hardware, shop = staged
    if hardware is not None:
        hardware["catalogs_tried"] = [c.source for c in tried_catalogs]
    with timer("fixture"):
        fixture_info = fixture_details(table, fixture_info)
    face_rows = faces_table(faces, candidates, kept)
    timer.timings["total"] = time.perf_counter() - t0
    counts = study_counts(run.records, table, faces, candidates, cand_access, usable, run.outcomes, part=part)
    search = search_info(run.sizes, run.outcomes, run.refinements, seeds)
    if run.scheme is not None:
        # a scheme is not a search: its stop is the scheme's own (search_info knows no outcome)
        search.update(strategy=f"scheme {config.fixture.scheme}", scheme=run.scheme, stop="scheme",
                      stop_reason=scheme_stop_reason(run.scheme), stops={})
    summary = study_summary(part, config, table, counts, timer.timings, search)
    if run.scheme is not None and run.scheme["reason"] and counts["candidates_usable"]:
        summary["note"] = run.scheme["reason"]
    summary["fixture"] = fixture_info
    summary["loads"] = fixture_info["loads"]
    # part -> plate coordinates (mm) once the fixture is built, else part -> the set-up frame
    transform = hardware["transform"] if hardware and hardware["transform"] else setup_transform(part, pose.up).tolist()
    summary["setup"] = {"up": list(pose.up), "pose": pose.source, "probability": pose.probability,
                        "poses_tried": tried, "transform": transform,
                        "frame": "plate (mm)" if hardware and hardware["transform"] else "set-up",
                        "baseplate": config.on_baseplate(), "material": config.setup.material}
    if hardware is not None:
        summary["hardware"] = {**hardware, "rank_1": rank1_build(table, hardware)}
    summary["verdict"] = verdict(table, contacts, summary, config)
    log.debug("%s: %d layouts evaluated, %d accessible force-closure", part.name, len(table), counts["ranked"])
    return StudyResult(part, faces, candidates, cand_access, config, table, contacts, face_rows, summary, shop)


@dataclass(frozen=True)
class _Run:
    """One pose's layouts: (records, candidates, origin) triples and how they were found."""

    records: list
    lp: np.ndarray                 # (LPs attempted, LPs on which every solver failed)
    outcomes: list = field(default_factory=list)
    refinements: list = field(default_factory=list)
    sizes: list = field(default_factory=list)
    scheme: dict | None = None     # the scheme's summary (None for the free search)
    #: scheme layouts still to refine towards a lighter clamping: (layouts, roles, loads)
    to_refine: tuple | None = None
    #: the grid placement of each snapped layout (:func:`fixturekit.study.snapping.snap_fixtures`)
    placements: dict = field(default_factory=dict)
    #: the candidate access verdicts with the pins the scheme's layouts use (None: unchanged)
    access: object = None
    #: the faces of those pins (:attr:`RefineContext.pin_faces`)
    pin_faces: np.ndarray | None = None


def _best_key(records: list, config: StudyConfig) -> float:
    """The best layout of a pose, as one number (smaller is better): what picks the pose."""
    best = np.inf
    for rec, _, _ in records:
        if len(rec) == 0:
            continue
        if rec.clamp_total is not None and config.rank_key() == "fixture":
            keys = fixture_keys(rec)
        else:
            ok = (rec.access_status == status.OK) & rec.force_closure
            keys = np.where(ok & np.isfinite(rec.p), rec.p, np.inf)
        best = min(best, float(np.min(keys)))
    return best


def _free_search(ctx: RefineContext, cand_access, config: StudyConfig, seeds: dict, progress) -> _Run:
    """The free scheme: search each layout size, warm-started, then refine its best layouts."""
    candidates, usable, timer = ctx.candidates, ctx.usable, ctx.timer
    sizes = list(range(config.search.min_contacts or config.contacts, config.contacts + 1))
    recs, outcomes, refinements = [], [], []
    previous = None
    lp_attempted = lp_failed = 0
    for m in sizes:
        # the budget is shared evenly by the layout sizes searched
        sub = config.replace(contacts=m, max_layouts=max(1, config.search.max_layouts // len(sizes)),
                             max_seconds=config.search.max_seconds / len(sizes))
        evaluator = Evaluator(candidates, cand_access, sub, timer, workers=ctx.workers)
        report = (lambda d, t, info={"stage": f"search ({m} fixels)"}: progress(d, t, info)) if progress else None
        seed_here = seeds.get(m)
        starts = []
        if seed_here is not None:
            starts.append(snap_to_candidates(seed_here[0], seed_here[2], candidates, usable))
        # a larger layout starts from the smaller size's best layouts plus one contact (those
        # searched here, and seeds one contact short)
        smaller = [] if previous is None else [best_layouts(previous)]
        if seeds.get(m - 1) is not None:
            smaller.append(snap_to_candidates(seeds[m - 1][0], seeds[m - 1][2], candidates, usable))
        for top in smaller:
            starts.append(extend_layouts(top, candidates, usable, sub))
        starts = np.concatenate(starts) if starts else None
        outcome = search_layouts(usable, candidates.face_id, candidates.points, m, sub, evaluator,
                                 starts=starts, progress=report)
        outcomes.append(outcome)
        recs.append((evaluator.merged(), candidates, "search"))
        if seed_here is not None:
            recs.append(evaluate_contacts(ctx.part, len(ctx.faces.area), *seed_here, sub, timer,
                                          ctx.keep_free_triangles, "seed", ctx.workers))
        refined, outcome_refined = _refine_searched(ctx, outcome, sub, seed_here)
        if refined is not None:
            refinements.append(outcome_refined)
            recs.append(refined)
        lp_attempted += evaluator.lp_attempted
        lp_failed += evaluator.lp_failed
        previous = outcome
    return _Run(recs, np.array([lp_attempted, lp_failed]), outcomes, refinements, sizes)


def _refine_searched(ctx: RefineContext, outcome, config: StudyConfig, seeds):
    """Refine the best searched layouts (and the first seeds) of one size; (None, None) when none."""
    if config.search.refine_top == 0:
        return None, None
    cand = ctx.candidates
    layouts = refine_choice(outcome, cand, config)
    pts, nrm, fid = cand.points[layouts], cand.normals[layouts], cand.face_id[layouts]
    if seeds is not None:
        # the first seeds (a study's contacts.csv lists its best first), as many as searched ones
        extra = [a[: config.search.refine_top] for a in seeds]
        pts, nrm, fid = (np.concatenate([a, b]) for a, b in zip((pts, nrm, fid), extra, strict=True))
    return refine_and_rescore(ctx, config, pts, nrm, fid, screen=True)


def _scheme_records(ctx: RefineContext, cand_access, config: StudyConfig) -> _Run:
    """The 3-2-1 / N-2-1 layouts of :mod:`fixturekit.planning.schemes`, scored by the study's evaluator.

    With the fixture ranking every accessible force-closure layout gets its fixture scores
    (locating rank, least total clamp preload for the load cases), and the best
    ``search.refine_top`` of them move over their faces towards a lighter clamping
    (:func:`fixturekit.planning.clamp_refine.refine_fixtures`); otherwise they are refined by p.
    Contacts stay on their faces, so every datum keeps its locators, and a refined layout is kept
    only when it is better, its locators still fix the part, and it passes every check again.
    """
    candidates = ctx.candidates
    pins = np.zeros(0, dtype=np.int64)
    if ctx.part.revolution is None:
        # a locating pin from the plate reaches a bolt hole's wall that a fixel standing on its normal cannot
        shut = np.flatnonzero(np.isin(np.asarray(cand_access.status), (status.COLLIDES, status.NO_ACCESS)))
        pins = shut[pin_reach(ctx.part.mesh, candidates.points[shut], candidates.normals[shut], config)]
    built = scheme_layouts(candidates, ctx.usable, ctx.faces, config, symmetry=ctx.part.revolution, pins=pins)
    used = np.intersect1d(pins, built.layouts)
    if len(used):
        cand_access = with_pins(cand_access, used)
        ctx = dataclasses.replace(ctx, usable=np.union1d(ctx.usable, used),
                                  pin_faces=np.unique(candidates.face_id[used]))
    info = {"scheme": config.fixture.scheme, "datum_triples": built.triples, "layouts": len(built.layouts),
            "round_side": built.round_side,
            "refined": 0, "reason": built.reason, "clamp_lps": 0}
    evaluator = Evaluator(candidates, cand_access, config, ctx.timer, workers=ctx.workers)
    if len(built.layouts) == 0:
        rec = LayoutRecords.empty(built.layouts.shape[1]).with_roles(built.roles)
        return _Run([(rec, candidates, "scheme")], np.zeros(2, dtype=np.int64), scheme=info)
    keys = evaluator(built.layouts)
    rec = evaluator.merged().with_roles(built.roles)
    lp = np.array([evaluator.lp_attempted, evaluator.lp_failed])
    sc = config.search
    if config.rank_key() != "fixture":
        out = [(rec, candidates, "scheme")]
        ok = np.flatnonzero(keys < INACCESSIBLE)
        top = ok[np.argsort(keys[ok], kind="stable")[: sc.refine_top]]
        if len(top):
            layouts = built.layouts[top]
            refined, _ = refine_and_rescore(ctx, config, candidates.points[layouts], candidates.normals[layouts],
                                            candidates.face_id[layouts], roles=built.roles[top])
            if refined is not None:
                out.append(refined)
                info["refined"] = len(refined[0])
        return _Run(out, lp, scheme=info, access=cand_access if len(used) else None, pin_faces=ctx.pin_faces)
    _, loads = load_wrenches(config, ctx.part)
    with ctx.timer("clamping"):
        rec = score_fixture(rec, candidates.points[built.layouts], candidates.normals[built.layouts], loads, config,
                            workers=ctx.workers, symmetry=ctx.part.revolution)
    info["clamp_lps"] += int(np.isfinite(rec.clamp_total).sum() + np.isinf(rec.clamp_total).sum())
    out = [(rec, candidates, "scheme")]
    keys = fixture_keys(rec)
    fit = np.flatnonzero(keys < UNFIT)
    top = fit[np.argsort(keys[fit], kind="stable")[: min(sc.refine_top, _FIXTURE_REFINE_TOP)]]
    return _Run(out, lp, scheme=info, to_refine=(built.layouts[top], built.roles[top], loads),
                access=cand_access if len(used) else None, pin_faces=ctx.pin_faces)


def _build_stages(ctx: RefineContext, config: StudyConfig, run: _Run, pose, catalogs: list, part, t_search: float):
    """One pose's fixture stages with the catalogues in turn (the default, then the small-parts plate
    for a small part it cannot build, when something was ranked) until rank 1 is built: each snaps
    the best fixtures to its grid. (staged, the catalogues tried); staged[-1] (the shop) is None
    unless rank 1 was built."""
    staged, tried = None, []
    for k, catalog in enumerate(catalogs or [None]):
        if k and (not _fits_small_plate(part, pose.up, catalog) or staged[1]["rank"].notna().sum() == 0):
            break
        stage = _fixture_stage(ctx, config, run, pose, catalog, t_search)
        tried.append(catalog)
        if staged is None or stage[-1] is not None:
            staged = stage
        if stage[-1] is not None:
            break
    return staged, tried


def _catalogs(config: StudyConfig) -> list:
    """The catalogues a scheme study builds from: ``hardware.catalog``'s, or (by default, "") the
    default catalogue and then the small-parts one (read now: a bad file fails at once)."""
    if config.fixture.scheme == "free" or not config.hardware.build_top:
        return []
    if config.hardware.catalog:
        return [load_catalog(config.hardware.catalog)]
    return [load_catalog(None), load_catalog(SMALL_CATALOG)]


#: a part goes on to the small-parts plate only when its outline is at most this share of that
#: plate's shorter side (room round it for the elements)
_SMALL_SHARE = 0.5


def _fits_small_plate(part, up, catalog) -> bool:
    """Whether the part, in its set-up pose, is small enough for the small-parts plate of ``catalog``."""
    outline = footprint(part, setup_mm(part, up))
    return float(np.ptp(outline, axis=0).max()) <= _SMALL_SHARE * min(catalog.plate.size)


def _fixture_stage(ctx: RefineContext, config: StudyConfig, run: _Run, pose, catalog, t_search: float):
    """Snapping, the tables, the fixture analysis and the build with one catalogue (None: no build):
    (run, table, contacts, fixture info, hardware, shop), shop None unless rank 1 was built."""
    timer, pool, part = ctx.timer, ctx.workers, ctx.part
    if catalog is not None:
        with timer("snap"):
            run = _snapped_run(ctx, config, run, pose, catalog)
        timer.timings["search"] = time.perf_counter() - t_search
    with timer("rank"):
        table, contacts = layout_tables(run.records, config, part_reference(part))
    with timer("fixture"):
        # the best fixture.analysis_top ranked layouts, and every snapped one: the build realises
        # them all, with the clamps' preloads the analysis gives
        ranked = table["rank"].notna().to_numpy()
        rows = np.flatnonzero(ranked)[: config.fixture.analysis_top]
        if catalog is not None:
            rows = np.union1d(rows, np.flatnonzero(ranked & (table["origin"] == "snapped").to_numpy()))
        table, contacts, fixture_info = fixture_columns(table, contacts, config, part, ctx.faces, rows=rows,
                                                        starmap=pool.starmap)
        table, contacts = rerank_analysed(table, contacts, config)
    shop, hardware = None, None
    if catalog is not None:
        with timer("build"):
            table, contacts, hardware, shop = build_fixtures(part, table, contacts, config, pose.up, catalog,
                                                             placements=run.placements, starmap=pool.starmap)
            hardware["snapped"] = run.scheme.get("snapped", 0) if run.scheme else 0
    return run, table, contacts, fixture_info, hardware, shop


def _refined_run(ctx: RefineContext, config: StudyConfig, run: _Run) -> _Run:
    """The chosen pose's run with its best scheme layouts refined towards a lighter clamping."""
    if run.to_refine is None or len(run.to_refine[0]) == 0 or not config.search.refine_rounds:
        return run
    layouts, roles, loads = run.to_refine
    refined, evaluated = _refine_fixtures(ctx, config, layouts, roles, loads)
    info = dict(run.scheme, clamp_lps=run.scheme["clamp_lps"] + evaluated)
    records = list(run.records)
    if refined is not None:
        records.append(refined)
        info["refined"] = len(refined[0])
    return dataclasses.replace(run, records=records, scheme=info, to_refine=None)


def _snapped_run(ctx: RefineContext, config: StudyConfig, run: _Run, pose, catalog) -> _Run:
    """The chosen pose's run with its best fixtures placed on the grid and snapped (origin "snapped")."""
    if not config.hardware.snap_top or run.scheme is None:
        return run
    _, loads = load_wrenches(config, ctx.part)
    snapped, placements = snap_fixtures(ctx, config, run.records, loads, pose.up, catalog)
    if snapped is None:
        return dataclasses.replace(run, scheme=dict(run.scheme, snapped=0))
    return dataclasses.replace(run, records=[*run.records, snapped], placements=placements,
                               scheme=dict(run.scheme, snapped=len(snapped[0])))


def _refine_fixtures(ctx: RefineContext, config: StudyConfig, layouts: np.ndarray, roles: np.ndarray,
                     loads: np.ndarray):
    """Refine scheme layouts towards the least total clamp preload; their records, checked again."""
    cand = ctx.candidates
    usable = np.zeros(len(cand.face_id), dtype=bool)
    usable[ctx.usable] = True
    surface = ctx.surface.guarded(cand.points, cand.face_id, usable)
    sc = config.search
    with ctx.timer("refine"):
        result = ctx.workers.refine_fixtures(surface, cand.points[layouts], cand.normals[layouts],
                                             cand.face_id[layouts], roles, loads, mu=config.mu,
                                             cone_sides=config.cone_sides, step=float(cand.spacing),
                                             min_step=sc.refine_min_step * ctx.part.diagonal,
                                             iterations=sc.refine_rounds, symmetry=ctx.part.revolution)
    better = result.total < result.total_start * (1 - 1e-6)
    if not better.any():
        return None, result.evaluated
    rec, contacts, origin = evaluate_contacts(ctx.part, len(ctx.faces.area), result.points[better],
                                              result.normals[better], result.face_id[better], config, ctx.timer,
                                              ctx.keep_free_triangles, "refined", ctx.workers, pin_faces=ctx.pin_faces)
    rec = rec.with_roles(roles[better])
    with ctx.timer("clamping"):
        rec = score_fixture(rec, result.points[better], result.normals[better], loads, config, workers=ctx.workers,
                            symmetry=ctx.part.revolution)
    return (rec, contacts, origin), result.evaluated


def score_layouts(result: StudyResult, layouts: np.ndarray) -> pd.DataFrame:
    """Score more (K, m) layouts of a study's candidates: their layouts.csv rows, ranked among themselves.

    For what-if scripts and benchmarks: the same evaluation (pruning, closure LP, access checks)
    that the study's search used, on the study's candidates and their access verdicts.
    """
    layouts = np.asarray(layouts, dtype=np.int64)
    if layouts.ndim != 2 or len(layouts) == 0:
        raise ConfigError(f"layouts must have shape (K, m) with K >= 1, got {layouts.shape}")
    if layouts.min() < 0 or layouts.max() >= len(result.candidates.face_id):
        raise ConfigError(f"layouts must index the study's {len(result.candidates.face_id)} candidates")
    config = result.config.replace(contacts=layouts.shape[1])
    evaluator = Evaluator(result.candidates, result.candidate_access, config, Timer())
    for start in range(0, len(layouts), 2048):
        evaluator(layouts[start:start + 2048])
    table, _ = layout_tables([(evaluator.merged(), result.candidates, "search")], config,
                             part_reference(result.part))
    return table
