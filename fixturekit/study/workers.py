"""Worker processes inside one study: its per-candidate, per-layout and LP work split over the cores.

What a study does many times over, one candidate or one layout at a time, runs here:

- the per-candidate access checks (:func:`fixturekit.access.checks.candidate_verdicts`, split
  over the candidates) and the fixel-fixel distances of the pair table (split over the pairs),
- the closure LP batches (:func:`fixturekit.closure.ray_shooting_batch`),
- the clamping LPs of a scheme's layouts (:func:`fixturekit.fixture.clamping.total_clamp_forces`),
- the refinement by p (:func:`fixturekit.planning.refine.refine_layouts`) and towards a lighter
  clamping (:func:`fixturekit.planning.clamp_refine.refine_fixtures`),
- the fixture analysis of the best layouts (:meth:`StudyWorkers.starmap`, the seam of
  :func:`fixturekit.fixture.columns.fixture_columns`).

Each is a pure function of its arrays, one candidate or one layout at a time, so the work split
into pieces and run in other processes gives the values it gives in one piece. With one worker,
or work too small to pay for the hand-off, everything runs in this process, so the result never
depends on the number of workers.

The processes are one :class:`fixturekit._shared.pool.WorkerPool` per study (one BLAS thread
each, dying with their parent; a script that would be re-run in each worker is refused at once),
forked from this process's forkserver, which imports this module (numpy, cvxpy, FCL, trimesh)
once for every worker of every study, and warmed up as soon as the pool opens, so start-up is
paid once and overlaps the study's first stages. A large object that many pieces need (the part's mesh, its face
surface) is pickled once here and unpickled once per worker (:meth:`StudyWorkers.ship`).
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import dataclasses
import itertools
import logging
import os
import pickle
import threading
from collections.abc import Callable, Sequence

import numpy as np

from .._shared.pool import WorkerPool
from ..access.checks import CandidateVerdicts, candidate_verdicts, check_candidates
from ..closure.ray_shooting import ClosureBatch, ray_shooting_batch
from ..fixture.clamping import total_clamp_forces
from ..planning.clamp_refine import ClampRefineOutcome, refine_fixtures
from ..planning.refine import RefineOutcome, refine_layouts

__all__ = ["StudyWorkers"]

log = logging.getLogger(__name__)

#: a closure batch smaller than this many layouts per worker is scored here (the hand-off costs more)
_MIN_PER_WORKER = 256
#: candidates per piece of the access checks (each piece builds the part's BVH again)
_MIN_CANDIDATES = 64
#: clamping LPs per piece (each is ~10-80 ms: two already pay for the hand-off)
_MIN_CLAMP_LPS = 2
#: pieces per worker of the per-layout work, so that uneven layouts still share out evenly
_PIECES_PER_WORKER = 4
#: objects a worker keeps from :meth:`StudyWorkers.ship` (the newest)
_RECEIVED_KEPT = 8

#: in a worker: the shipped objects received, by key, newest last
_RECEIVED: collections.OrderedDict = collections.OrderedDict()
_KEYS = itertools.count()


def _received(key: int, blob: bytes):
    """In a worker: the shipped object of ``key``, unpickled the first time it arrives."""
    if key in _RECEIVED:
        _RECEIVED.move_to_end(key)
        return _RECEIVED[key]
    obj = pickle.loads(blob)
    _RECEIVED[key] = obj
    while len(_RECEIVED) > _RECEIVED_KEPT:
        _RECEIVED.popitem(last=False)
    return obj


class _Shipped:
    """An object pickled once in the study's process; a worker unpickles it once, by its key."""

    __slots__ = ("blob", "key", "obj")

    def __init__(self, obj) -> None:
        self.obj = obj
        self.key = next(_KEYS)
        self.blob = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)

    def __reduce__(self):
        return _received, (self.key, self.blob)


def _warm_up() -> int:
    # the first LPs compile cvxpy's problem for DAQP and load HiGHS: do it before the study needs it
    ray_shooting_batch(np.array([[[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]]),
                       np.array([[[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]]]))
    total_clamp_forces(np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0.5, 0.5, 1]]]),
                       np.array([[[0.0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, -1]]]),
                       ["locator", "locator", "locator", "clamp"], np.array([[0.0, 0, -1, 0, 0, 0]]), mu=0.3)
    return 0


def _starmap_piece(fn: Callable, arguments: Sequence[tuple]) -> list:
    return [fn(*args) for args in arguments]


