"""Candidate contacts: on the surface, inward normals, insets, spacing, keep-free selectors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from fixturekit.access import solids
from fixturekit.access.fixels import contact_radius
from fixturekit.config import CandidateConfig, StudyConfig, resolve_lengths
from fixturekit.errors import ConfigError
from fixturekit.geometry.candidates import CandidateSet, keep_free_faces, sample_candidates
from fixturekit.geometry.faces import segment_faces
from fixturekit.io.part import load_part, part_from_mesh


def _setup(mesh, config=None):
    part = part_from_mesh(mesh)
    faces = segment_faces(part)
    config = resolve_lengths(config or StudyConfig(), part.diagonal)
    return part, faces, config, sample_candidates(part, faces, config)


def _box(size=(40.0, 30.0, 20.0)):
    return solids.to_trimesh(solids.box(size))


def _check_on_surface_and_inward(part, cands: CandidateSet) -> None:
    assert len(cands) > 0
    _, distance, _ = trimesh.proximity.closest_point(part.mesh, cands.points)
    assert distance.max() < 1e-9 * part.diagonal
    np.testing.assert_allclose(np.linalg.norm(cands.normals, axis=1), 1, atol=1e-12)
    step = 1e-3 * part.diagonal
    assert part.mesh.contains(cands.points + step * cands.normals).all()
    assert not part.mesh.contains(cands.points - step * cands.normals).any()


@pytest.mark.parametrize("name", ["block_pocket_holes.stl", "l_bracket.stl", "flange.stl",
                                  "stepped_shaft.stl", "ingot.stl", "jar.stl"])
def test_example_parts_candidates_on_surface_pointing_inward(parts_dir, name):
    part = load_part(parts_dir / name)
    faces = segment_faces(part)
    cands = sample_candidates(part, faces, StudyConfig())
    _check_on_surface_and_inward(part, cands)
    # a body of revolution's round side gets its rings besides: 24 a ring, at most 3 rings
    rings = 3 * 24 if part.revolution is not None else 0
    assert np.all(cands.per_face() <= StudyConfig().candidates.max_per_face + rings)


def test_box_insets_spacing_and_normals_are_exact():
    config = StudyConfig().replace(**{"candidates.spacing": 4.0, "fixel.tip_radius": 1.5,
                                      "candidates.inset_margin": 0.5, "candidates.max_per_face": 1000})
    part, faces, config, cands = _setup(_box(), config)
    _check_on_surface_and_inward(part, cands)
    assert cands.inset == pytest.approx(2.0) and cands.spacing == pytest.approx(4.0)
    lo, hi = part.mesh.bounds
    for f in range(len(faces)):
        on = cands.face_id == f
        pts = cands.points[on]
        assert len(pts) > 0
        # the inward normal is minus the face's outward normal
        np.testing.assert_allclose(cands.normals[on], np.tile(-faces.normal[f], (on.sum(), 1)), atol=1e-12)
        # independent inset check: distance to the face's rectangle edges, along its own axes
        axis = int(np.argmax(np.abs(faces.normal[f])))
        others = [a for a in range(3) if a != axis]
        to_edge = np.minimum(pts[:, others] - lo[others], hi[others] - pts[:, others]).min(axis=1)
        assert to_edge.min() >= cands.inset - 1e-9
        # spacing: no two candidates of a face closer than the spacing
        gaps = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts)) * 1e9
        assert gaps.min() >= cands.spacing - 1e-9
        # and coverage: every point of the usable region is within about one spacing of one
        side = [np.linspace(lo[a] + cands.inset, hi[a] - cands.inset, 9) for a in others]
        grid = np.stack(np.meshgrid(*side), axis=-1).reshape(-1, 2)
        nearest = np.linalg.norm(grid[:, None] - pts[None, :, others], axis=2).min(axis=1)
        assert nearest.max() <= 1.5 * cands.spacing


def _box_edge_distance(part, faces, cands):
    """(n,) distance of each candidate of a box to its face's rectangle edges, along its own axes."""
    lo, hi = part.mesh.bounds
    out = np.empty(len(cands))
    for f in range(len(faces)):
        on = cands.face_id == f
        others = [a for a in range(3) if a != int(np.argmax(np.abs(faces.normal[f])))]
        pts = cands.points[on][:, others]
        out[on] = np.minimum(pts - lo[others], hi[others] - pts).min(axis=1)
    return out


