"""Access verdicts on real CAD parts, re-checked by queries independent of FCL.

Every OK candidate is re-checked with trimesh: rays cast along the fixel's axis and through its
approach corridor from just outside the contact must leave the part, and points of the fixel's
body must lie outside the part and at least the part clearance away from it. Every rejected
candidate must have a witness: some point of its fixel (tip lifted off the contact) or corridor
inside the part or within a small tolerance of its surface.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from fixturekit.access import check_candidates, check_layouts
from fixturekit.config import StudyConfig, resolve_lengths
from fixturekit.fixels import fixel_solids
from fixturekit.status import OK, STATUSES, TOO_CLOSE

#: the watertight single-body parts of ../shared/realparts (multibody.stl and soup.stl excluded)
PARTS = [
    "20mm-xyz-cube.stl", "7_8ths_cube.stl", "angle_block.STL", "busted.STL", "featuretype.STL",
    "idler_riser.STL", "octagonal_pocket.stl", "plate_holes.STL",
    "round.stl", pytest.param("numpystl_rear_case.stl", marks=pytest.mark.slow),
]
N_CANDIDATES = 36


def _load(path) -> trimesh.Trimesh:
    mesh = trimesh.load(path, force="mesh")
    mesh.merge_vertices()
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, path
    return mesh


def _study(realparts_dir, name):
    mesh = _load(realparts_dir / name)
    config = resolve_lengths(StudyConfig(), float(np.linalg.norm(mesh.extents)))
    points, tri = trimesh.sample.sample_surface(mesh, N_CANDIDATES, seed=7)
    access = check_candidates(mesh, points, -mesh.face_normals[tri], config)
    return mesh, config, access


class _Distance:
    """Point-to-surface distances with a vertex KD-tree in front of trimesh's exact query.

    Any point of a triangle lies within the triangle's longest edge of one of its vertices, so
    ``d_vertex - longest_edge <= d_surface <= d_vertex``; the exact query runs only where those
    bounds do not decide.
    """

    def __init__(self, mesh: trimesh.Trimesh):
        self.mesh = mesh
        self.tree = cKDTree(mesh.vertices)
        self.edge = float(mesh.edges_unique_length.max())

    def all_at_least(self, points: np.ndarray, least: float) -> bool:
        d_vertex, _ = self.tree.query(points)
        unsure = d_vertex - self.edge < least
        if not unsure.any():
            return True
        return bool(trimesh.proximity.closest_point(self.mesh, points[unsure])[1].min() >= least)

    def any_within(self, points: np.ndarray, tol: float) -> bool:
        d_vertex, _ = self.tree.query(points)
        if (d_vertex <= tol).any():
            return True
        unsure = d_vertex - self.edge <= tol
        return bool(unsure.any() and trimesh.proximity.closest_point(self.mesh, points[unsure])[1].min() <= tol)


def _placed_samples(mesh: trimesh.Trimesh, pose: np.ndarray, count: int, seed: int) -> np.ndarray:
    pts, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return trimesh.transform_points(pts, pose)


@pytest.mark.parametrize("name", PARTS)
def test_every_verdict_survives_an_independent_check(realparts_dir, name):
    mesh, config, access = _study(realparts_dir, name)
    fx, ac = config.fixel, config.access
    s = fixel_solids(fx)
    diagonal = float(np.linalg.norm(mesh.extents))
    top = fx.length + fx.stroke
    distance = _Distance(mesh)
    ok = np.flatnonzero(access.status == OK)
    assert 0 < len(ok), f"{name}: no candidate passed"
    # corridor rays: the axis from just off the contact, and 16 rays at 0.5 and 0.95 of the body
    # radius from the height where the corridor is that wide (top of the tip's chamfer)
    z_full = s.tip_height + max(fx.body_radius - s.tip.bounds[1, 0], 0.0)
    angles = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.concatenate([f * fx.body_radius * np.c_[np.cos(angles), np.sin(angles)] for f in (0.5, 0.95)])
    local_origins = np.vstack([[0, 0, ac.contact_allowance], np.c_[ring, np.full(len(ring), z_full)]])
    reach = np.r_[top - ac.contact_allowance, np.full(len(ring), top - z_full)]
    for i in ok:
        pose = access.transforms[i]
        origins = trimesh.transform_points(local_origins, pose)
        axis = np.tile(pose[:3, 2], (len(origins), 1))
        hits, ray_index, _ = mesh.ray.intersects_location(origins, axis)
        along = np.einsum("ij,ij->i", hits - origins[ray_index], axis[ray_index])
        assert not np.any(along < reach[ray_index]), f"{name}: candidate {i} corridor ray meets the part"
        body = np.vstack([_placed_samples(s.body, pose, 300, int(i)),
                          trimesh.transform_points(s.tip.vertices + np.array([0, 0, 2 * ac.contact_allowance]), pose)])
        assert not mesh.contains(body).any(), f"{name}: candidate {i} fixel point inside the part"
        assert distance.all_at_least(body[:300], ac.part_clearance * (1 - 1e-6)), \
            f"{name}: candidate {i} body too close"
    # every rejection has a witness in the fixel (tip lifted) or its corridor
    tol = 0.01 * diagonal
    for i in np.flatnonzero(access.status != OK):
        pose = access.transforms[i]
        lift = np.eye(4)
        lift[2, 3] = ac.contact_allowance
        pts = np.vstack([_placed_samples(s.corridor, pose, 2000, int(i)),
                         _placed_samples(s.full, pose @ lift, 1000, int(i))])
        assert mesh.contains(pts).any() or distance.any_within(pts, tol), \
            f"{name}: candidate {i} {access.status[i]} without a witness"


def test_layouts_on_a_real_part_agree_with_brute_force_fcl(realparts_dir, rng):
    _, config, access = _study(realparts_dir, "featuretype.STL")
    s = fixel_solids(config.fixel)
    layouts = np.array([rng.choice(N_CANDIDATES, 4, replace=False) for _ in range(150)])
    la = check_layouts(access, layouts, config)
    order = {code: i for i, code in enumerate(STATUSES)}
    seen = set()
    for k, layout in enumerate(layouts):
        manager = trimesh.collision.CollisionManager()
        for j, c in enumerate(layout):
            manager.add_object(f"f{j}", s.full, transform=access.transforms[c])
        pair = manager.min_distance_internal()
        bad = [c for c in layout if access.status[c] != OK]
        expected = (access.status[min(bad, key=lambda c: order[access.status[c]])] if bad
                    else TOO_CLOSE if pair < config.access.fixel_clearance else OK)
        assert la.status[k] == expected
        seen.add(expected)
        least = min(pair, access.clearance[layout].min())
        if least < access.pair_exact_below:
            assert la.min_clearance[k] == pytest.approx(least, abs=1e-6 * config.fixel.length)
    assert OK in seen and len(seen) > 1
