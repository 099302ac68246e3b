"""One study on several processes (issue 22): the same tables whatever the number of workers.

The study's workers run its per-candidate access checks, closure and clamping LPs, both
refinements and the fixture analysis in pieces (fixturekit/study/workers.py). Each piece is a pure
function of its arrays, so the tables must not depend on how the work was split or where each
piece ran: every non-float column identical, every float within 1e-9 relative.
"""

from __future__ import annotations

import collections
import os
from typing import ClassVar

import numpy as np
import pytest
import trimesh

from fixturekit import StudyConfig, run_study
from fixturekit.access import checks
from fixturekit.access.checks import check_candidates
from fixturekit.study import pipeline
from fixturekit.study.evaluate import Timer
from fixturekit.study.prepare import prepare_part
from fixturekit.study.workers import StudyWorkers

#: a cheap default (3-2-1) study: a few refinement rounds, the best two fixtures snapped and built
CHEAP = StudyConfig().replace(**{"setup.poses": 1, "search.refine_rounds": 4, "hardware.build_top": 2, "hardware.snap_top": 2,
                                 "search.max_seconds": 1e4})
REL = 1e-9


def _block(tmp_path):
    mesh = trimesh.creation.box(extents=(100.0, 60.0, 40.0))
    mesh.apply_translation((50.0, 30.0, 20.0))
    path = tmp_path / "block.stl"
    mesh.export(path)
    return path


class _Warm(StudyWorkers):
    """StudyWorkers that wait for their warm-up and count the calls handed to a worker, by function."""

    submitted: ClassVar[collections.Counter] = collections.Counter()

    def __init__(self, workers: int = 1) -> None:
        super().__init__(workers)
        self.wait_ready()
        if self._pool is not None:
            submit = self._pool.submit

            def counted(fn, /, *args, **kwargs):
                _Warm.submitted[fn.__name__] += 1
                return submit(fn, *args, **kwargs)

            self._pool.submit = counted


def _same_table(a, b) -> None:
    assert list(a.columns) == list(b.columns) and a.shape == b.shape
    floats = [c for c in a.columns if a[c].dtype.kind == "f"]
    assert a.drop(columns=floats).equals(b.drop(columns=floats))
    x, y = a[floats].to_numpy(), b[floats].to_numpy()
    assert np.array_equal(np.isnan(x), np.isnan(y))
    assert np.array_equal(np.isinf(x), np.isinf(y))
    ok = np.isfinite(x)
    assert np.all(np.abs(x[ok] - y[ok]) <= REL * np.maximum(np.abs(x[ok]), np.abs(y[ok])))


def _same_json(a, b) -> None:
    """Equal JSON-like values: floats within REL (NaN equal to NaN), everything else identical."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys()
        for k in a:
            _same_json(a[k], b[k])
    elif isinstance(a, list | tuple):
        assert isinstance(b, list | tuple) and len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same_json(x, y)
    elif isinstance(a, float) and not isinstance(b, bool):
        assert (np.isnan(a) and np.isnan(b)) or a == b or abs(a - b) <= REL * max(abs(a), abs(b))
    else:
        assert a == b


def test_a_study_on_two_workers_gives_the_tables_of_one(tmp_path, monkeypatch):
    part = _block(tmp_path)
    one = run_study(part, CHEAP, workers=1)
    _Warm.submitted.clear()
    monkeypatch.setattr(pipeline, "StudyWorkers", _Warm)
    two = run_study(part, CHEAP, workers=2)
    # every kind of piece went to a worker at least once (the rest ran in the study's process)
    assert {"candidate_verdicts", "total_clamp_forces", "refine_fixtures", "_starmap_piece"} <= set(_Warm.submitted)
    assert two.summary["search"]["scheme"]["refined"] >= 2
    _same_table(one.layouts, two.layouts)
    _same_table(one.contacts, two.contacts)
    assert one.summary["counts"] == two.summary["counts"]
    for key in ("fixture", "best", "verdict", "hardware", "setup"):
        _same_json(one.summary[key], two.summary[key])
    assert one.summary["hardware"]["snapped"] >= 1


def test_split_access_checks_equal_one_piece(tmp_path, monkeypatch):
    # small pieces of the pair table too, so that its FCL distances are split as well
    monkeypatch.setattr(checks, "_PAIR_PIECE", 16)
    part, config, faces, candidates, kept = prepare_part(_block(tmp_path), StudyConfig(), Timer())
    keep = np.flatnonzero(np.isin(faces.triangle_face, kept))
    assert len(candidates.points) >= 128            # enough for several pieces
    whole = check_candidates(part.mesh, candidates.points, candidates.normals, config, keep_free_triangles=keep)
    with StudyWorkers(2) as cold:
        # the workers are still starting up (seconds): this process runs every piece meanwhile
        assert set(cold.starmap(os.getpid, [()] * 16)) == {os.getpid()}
    with _Warm(2) as workers:
        _Warm.submitted.clear()
        split = workers.access(part.mesh, candidates.points, candidates.normals, config, keep_free_triangles=keep)
        assert {"candidate_verdicts", "_starmap_piece"} <= set(_Warm.submitted)
        # warm workers get the pieces
        assert set(workers.starmap(os.getpid, [()] * 16)) - {os.getpid()}
    for name in whole.__dataclass_fields__:
        a, b = getattr(whole, name), getattr(split, name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), name
        else:
            assert a == b, name


def test_study_workers_refuse_a_bad_count():
    with pytest.raises(ValueError, match="workers"):
        StudyWorkers(0)