@pytest.mark.parametrize("kind", ["rest", "clamp"])
def test_rest_and_clamp_pads_are_inset_by_the_pad_radius(kind):
    """A rest or clamp touches with its pad (default diagonal / 30, over three times a pin's tip
    radius): every candidate is at least pad_radius + margin from its face's edges."""
    config = StudyConfig().replace(**{"fixel.kind": kind, "candidates.spacing": 3.0,
                                      "candidates.max_per_face": 1000})
    part, faces, config, cands = _setup(_box(), config)
    pad, margin = config.fixel.pad_radius, config.candidates.inset_margin
    assert pad > 3 * config.fixel.tip_radius
    assert cands.inset == pytest.approx(pad + margin)
    assert np.all(cands.per_face() > 0)
    assert _box_edge_distance(part, faces, cands).min() >= pad + margin - 1e-9
    # a pin on the same part may come as close as its tip radius allows, and does
    pin = sample_candidates(part, faces, config.replace(**{"fixel.kind": "pin"}))
    assert _box_edge_distance(part, faces, pin).min() < pad


def test_contact_radius_by_kind():
    fixel = resolve_lengths(StudyConfig(), 100.0).fixel
    assert contact_radius(fixel) == pytest.approx(1.0)  # tip_radius: diagonal / 100
    for kind in ("rest", "clamp"):
        assert contact_radius(fixel.__class__(**{**fixel.__dict__, "kind": kind})) == pytest.approx(100 / 30)
    with pytest.raises(ConfigError, match=r"fixel\.tip_radius is unresolved"):
        contact_radius(StudyConfig().fixel)


def test_precomputed_kept_free_is_used(parts_dir):
    part = load_part(parts_dir / "block_pocket_holes.stl")
    faces = segment_faces(part)
    config = resolve_lengths(StudyConfig().replace(**{"candidates.keep_free": ("+z",)}), part.diagonal)
    kept = keep_free_faces(faces, config.candidates.keep_free)
    a = sample_candidates(part, faces, config)
    b = sample_candidates(part, faces, config, kept_free=kept)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.usable, b.usable)
    # the argument, not the selectors, decides: keeping face 0 free instead
    c = sample_candidates(part, faces, config, kept_free=np.array([0]))
    assert not c.usable[0] and c.usable[kept].all() and np.isin(kept, c.face_id).all()
    with pytest.raises(ConfigError, match="kept_free must be"):
        sample_candidates(part, faces, config, kept_free=np.array([len(faces)]))


def test_gable_roof_candidates_have_the_facet_normals():
    """Two roof planes 20 degrees apart must not be fitted as one cylinder, whose interpolated
    normals would be up to 10 degrees off the planes': each candidate has its plane's normal."""
    width, height, length = 60.0, 20.0, 40.0
    ridge = (width / 2, height + width / 2 * math.tan(math.radians(10)))
    profile = [(0, 0), (width, 0), (width, height), ridge, (0, height)]
    mesh = solids.to_trimesh(solids.rotate(solids.extrude_polygon(profile, length), (90, 0, 0)))
    part, _, _, cands = _setup(mesh)
    _check_on_surface_and_inward(part, cands)
    lo, hi = part.mesh.bounds
    inside_y = (cands.points[:, 1] > lo[1] + 1e-6) & (cands.points[:, 1] < hi[1] - 1e-6)
    roof = (cands.points[:, 2] > height + 1e-6) & inside_y  # not on a gable end
    assert roof.sum() > 10
    # the outward normal of the roof plane a point lies on: (-+sin 10, 0, cos 10) by its side
    t = math.radians(10)
    expected = np.column_stack([np.where(cands.points[roof, 0] > width / 2, math.sin(t), -math.sin(t)),
                                np.zeros(roof.sum()), np.full(roof.sum(), math.cos(t))])
    np.testing.assert_allclose(-cands.normals[roof], expected, atol=1e-7)


def test_max_per_face_and_determinism():
    config = StudyConfig().replace(**{"candidates.spacing": 1.0, "candidates.max_per_face": 5})
    part, faces, config, a = _setup(_box(), config)
    assert np.all(a.per_face() == 5)
    b = sample_candidates(part, faces, config)
    np.testing.assert_array_equal(a.points, b.points)
    other_seed = sample_candidates(part, faces, config.replace(seed=1))
    assert not np.array_equal(a.points, other_seed.points)


def test_face_narrower_than_twice_the_inset_gets_none():
    config = StudyConfig().replace(**{"fixel.tip_radius": 3.0, "candidates.inset_margin": 1.0})
    _, faces, config, cands = _setup(_box((40, 30, 7)), config)  # side faces are 7 tall
    sides = np.flatnonzero(np.abs(faces.normal[:, 2]) < 0.5)
    assert len(sides) == 4 and cands.usable[sides].all()
    assert np.all(cands.per_face()[sides] == 0)
    assert np.all(cands.per_face()[np.abs(faces.normal[:, 2]) > 0.5] > 0)