def _concat(cls, parts: list, **fixed):
    """One dataclass of ``cls`` from pieces: every array field concatenated, ``fixed`` as given."""
    return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                  for f in dataclasses.fields(cls) if f.name not in fixed}, **fixed)


class StudyWorkers:
    """Run a study's per-candidate, per-layout and LP work on ``workers`` processes (1: in this process).

    Use as a context manager; the processes end with it.
    """

    def __init__(self, workers: int = 1) -> None:
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers = workers
        self._pool: WorkerPool | None = None
        self._shipped: dict[int, _Shipped] = {}
        #: the workers' calls not yet done (a worker is given a call only when one of them ends)
        self._busy: list[cf.Future] = []
        self._warming: list[cf.Future] = []
        #: set once the processes are asked to start and warm up (until then, everything runs here)
        self._opened = threading.Event()
        self._open_error: BaseException | None = None
        self._opener: threading.Thread | None = None
        if workers > 1:
            # forked from one server that imported this module once (spawned where there is none)
            self._pool = WorkerPool(workers, start_method="forkserver", preload=(__name__,),
                                    what=f"run_study(..., workers={workers})")
            # starting the processes waits for the server's imports: not on the study's time
            self._opener = threading.Thread(target=self._open, name="study-workers", daemon=True)
            self._opener.start()
        else:
            self._opened.set()
        #: whether this process may compute beside warm workers without taking a worker's core
        self._spare_core = len(os.sched_getaffinity(0)) > workers if hasattr(os, "sched_getaffinity") \
            else (os.cpu_count() or 1) > workers

    def __enter__(self) -> StudyWorkers:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _open(self) -> None:
        try:
            self._warming = [self._pool.submit(_warm_up) for _ in range(self.workers)]
            self._busy = list(self._warming)
        except BaseException as exc:   # raised in the study's own thread, at the first split
            self._open_error = exc
        finally:
            self._opened.set()

    def wait_ready(self) -> None:
        """Block until every worker has started and warmed up (for benchmarks and tests: a study
        never waits for it)."""
        self._opened.wait()
        cf.wait(self._warming)

    def close(self) -> None:
        if self._opener is not None:
            self._opener.join()
            self._opener = None
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        self._shipped.clear()

    # -- splitting -------------------------------------------------------------------------------

    def _bounds(self, n: int, min_per_piece: int, pieces_per_worker: int = 1) -> list[tuple[int, int]]:
        """[a, b) pieces of n items: one piece (run here) without workers or when n is small."""
        if self._pool is None or n < 2 * min_per_piece:
            return [(0, n)]
        k = min(self.workers * pieces_per_worker, n // min_per_piece)
        bounds = np.linspace(0, n, k + 1).astype(int)
        return list(itertools.pairwise(int(b) for b in bounds))

    def _gather(self, fn: Callable, calls: list[tuple[tuple, dict]]) -> list:
        """``fn(*args, **kwargs)`` of every call, the results in order.

        A worker gets a call only when it has nothing else to do (its warm-up included), first
        calls first. While a worker is still starting up, or when the machine has a core to spare
        beyond the workers, this process (which would only wait) runs the last calls itself. So
        workers still starting up hold up nothing, a long piece on one worker does not stop the
        others, and each call runs exactly once, somewhere.
        """
        todo = collections.deque(range(len(calls)))
        running: dict[cf.Future, int] = {}
        results: dict[int, object] = {}
        while todo or running:
            opened = self._opened.is_set()
            if opened and self._open_error is not None:
                raise self._open_error
            for future in [f for f in running if f.done()]:
                results[running.pop(future)] = future.result()
            self._busy = [f for f in self._busy if not f.done()]
            while opened and todo and len(self._busy) < self.workers:
                i = todo.popleft()
                args, kwargs = calls[i]
                future = self._pool.submit(fn, *args, **kwargs)
                running[future] = i
                self._busy.append(future)
            warming = not opened or any(not f.done() for f in self._warming)
            if todo and (self._spare_core or warming):
                i = todo.pop()
                args, kwargs = calls[i]
                results[i] = fn(*(a.obj if isinstance(a, _Shipped) else a for a in args), **kwargs)
            elif running:
                cf.wait([*running, *(f for f in self._warming if not f.done())], return_when=cf.FIRST_COMPLETED)
        return [results[i] for i in range(len(calls))]

    def ship(self, obj):
        """``obj`` as the workers should get it: pickled once here, unpickled once per worker.

        For large arguments that many pieces share (a mesh, a face surface); in this process the
        object itself. The same object is shipped once per study.
        """
        if self._pool is None:
            return obj
        shipped = self._shipped.get(id(obj))
        if shipped is None or shipped.obj is not obj:
            shipped = self._shipped[id(obj)] = _Shipped(obj)
        return shipped

    def starmap(self, fn: Callable, arguments: Sequence[tuple]) -> list:
        """``[fn(*args) for args in arguments]``, split over the workers (fn and args must pickle)."""
        arguments = list(arguments)
        pieces = self._bounds(len(arguments), 1, _PIECES_PER_WORKER)
        if len(pieces) == 1:
            return _starmap_piece(fn, arguments)
        parts = self._gather(_starmap_piece, [((fn, arguments[a:b]), {}) for a, b in pieces])
        return [r for part in parts for r in part]

    # -- the study's work ------------------------------------------------------------------------

    def access(self, mesh, points: np.ndarray, normals: np.ndarray, config, *,
               keep_free_triangles: np.ndarray | None = None):
        """:func:`check_candidates` of n candidates: their per-candidate checks and the pair table's
        FCL distances split over the workers."""
        pieces = self._bounds(len(points), _MIN_CANDIDATES, _PIECES_PER_WORKER)
        if len(pieces) == 1:
            return check_candidates(mesh, points, normals, config, keep_free_triangles=keep_free_triangles)
        shipped = self.ship(mesh)
        parts = self._gather(candidate_verdicts, [
            ((shipped, points[a:b], normals[a:b], config), {"keep_free_triangles": keep_free_triangles})
            for a, b in pieces])
        return check_candidates(mesh, points, normals, config, keep_free_triangles=keep_free_triangles,
                                verdicts=CandidateVerdicts.concat(parts), starmap=self.starmap)

    def closure(self, points: np.ndarray, normals: np.ndarray, **kwargs) -> ClosureBatch:
        """:func:`ray_shooting_batch` of (K, m, 3) layouts, split over the workers."""
        pieces = self._bounds(len(points), _MIN_PER_WORKER)
        if len(pieces) == 1:
            return ray_shooting_batch(points, normals, **kwargs)
        parts = self._gather(ray_shooting_batch, [((points[a:b], normals[a:b]), kwargs) for a, b in pieces])
        return _concat(ClosureBatch, parts)

    def clamp_totals(self, points: np.ndarray, normals: np.ndarray, roles: np.ndarray, loads: np.ndarray,
                     **kwargs) -> np.ndarray:
        """:func:`total_clamp_forces` of (K, m, 3) layouts with (K, m) roles, split over the workers."""
        pieces = self._bounds(len(points), _MIN_CLAMP_LPS, _PIECES_PER_WORKER)
        if len(pieces) == 1:
            return total_clamp_forces(points, normals, roles, loads, **kwargs)
        parts = self._gather(total_clamp_forces, [((points[a:b], normals[a:b], roles[a:b], loads), kwargs)
                                                  for a, b in pieces])
        return np.concatenate(parts)

    def refine(self, surface, points, normals, face_id, **kwargs) -> RefineOutcome:
        """:func:`refine_layouts` of K layouts, one piece per worker (same result as one piece)."""
        K = len(points)
        if self._pool is None or K < 2:
            return refine_layouts(surface, points, normals, face_id, **kwargs)
        bounds = np.linspace(0, K, min(self.workers, K) + 1).astype(int)
        shipped = self.ship(surface)
        parts = self._gather(refine_layouts, [
            ((shipped, points[a:b], normals[a:b], face_id[a:b]), dict(kwargs, first_index=int(a)))
            for a, b in itertools.pairwise(bounds)])
        evaluated = sum(p.evaluated for p in parts)
        merged = _concat(RefineOutcome, parts, evaluated=evaluated, history=None)
        history = np.array([[evaluated, float(np.min(merged.p))]])
        return dataclasses.replace(merged, history=history)

    def refine_fixtures(self, surface, points, normals, face_id, roles, loads, **kwargs) -> ClampRefineOutcome:
        """:func:`refine_fixtures` of K layouts, one layout per piece (each refines alone)."""
        pieces = self._bounds(len(points), 1, len(points))
        if len(pieces) == 1:
            return refine_fixtures(surface, points, normals, face_id, roles, loads, **kwargs)
        shipped = self.ship(surface)
        parts = self._gather(refine_fixtures, [
            ((shipped, points[a:b], normals[a:b], face_id[a:b], roles[a:b], loads), kwargs) for a, b in pieces])
        return _concat(ClampRefineOutcome, parts, evaluated=sum(p.evaluated for p in parts))
