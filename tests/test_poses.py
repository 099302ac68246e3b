"""Which set-up pose the default study builds: a pose the part seldom rests in only when clearly
better, and the next pose when the first builds nothing."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import fixturekit as fk
from fixturekit.config import StudyConfig
from fixturekit.errors import ConfigError
from fixturekit.study import pipeline
from fixturekit.study.setup import Pose, pose_order


def _poses(*probabilities):
    return [Pose((0.0, 0.0, 1.0), f"stable pose {k + 1}", p) for k, p in enumerate(probabilities)]


def test_a_seldom_pose_must_be_clearly_better():
    # the idler riser's three poses: upside down, laid flat, standing on its 12.7 mm edge (p = 0.046)
    poses = _poses(0.453, 0.440, 0.046)
    # 385 N on the edge is not 20% under 400 N laid flat (385 / 0.8 = 481 N): flat, upside down, edge
    assert pose_order(poses, [469.4, 399.6, 385.4], 0.2) == [1, 0, 2]
    # with no margin the least force wins
    assert pose_order(poses, [469.4, 399.6, 385.4], 0.0) == [2, 1, 0]
    # 300 N on the edge is (300 / 0.8 = 375 N < 399.6 N)
    assert pose_order(poses, [469.4, 399.6, 300.0], 0.2) == [2, 1, 0]
    # a pose without a fixture comes last whatever its probability, ties keep the given order
    assert pose_order(poses, [np.inf, 400.0, 400.0 * 0.8], 0.2) == [1, 2, 0]
    assert pose_order(_poses(0.5, 0.5), [400.0, 400.0], 0.2) == [0, 1]
    # poses as likely as one another (a cube's faces) are compared by force alone
    assert pose_order(_poses(0.2, 0.17, 0.16), [300.0, 290.0, 310.0], 0.2) == [1, 0, 2]
    # a given pose (no probability) is never seldom
    given = [Pose((0.0, 0.0, 1.0), "given"), *_poses(0.9)]
    assert pose_order(given, [400.0, 390.0], 0.2) == [1, 0]


def test_the_margin_and_the_poses_built_are_checked():
    with pytest.raises(ConfigError, match=r"setup.seldom_pose_margin must be in \[0, 1\)"):
        StudyConfig().replace(**{"setup.seldom_pose_margin": 1.0})
    with pytest.raises(ConfigError, match=r"setup.build_poses"):
        StudyConfig().replace(**{"setup.build_poses": 0})


#: a plate on its two flat poses (face up, face down: as likely, and both build), kept cheap
_PLATE = StudyConfig(units="mm").replace(**{"setup.poses": 2, "setup.build_poses": 2, "search.refine_rounds": 0,
                                           "hardware.snap_top": 1, "hardware.build_top": 1})


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    path = tmp_path_factory.mktemp("poses") / "plate.stl"
    trimesh.creation.box((80.0, 60.0, 20.0)).export(path)
    return path


def _pose_key(up) -> tuple:
    return tuple(np.round(np.asarray(up, dtype=float), 6))


def test_the_next_pose_is_built_only_when_the_first_builds_nothing(plate, monkeypatch):
    result = fk.run_study(plate, _PLATE)
    setup = result.summary["setup"]
    tried = setup["poses_tried"]
    assert len(tried) == 2 and result.summary["hardware"]["rank_1"]["buildable"]
    first = pose_order([Pose(tuple(t["up"]), t["source"], t["probability"]) for t in tried],
                       [np.inf if t["best_key"] is None else t["best_key"] for t in tried],
                       _PLATE.setup.seldom_pose_margin)[0]
    # the first pose in pose_order built: it is the study's, and the other was not built
    assert _pose_key(setup["up"]) == _pose_key(tried[first]["up"])
    assert tried[first]["built"] is True and tried[1 - first]["built"] is None

    # the first pose's build made to fail: the study builds the other pose and says so (it
    # would not with setup.build_poses = 1, the default, which builds only the first)
    real = pipeline._build_stages
    calls = []

    def first_fails(ctx, config, run, pose, catalogs, part, t_search):
        staged, cats = real(ctx, config, run, pose, catalogs, part, t_search)
        calls.append(pose.up)
        if len(calls) == 1:
            return (*staged[:-1], None), cats
        return staged, cats

    monkeypatch.setattr(pipeline, "_build_stages", first_fails)
    again = fk.run_study(plate, _PLATE)
    tried2 = again.summary["setup"]["poses_tried"]
    assert len(calls) == 2
    assert tried2[first]["built"] is False and tried2[1 - first]["built"] is True
    assert _pose_key(again.summary["setup"]["up"]) == _pose_key(tried2[1 - first]["up"])
    assert again.summary["hardware"]["rank_1"]["buildable"] and again.shop is not None
