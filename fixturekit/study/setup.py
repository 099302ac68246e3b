"""The set-up pose: which way is up when the part sits on the baseplate.

``setup.up`` names it, or "auto" lets the study try the part's stable resting poses
(:func:`trimesh.poses.compute_stable_poses`, most probable first) and keep the one whose fixture
ranks best (:func:`pose_order`: a pose the part seldom rests in must be clearly better than one it
rests in often, and the study builds the next pose when the first builds nothing). :func:`setup_transform` is the 4x4 matrix from part coordinates to the set-up frame
(+z up, x and y on the plate, the origin under the centre of mass on the plane of the part's lowest
point), which summary.json records.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ..config import StudyConfig, format_direction
from ..errors import ConfigError
from ..fixture.columns import setup_axes
from ..geometry.candidates import keep_free_faces

__all__ = ["Pose", "candidate_poses", "pose_order", "setup_transform", "with_pose"]

#: poses whose up directions are closer than this (degrees) are one pose
_SAME_POSE_DEG = 5.0
#: a stable pose is *seldom* when its probability is under this share of the most probable pose's
_SELDOM_SHARE = 0.25


@dataclass(frozen=True)
class Pose:
    """A set-up pose: the part's up direction (part coordinates) and where it came from."""

    up: tuple[float, float, float]
    #: "given" (setup.up) or "stable pose k of n"
    source: str
    #: the pose's probability among the stable poses (None when given)
    probability: float | None = None


def candidate_poses(part, config: StudyConfig, faces=None) -> list[Pose]:
    """The poses a study tries: ``setup.up``, or up to ``setup.poses`` stable resting poses.

    With ``faces``, stable poses that rest on a planar face (one looking down within
    ``setup.primary_angle_deg``) come first: a 3-2-1 primary datum needs one. A primary datum named
    in ``fixture.primary`` is set on the plate: the first pose is the one with it looking down
    (a stable pose where there is one).
    """
    given = config.setup.up_vector()
    if given is not None:
        return [Pose(tuple(float(x) + 0.0 for x in given), "given")]
    transforms, probs = trimesh.poses.compute_stable_poses(part.mesh)
    ups, out = [], []
    for k, (T, prob) in enumerate(zip(transforms, probs, strict=True)):
        up = np.asarray(T[2, :3], dtype=float)
        up /= np.linalg.norm(up)
        if any(float(up @ u) > np.cos(np.radians(_SAME_POSE_DEG)) for u in ups):
            continue
        ups.append(up)
        # + 0.0: no -0 in summary.json or the report
        out.append(Pose(tuple(float(x) + 0.0 for x in up), f"stable pose {k + 1} of {len(probs)}", float(prob)))
    if not out:
        out = [Pose((0.0, 0.0, 1.0), "the part's +z (no stable pose found)")]
    named = _named_primary_up(config, faces)
    if named is not None:
        cos_primary = np.cos(np.radians(config.setup.primary_angle_deg))
        resting = [pose for pose in out if float(np.asarray(pose.up) @ named) >= cos_primary]
        first = resting[0] if resting else Pose(tuple(float(x) + 0.0 for x in named), "the named primary datum down")
        return [first, *[pose for pose in out if pose is not first]][: config.setup.poses]
    if faces is not None:
        cos_primary = np.cos(np.radians(config.setup.primary_angle_deg))
        planar = [f for f in range(len(faces.area)) if faces.kind[f] == "planar"]

        def rests_on_a_face(pose: Pose) -> bool:
            return any(-np.asarray(faces.normal[f]) @ np.asarray(pose.up) >= cos_primary for f in planar)

        out = sorted(out, key=lambda pose: not rests_on_a_face(pose))
    return out[: config.setup.poses]


def _named_primary_up(config: StudyConfig, faces) -> np.ndarray | None:
    """The up direction that sets ``fixture.primary``'s largest planar face on the plate, or None."""
    sel = str(config.fixture.primary).strip()
    if faces is None or not sel or config.fixture.scheme == "free":
        return None
    try:
        ids = [int(f) for f in keep_free_faces(faces, (sel,)) if faces.kind[f] == "planar"]
    except ConfigError:
        return None                 # the scheme says what is wrong with the selector
    if not ids:
        return None
    f = max(ids, key=lambda k: faces.area[k])
    return -np.asarray(faces.normal[f], dtype=float) / np.linalg.norm(faces.normal[f])


def pose_order(poses: list[Pose], keys, margin: float) -> list[int]:
    """The poses' indices, the one to build first: least key (a fixture's total clamp force, or p),
    a seldom pose's key counted ``1 / (1 - margin)`` times.

    A part laid on its side rests there seldom (trimesh's probability of the pose, under a quarter
    of the most probable one's); a shop sets it on a face it rests on often unless the other is
    clearly better. So the idler riser, whose best fixture stands on its 12.7 mm edge at 385 N
    against 400 N laid flat, is laid flat (with ``setup.seldom_pose_margin`` 0.2: 385 N is not
    under 0.8 x 400 N). Poses without a fixture (key inf) come last, in the given order.
    """
    probs = [1.0 if pose.probability is None else float(pose.probability) for pose in poses]
    top = max(probs, default=1.0)

    def weighted(k: int) -> float:
        key = float(keys[k])
        return key / (1.0 - margin) if probs[k] < _SELDOM_SHARE * top and np.isfinite(key) else key

    return sorted(range(len(poses)), key=lambda k: (weighted(k), k))


def with_pose(config: StudyConfig, pose: Pose) -> StudyConfig:
    """The configuration with ``setup.up`` set to the pose's direction."""
    return config.replace(**{"setup.up": format_direction(pose.up)})


def setup_transform(part, up) -> np.ndarray:
    """(4, 4) part coordinates -> the set-up frame (+z up; origin under the centre of mass, on the
    plane of the part's lowest point)."""
    axes = setup_axes(up)                       # rows: the set-up frame's x, y, z in part coordinates
    T = np.eye(4)
    T[:3, :3] = axes
    rotated = np.asarray(part.mesh.vertices) @ axes.T
    com = axes @ np.asarray(part.mesh.center_mass, dtype=float)
    T[:3, 3] = [-com[0], -com[1], -float(np.min(rotated[:, 2]))]
    return T
