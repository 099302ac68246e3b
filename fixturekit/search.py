"""Layout search: which m-subsets of the candidate contacts are scored.

Two strategies (``search.strategy``):

* **exhaustive**: every combination of m usable candidates, when there are at most
  ``search.exhaustive_limit`` of them;
* **budgeted**: first cover the combinations of faces (every multiset of m faces that carries
  candidates, with a seeded choice of well-spread contacts within each face), then refine the
  best layouts by moving one contact at a time within its face to lower p -- the paper's planning
  problem (eq. 37) over the discrete candidates. The budget is ``search.max_layouts`` layouts and
  ``search.max_seconds`` seconds.

Before any LP, layouts that provably cannot be force-closure are pruned by exact necessary
conditions (:func:`prune_layouts`): the paper's Proposition 6 (three non-collinear contacts and
two different normals are needed) and the force-only test (the friction cones must positively
span the force space; if they all lie strictly on one side of a plane, a pure force across that
plane cannot be resisted). A pruned layout keeps its reason.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .wrenches import (
    COLLINEAR,
    SHARED_NORMAL,
    check_tolerance,
    degenerate_layouts,
    frictionless_shortfall,
    validate_contacts,
)

__all__ = ["SearchOutcome", "enumerate_layouts", "prune_layouts", "search_layouts", "unique_layouts"]

log = logging.getLogger(__name__)


def unique_layouts(layouts: np.ndarray) -> np.ndarray:
    """Sort each layout's indices and drop repeated layouts and layouts that repeat a contact.

    Parameters
    ----------
    layouts : (K, m) int

    Returns
    -------
    (K', m) int
        Rows sorted, unique, in order of first appearance.
    """
    layouts = np.sort(np.asarray(layouts, dtype=np.int64).reshape(len(layouts), -1), axis=1)
    return _unique_rows(layouts[np.all(np.diff(layouts, axis=1) != 0, axis=1)])


def _unique_rows(rows: np.ndarray) -> np.ndarray:
    """Unique rows in order of first appearance."""
    if len(rows) == 0:
        return rows
    _, first = np.unique(rows, axis=0, return_index=True)
    return rows[np.sort(first)]


def prune_layouts(points: np.ndarray, normals: np.ndarray, *, mu: float, cone_sides: int,
                  angle_tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Exact necessary conditions for force closure, vectorised over layouts.

    Parameters
    ----------
    points, normals : (K, m, 3) float
        Contact positions and inward normals (normalised here; any positive length).
    mu, cone_sides : float, int
        The friction model scored later (edges of the same polyhedral cones).
    angle_tol : float
        Relative tolerance of the half-space, shared-normal and collinearity tests (the closure
        test's rank tolerance, so pruning never decides what the rank test would not).

    Returns
    -------
    keep : (K,) bool
        False where the layout is provably not force-closure.
    reason : (K,) object
        Why a layout was pruned ('' where kept).

    Raises
    ------
    ValueError
        Bad input, naming the argument.
    """
    points, normals, _ = validate_contacts(points, normals, mu=mu, cone_sides=cone_sides, batched=True)
    normals = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    angle_tol = check_tolerance(angle_tol, "angle_tol")
    K = len(points)
    keep = np.ones(K, dtype=bool)
    reason = np.full(K, "", dtype=object)
    if K == 0:
        return keep, reason

    # frictionless: m primitive wrenches span an affine hull of dimension at most m - 1 < 6
    if mu == 0 and points.shape[1] < 7:
        reason[:] = frictionless_shortfall(points.shape[1])
        keep[:] = False
        return keep, reason

    # Proposition 6: one shared normal, or every contact on one line, makes the hull flat
    shared, collinear = degenerate_layouts(points, normals, angle_tol)
    reason[collinear] = f"wrench hull is below 6-D: {COLLINEAR}"
    reason[shared] = f"wrench hull is below 6-D: {SHARED_NORMAL}"
    keep &= ~(shared | collinear)

    # Force-only test: the contact forces must positively span the force space. The polyhedral
    # cones are inscribed in the circular friction cones of half-angle atan(mu), so if some unit u
    # has n_i.u > sin(atan(mu)) for every contact, every cone lies strictly on one side of the
    # plane u.f = 0 and no contact force can resist a load along +u: p > 1 for sure. The best u
    # (max over u of min_i n_i.u) is the centre of the smallest spherical cap holding the normals,
    # fixed by one, two or three of them: testing those centres decides the circular test exactly.
    idx = np.flatnonzero(keep)
    if len(idx):
        N = normals[idx]
        m = N.shape[1]
        cands = [N]
        i, j = np.triu_indices(m, 1)
        cands.append(N[:, i] + N[:, j])
        if m >= 3:
            tri = np.array(list(itertools.combinations(range(m), 3)))
            c = np.cross(N[:, tri[:, 1]] - N[:, tri[:, 0]], N[:, tri[:, 2]] - N[:, tri[:, 0]])
            cands.extend([c, -c])
        u = np.concatenate(cands, axis=1)
        u = u / np.maximum(np.linalg.norm(u, axis=2, keepdims=True), 1e-300)
        worst = np.min(u @ N.transpose(0, 2, 1), axis=2)  # (k, candidates): min_i n_i.u
        best = np.argmax(worst, axis=1)
        margin = worst[np.arange(len(idx)), best]
        blocked = margin > mu / math.sqrt(1 + mu * mu) + angle_tol
        for k, w in zip(idx[blocked], u[np.arange(len(idx)), best][blocked], strict=True):
            reason[k] = (f"the fixels cannot resist a load along ({w[0]:+.2f}, {w[1]:+.2f}, {w[2]:+.2f}): "
                         "every contact pushes the part that way")
        keep[idx[blocked]] = False
    return keep, reason


def enumerate_layouts(usable: np.ndarray, m: int, limit: int | None = None) -> np.ndarray:
    """The m-combinations of the usable candidate indices in lexicographic order.

    Parameters
    ----------
    usable : (u,) int
    m : int
    limit : int, optional
        At most this many (the first ones); never builds more than that.

    Returns
    -------
    (min(C(u, m), limit), m) int
    """
    usable = np.asarray(usable, dtype=np.int64)
    count = math.comb(len(usable), m)
    if limit is not None:
        count = min(count, limit)
    if count == 0:
        return np.zeros((0, m), dtype=np.int64)
    combos = itertools.islice(itertools.combinations(range(len(usable)), m), count)
    flat = np.fromiter(itertools.chain.from_iterable(combos), dtype=np.int64, count=count * m)
    return usable[flat.reshape(count, m)]


@dataclass(frozen=True)
class SearchOutcome:
    """What the search scored, in the order it scored it.

    Attributes
    ----------
    layouts : (K, m) int
        Candidate indices of every layout evaluated.
    strategy : str
        "exhaustive", "budgeted", or "none" when fewer than m candidates are usable.
    combinations : int
        Number of m-combinations of the usable candidates (what exhaustive search would score).
    rounds : int
        Refinement rounds run.
    truncated : bool
        True when the budget stopped the search early.
    """

    layouts: np.ndarray
    strategy: str
    combinations: int
    rounds: int
    truncated: bool


def _face_multisets(sizes: np.ndarray, m: int, rng: np.random.Generator, limit: int) -> np.ndarray:
    """Multisets of m faces (as rows of sorted face positions) whose faces can hold them.

    All of them, in a seeded order, when there are at most ``limit``; otherwise ``limit`` seeded
    random draws (never the full list: C(F + m - 1, m) reaches 1e9 at 50 faces and 8 contacts).
    A face of ``sizes[f]`` candidates holds at most that many of a multiset's contacts.
    """
    F = len(sizes)
    if math.comb(F + m - 1, m) <= limit:
        combos = np.array(list(itertools.combinations_with_replacement(range(F), m)), dtype=np.int64)
        combos = combos[rng.permutation(len(combos))]
    else:
        combos = _unique_rows(np.sort(rng.integers(F, size=(limit, m)), axis=1))
    # multiplicity of each face in each multiset against the face's candidate count
    counts = (combos[:, :, None] == np.arange(F)[None, None, :]).sum(axis=1) if F <= 256 else None
    if counts is not None:
        return combos[np.all(counts <= sizes[None, :], axis=1)]
    ok = [all(np.count_nonzero(row == f) <= sizes[f] for f in np.unique(row)) for row in combos]
    return combos[np.asarray(ok, dtype=bool)]


def _face_cover(usable: np.ndarray, face_id: np.ndarray, m: int, rng: np.random.Generator,
                budget: int, deadline: float) -> tuple[np.ndarray, bool]:
    """Layouts covering multisets of m faces, with seeded distinct picks within each face.

    Every multiset of faces that can hold its contacts gets about the same share of ``budget``
    (all multisets when there are at most ``budget`` of them, else a seeded sample). Stops at
    ``deadline`` (a ``time.perf_counter`` value). Returns the layouts and whether every multiset
    was covered.
    """
    faces = np.unique(face_id[usable])
    pools = [usable[face_id[usable] == f] for f in faces]
    sizes = np.array([len(p) for p in pools])
    combos = _face_multisets(sizes, m, rng, budget)
    if len(combos) == 0:
        return np.zeros((0, m), dtype=np.int64), True
    complete = math.comb(len(faces) + m - 1, m) <= budget
    per = max(1, budget // len(combos))
    blocks = []
    total = 0
    for i, combo in enumerate(combos):
        cols = []
        for f in np.unique(combo):
            pool = pools[f]
            k = int(np.count_nonzero(combo == f))
            # k distinct members per row: the first k of a random permutation
            pick = np.argsort(rng.random((per, len(pool))), axis=1)[:, :k]
            cols.append(pool[pick])
        blocks.append(np.concatenate(cols, axis=1))
        total += per
        if total >= budget:
            break
        if i % 256 == 255 and time.perf_counter() > deadline:
            complete = False
            break
    return unique_layouts(np.concatenate(blocks))[:budget], complete


def _neighbours(layouts: np.ndarray, usable: np.ndarray, face_id: np.ndarray, points: np.ndarray,
                per_contact: int, rng: np.random.Generator) -> np.ndarray:
    """Layouts that differ from each given one by moving one contact within its face."""
    rows = []
    for layout in layouts:
        for pos, c in enumerate(layout):
            pool = usable[(face_id[usable] == face_id[c])]
            pool = pool[~np.isin(pool, layout)]
            if len(pool) == 0:
                continue
            # nearest alternatives first (a local move), plus a couple of random ones
            near = pool[np.argsort(np.linalg.norm(points[pool] - points[c], axis=1), kind="stable")]
            pick = list(near[:per_contact])
            if len(pool) > per_contact:
                pick.extend(rng.choice(pool, size=min(2, len(pool)), replace=False).tolist())
            for alt in pick:
                new = layout.copy()
                new[pos] = alt
                rows.append(new)
    if not rows:
        return np.zeros((0, layouts.shape[1]), dtype=np.int64)
    return unique_layouts(np.stack(rows))


Scorer = Callable[[np.ndarray], np.ndarray]


def search_layouts(usable: np.ndarray, face_id: np.ndarray, points: np.ndarray, m: int, config,
                   score: Scorer, *, progress: Callable[[int, int], None] | None = None) -> SearchOutcome:
    """Choose and score layouts of m contacts from the usable candidates.

    Parameters
    ----------
    usable : (u,) int
        Indices of candidates that passed their own access checks.
    face_id, points : (n,) int, (n, 3) float
        Face and position of every candidate.
    m : int
        Contacts per layout.
    config : StudyConfig
        ``search`` section and ``seed`` are used.
    score : callable
        ``score(layouts (k, m) int) -> (k,) float``: the ranking key of each layout (smaller is
        better; p for accessible layouts, +inf for rejected ones). It also records the results.
    progress : callable, optional
        ``progress(done, total)`` after each scored batch.

    Returns
    -------
    SearchOutcome
    """
    sc = config.search
    rng = np.random.default_rng(config.seed)
    usable = np.asarray(usable, dtype=np.int64)
    combinations = math.comb(len(usable), m)
    start = time.perf_counter()
    if combinations == 0:
        return SearchOutcome(np.zeros((0, m), dtype=np.int64), "none", 0, 0, False)

    exhaustive = sc.strategy == "exhaustive" or (
        sc.strategy == "auto" and combinations <= min(sc.exhaustive_limit, sc.max_layouts))
    if exhaustive:
        layouts = enumerate_layouts(usable, m, limit=sc.max_layouts)
        truncated = combinations > sc.max_layouts
        batch = 4096
        for s in range(0, len(layouts), batch):
            score(layouts[s:s + batch])
            if progress:
                progress(min(s + batch, len(layouts)), len(layouts))
            if time.perf_counter() - start > sc.max_seconds and s + batch < len(layouts):
                truncated = True
                layouts = layouts[: s + batch]
                break
        return SearchOutcome(layouts, "exhaustive", combinations, 0, truncated)

    budget = sc.max_layouts
    cover_budget = budget if sc.refine_rounds == 0 else max(1, int(budget * 0.6))
    seen: list[np.ndarray] = []
    keys: list[np.ndarray] = []
    seen_set: set[bytes] = set()

    def run(batch_layouts: np.ndarray) -> np.ndarray:
        fresh = [row for row in batch_layouts if row.tobytes() not in seen_set]
        if not fresh:
            return np.zeros((0, m), dtype=np.int64)
        arr = np.stack(fresh)[: max(0, budget - sum(len(s) for s in seen))]
        if len(arr) == 0:
            return arr
        for row in arr:
            seen_set.add(row.tobytes())
        k = np.asarray(score(arr), dtype=float)
        seen.append(arr)
        keys.append(k)
        if progress:
            progress(sum(len(s) for s in seen), budget)
        return arr

    cover, complete = _face_cover(usable, face_id, m, rng, cover_budget, start + sc.max_seconds)
    truncated = not complete
    for s in range(0, len(cover), 4096):
        run(cover[s:s + 4096])
        if time.perf_counter() - start > sc.max_seconds:
            truncated = True
            break
    rounds = 0
    best_so_far = np.inf
    for _ in range(sc.refine_rounds):
        if time.perf_counter() - start > sc.max_seconds or sum(len(s) for s in seen) >= budget:
            truncated = True
            break
        all_layouts = np.concatenate(seen)
        all_keys = np.concatenate(keys)
        finite = np.isfinite(all_keys)
        if not finite.any():
            break
        order = np.argsort(all_keys, kind="stable")
        top = all_layouts[order[: min(64, int(finite.sum()))]]
        moved = run(_neighbours(top, usable, face_id, points, per_contact=4, rng=rng))
        rounds += 1
        best_now = float(np.min(np.concatenate(keys)))
        if len(moved) == 0 or best_now >= best_so_far:
            break
        best_so_far = best_now
    layouts = np.concatenate(seen) if seen else np.zeros((0, m), dtype=np.int64)
    return SearchOutcome(layouts, "budgeted", combinations, rounds, truncated)