def test_small_faces_get_none():
    # the pocket floor of a tiny pocket is below the area threshold
    solid = solids.difference(solids.box((100, 100, 20)), solids.translate(solids.box((2, 2, 1)), (49, 49, 19.5)))
    part, faces, config, cands = _setup(solids.to_trimesh(solid))
    small = faces.area < config.faces.min_area_fraction * part.area
    assert small.sum() == 5  # floor and four walls of the pocket
    assert not cands.usable[small].any() and np.all(cands.per_face()[small] == 0)


def test_cylinder_normals_are_the_true_surface_normal_not_the_facets():
    """On a 16-gon, a facet's normal is up to 11.25 degrees off the cylinder's; the interpolated
    vertex normals recover the radial direction through the contact."""
    mesh = solids.to_trimesh(solids.cylinder(60, 10, segments=16))
    config = StudyConfig().replace(**{"candidates.spacing": 2.0, "fixel.tip_radius": 0.5,
                                      "candidates.inset_margin": 0.5, "candidates.max_per_face": 200})
    part, faces, config, cands = _setup(mesh, config)
    lateral = np.flatnonzero(faces.kind == "cylindrical")[0]
    on = cands.face_id == lateral
    pts, normals = cands.points[on], cands.normals[on]
    assert on.sum() > 50
    radial = pts.copy()
    radial[:, 2] = 0
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", -normals, radial), -1, 1)))
    assert error.max() < 0.01
    # the facets' own normals would have been off by several degrees at most of these points
    _, _, tri = trimesh.proximity.closest_point(part.mesh, pts)
    facet_error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", part.mesh.face_normals[tri], radial), -1, 1)))
    assert facet_error.max() > 8
    # normals next to a rim are not blended with the caps': they stay horizontal
    assert np.abs(normals[:, 2]).max() < 1e-9


def test_jar_normals_approximate_the_papers_surface(parts_dir):
    """S: r(v) = 10 cos(pi v / 30) + 20; the outward normal is proportional to (cos phi, sin phi, -r'(v))."""
    part = load_part(parts_dir / "jar.stl")
    faces = segment_faces(part)
    config = StudyConfig().replace(**{"candidates.max_per_face": 200, "candidates.spacing": 3.0})
    cands = sample_candidates(part, faces, config)
    lateral = cands.face_id == int(np.flatnonzero(faces.kind == "other")[0])
    pts, normals = cands.points[lateral], cands.normals[lateral]
    assert lateral.sum() > 50
    v = pts[:, 2]
    phi = np.arctan2(pts[:, 1], pts[:, 0])
    dr = -10 * math.pi / 30 * np.sin(math.pi * v / 30)
    true = np.column_stack([np.cos(phi), np.sin(phi), -dr])
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    error = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", -normals, true), -1, 1)))
    assert error.max() < 2.0
    # and with 'other' faces excluded the jar keeps only its two planes
    only_fitted = sample_candidates(part, faces, config.replace(**{"candidates.other_faces": False}))
    assert set(np.unique(only_fitted.face_id)) == set(np.flatnonzero(faces.kind == "planar"))


def test_keep_free_by_id_and_direction(parts_dir):
    part = load_part(parts_dir / "block_pocket_holes.stl")
    faces = segment_faces(part)
    up = keep_free_faces(faces, ["+z"])
    # the block's top and the pocket floor face up
    assert len(up) == 2 and np.allclose(faces.normal[up], [0, 0, 1])
    both = keep_free_faces(faces, ("+z", "3", "3"))
    np.testing.assert_array_equal(both, np.unique(np.concatenate([up, [3]])))
    config = StudyConfig().replace(**{"candidates.keep_free": ("+z", "3")})
    cands = sample_candidates(part, faces, config)
    assert not np.isin(cands.face_id, both).any()
    assert not cands.usable[both].any()
    free = sample_candidates(part, faces, StudyConfig())
    assert np.isin(free.face_id, both).any()


def test_keep_free_errors_name_the_selector(parts_dir):
    faces = segment_faces(load_part(parts_dir / "ingot.stl"))
    with pytest.raises(ConfigError, match="unknown selector 'top'"):
        keep_free_faces(faces, ["top"])
    with pytest.raises(ConfigError, match="face id 6 does not exist"):
        keep_free_faces(faces, ["6"])
    with pytest.raises(ConfigError, match=r"candidates.keep_free has an unknown selector 'z\+'"):
        CandidateConfig(keep_free=("z+",))


def test_bad_arguments():
    part, _, config, _ = _setup(_box())
    other = segment_faces(part_from_mesh(solids.to_trimesh(solids.cylinder(1, 1))))
    with pytest.raises(ConfigError, match="different part"):
        sample_candidates(part, other, config)
    with pytest.raises(TypeError, match="faces must be a FaceSet"):
        sample_candidates(part, None, config)
