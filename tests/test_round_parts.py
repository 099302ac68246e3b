"""Round parts (issue 19): a body of revolution is recognised, five locators (3 on its base, a V of
2 on its round side) locate it up to its spin, which moves no surface, and a standing cylinder is
built from the default catalogue, checked from its files.

The independent checks share no code with fixturekit: the free motions by scipy's null_space of a
Jacobian built here, force closure by qhull and the clamping by a dense HiGHS LP
(tests/independent.py), the catalogue from fixture.csv and bom.csv (tests/shop_files.py).
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pandas as pd
import pytest
import trimesh
from independent import clamp_lp, files_closed_and_held
from scipy.linalg import null_space
from shop_files import assert_obeys_catalog, element_tips

from fixturekit import StudyConfig, run_study
from fixturekit.fixture.locating import locating_analysis, locator_rank
from fixturekit.hardware.catalog import load_catalog
from fixturekit.io.part import load_part, part_from_mesh
from fixturekit.report import write_report

Z = np.array([0.0, 0.0, 1.0])


def _jacobian(points, normals):
    """Rows [n, r x n]: the normal velocity of each contact for a twist (v, w) about the origin."""
    return np.concatenate([normals, np.cross(points, normals)], axis=1)


def _spin(point, axis):
    """The unit twist turning the part about the line through ``point`` along ``axis``."""
    t = np.concatenate([np.cross(point, axis), axis])
    return t / np.linalg.norm(t)


@pytest.mark.parametrize("name", ["jar.stl", "stepped_shaft.stl", "realparts/round.stl"])
def test_a_body_of_revolution_is_found_and_its_axis_moves_with_the_part(parts_dir, realparts_dir, name):
    """The jar, the stepped shaft and a real turned part (trimesh's round.stl) are round about an
    axis through their centre of mass; turned by 0.7 rad about (1, 2, 3) and moved, the axis found
    is the turned and moved one."""
    path = realparts_dir / name.split("/")[1] if "/" in name else parts_dir / name
    part = load_part(path)
    point, axis = part.revolution
    np.testing.assert_allclose(point, part.mesh.center_mass, atol=1e-9 * part.diagonal)
    mesh = part.mesh.copy()
    R = trimesh.transformations.rotation_matrix(0.7, [1.0, 2.0, 3.0])
    R[:3, 3] = [0.37 * part.diagonal, -0.21 * part.diagonal, 0.53 * part.diagonal]
    mesh.apply_transform(R)
    moved = part_from_mesh(mesh, units=part.units)
    p2, a2 = moved.revolution
    turned = R[:3, :3] @ axis
    assert abs(float(a2 @ turned)) == pytest.approx(1.0, abs=1e-6)
    # the point found lies on the moved axis
    on = R[:3, :3] @ point + R[:3, 3]
    off = (p2 - on) - ((p2 - on) @ turned) * turned
    assert np.linalg.norm(off) <= 1e-6 * part.diagonal


@pytest.mark.parametrize("name", ["flange.stl", "block_pocket_holes.stl", "ingot.stl",
                                  "realparts/octagonal_pocket.stl", "realparts/20mm-xyz-cube.stl"])
def test_parts_that_are_not_round_have_no_axis_of_revolution(parts_dir, realparts_dir, name):
    """The flange is round but for its six bolt holes; the octagon and the cube have equal moments
    of inertia about their axis (all three, for the cube) without being round."""
    path = realparts_dir / name.split("/")[1] if "/" in name else parts_dir / name
    assert load_part(path).revolution is None


def test_equal_moments_neither_hide_a_cylinders_axis_nor_give_a_sphere_one():
    """A solid cylinder of height sqrt(3) r has three equal moments of inertia (m r^2 / 2 about its
    axis, m (3 r^2 + h^2) / 12 across it), so every direction is principal: its axis is still
    found, along its end faces' normal. A sphere is round about every axis and gets none; a
    cylinder with a keyway 2 mm deep is not round."""
    r = 20.0
    tall = trimesh.creation.cylinder(radius=r, height=np.sqrt(3.0) * r, sections=64)
    moments = np.linalg.eigvalsh(tall.moment_inertia)
    assert np.ptp(moments) <= 1e-2 * moments.max()
    turned = tall.copy()
    turned.apply_transform(trimesh.transformations.rotation_matrix(0.7, [1.0, 2.0, 3.0]))
    _, axis = part_from_mesh(turned).revolution
    assert abs(float(axis @ trimesh.transformations.rotation_matrix(0.7, [1.0, 2.0, 3.0])[:3, :3] @ Z)) \
        == pytest.approx(1.0, abs=1e-9)
    assert part_from_mesh(trimesh.creation.icosphere(subdivisions=4, radius=r)).revolution is None
    key = trimesh.creation.box(extents=(4.0, 40.0, 2.0 * r))
    key.apply_translation([r, 0.0, 0.0])
    keyed = trimesh.boolean.difference([trimesh.creation.cylinder(radius=r, height=2.0 * r, sections=64), key],
                                       engine="manifold")
    assert part_from_mesh(keyed).revolution is None


def test_five_locators_in_a_v_locate_a_standing_cylinder_up_to_its_spin():
    """A cylinder of radius 20 about +z: three rests under it and two side stops in a 90-degree V
    at height 10, their inward normals n1 = -(cos 45, sin 45, 0) and n2 = -(cos 135, sin 135, 0).
    On paper the only motion the five leave free is the spin about the axis: rank 5, and 6 once the
    spin (which moves no surface) is not asked for. Taking the part's motions with no turn about
    the axis, a locator error of t on each stop of the V moves the axis by t n1 + t n2 (n1, n2
    orthonormal), t * sqrt(2), and an error on one stop alone by t n1; neither turns the part."""
    r, t = 20.0, 0.1
    phis = np.radians([45.0, 135.0])
    side = np.column_stack([r * np.cos(phis), r * np.sin(phis), [10.0, 10.0]])
    vee = -np.column_stack([np.cos(phis), np.sin(phis), [0.0, 0.0]])
    pts = np.vstack([[[12.0, 0.0, 0.0], [-6.0, 10.0, 0.0], [-6.0, -10.0, 0.0]], side])
    nrm = np.vstack([np.tile(Z, (3, 1)), vee])
    axis = (np.zeros(3), Z)
    # independent: the null space of J is the spin alone
    free = null_space(_jacobian(pts, nrm), rcond=1e-9)
    assert free.shape[1] == 1
    assert abs(float(free[:, 0] @ _spin(*axis))) == pytest.approx(1.0, abs=1e-12)
    plain = locating_analysis(pts, nrm)
    assert plain.rank == 5 and not plain.deterministic and plain.spin == ""
    feats = np.vstack([pts, [[0.0, 0.0, 40.0], [20.0, 0.0, 40.0]]])
    la = locating_analysis(pts, nrm, symmetry=axis, tolerance=t, feature_points=feats)
    assert la.rank == 6 and la.deterministic and la.redundant == 0 and la.warning == ""
    assert la.free_motions_text == () and la.spin == "rocks about the line through (0, 0, 0) along +z"
    assert locator_rank(pts[None], nrm[None], axis)[0] == 6 and locator_rank(pts[None], nrm[None])[0] == 5
    twist = la.position_error(np.array([0.0, 0.0, 0.0, t, t]))
    np.testing.assert_allclose(twist[:3], t * (vee[0] + vee[1]), atol=1e-12)
    np.testing.assert_allclose(twist[3:], 0.0, atol=1e-12)
    one = la.position_error(np.array([0.0, 0.0, 0.0, t, 0.0]))
    np.testing.assert_allclose(one, np.concatenate([t * vee[0], np.zeros(3)]), atol=1e-12)
    # the worst case over every sign of the five errors, point by point (its vertices, by brute force)
    worst = max(float(np.max(np.linalg.norm(la.displacement(t * np.array(s), feats), axis=1)))
                for s in itertools.product((-1.0, 1.0), repeat=5))
    assert la.worst_error == pytest.approx(worst, rel=1e-9)
    # a sixth locator on a flat of the side stops the spin: nothing is left to leave free
    keyed = locating_analysis(np.vstack([pts, [[5.0, -20.0, 10.0]]]), np.vstack([nrm, [[0.0, 1.0, 0.0]]]),
                              symmetry=axis)
    assert keyed.rank == 6 and keyed.spin == "" and keyed.redundant == 0
    # four locators leave another motion free, which the spin's row does not hide: the slide
    # along the one stop's face, square to its normal
    short = locating_analysis(pts[:4], nrm[:4], symmetry=axis)
    assert short.rank == 5 and short.free_motions_text == ("slides along (-0.7071, 0.7071, 0)",)
    # a third stop on the round side is one too many for the five freedoms left
    third = np.array([[0.0, -20.0, 10.0]])
    over = locating_analysis(np.vstack([pts, third]), np.vstack([nrm, [[0.0, 1.0, 0.0]]]), symmetry=axis)
    assert over.rank == 6 and over.redundant == 1 and "6 locators for 5 freedoms (1 redundant)" in over.warning


@pytest.mark.slow
def test_a_standing_cylinder_is_located_in_a_v_and_built_checked_from_its_files(tmp_path):
    """A 60 x 40 mm steel cylinder (64 facets), a default study with one pose, no clamp
    refinement and fewer layouts snapped and built: rank 1 rests on 3 locators under it and is pushed into a V of 2 side stops; from
    the files alone its five locators leave only the spin free (scipy), it is force closure
    (qhull), its preloads hold every load case and are the least (HiGHS), and fixture.csv and
    bom.csv obey the default catalogue with the elements' tips where setup.transform puts the
    contacts."""
    mesh = trimesh.creation.cylinder(radius=30.0, height=40.0, sections=64)
    mesh.apply_translation([0.0, 0.0, 20.0])
    path = tmp_path / "cylinder.stl"
    mesh.export(path)
    # one pose, no clamp refinement, the best snapped and 4 built: what is checked is rank 1 (the same
    # scheme layout with 3 snapped)
    config = StudyConfig().replace(**{"setup.poses": 1, "search.refine_rounds": 0, "hardware.snap_top": 1,
                                      "hardware.build_top": 4})
    out = tmp_path / "out"
    write_report(run_study(path, config), out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"].startswith("Locates the part (3-2 on faces ")
    assert "a V on the round side" in summary["verdict"] and "Built from default_catalog.toml" in summary["verdict"]
    layouts = pd.read_csv(out / "layouts.csv", low_memory=False)
    contacts = pd.read_csv(out / "contacts.csv", low_memory=False)
    best = layouts[layouts["rank"] == 1].iloc[0]
    assert best["locating_rank"] == 6 and "along +z" in str(best["free_spin"]) and bool(best["buildable"])
    mine = contacts[contacts["layout_id"] == best["layout_id"]].sort_values("contact")
    pts, nrm = mine[["x", "y", "z"]].to_numpy(float), mine[["nx", "ny", "nz"]].to_numpy(float)
    roles = mine["role"].to_numpy(str)
    loc = roles == "locator"
    assert loc.sum() == 5
    up = np.isclose(nrm[loc, 2], 1.0)
    assert up.sum() == 3 and np.allclose(pts[loc][up, 2], 0.0, atol=1e-9)
    vee_p, vee_n = pts[loc][~up], nrm[loc][~up]
    # the V: horizontal, radial normals about 90 degrees apart, at one height
    assert np.allclose(vee_n[:, 2], 0.0, atol=1e-6)
    radial = -vee_p[:, :2] / np.linalg.norm(vee_p[:, :2], axis=1, keepdims=True)
    assert np.all(np.sum(radial * vee_n[:, :2], axis=1) >= np.cos(np.radians(5.0)))
    assert abs(np.degrees(np.arccos(vee_n[0] @ vee_n[1])) - 90.0) <= 15.0
    assert abs(vee_p[0, 2] - vee_p[1, 2]) <= 1e-6
    # five independent rows, and the one motion they leave free is the spin about the axis
    J = _jacobian(pts[loc], nrm[loc])
    _, s, vt = np.linalg.svd(J)
    assert s[4] > 1e-2 * s[0]
    assert abs(float(vt[-1] @ _spin(np.zeros(3), Z))) == pytest.approx(1.0, abs=1e-6)
    forces = mine.loc[mine["role"] == "clamp", "clamp_force"].to_numpy(float)
    closed, p, held = files_closed_and_held(pts, nrm, roles, summary, forces, mu=config.mu, sides=config.cone_sides)
    assert closed and p == pytest.approx(best["p"], rel=1e-5, abs=1e-7) and held
    loads = np.array([[*case["force"], *case["moment"]] for case in summary["loads"]])
    status, least, _ = clamp_lp(pts, nrm, roles, loads, mu=config.mu, sides=config.cone_sides)
    assert status == 0 and best["min_clamp_force"] == pytest.approx(least, rel=0.01)
    fx = pd.read_csv(out / "fixture.csv")
    # the built rank 1 was analysed: its position error, and the preloads its clamps were chosen for
    assert np.isfinite(best["position_error"])
    np.testing.assert_allclose(fx.loc[fx["role"] == "clamp", "force"].to_numpy(float), forces, rtol=1e-5)  # 6 digits
    assert_obeys_catalog(fx, load_catalog(None), 0.01 + 1e-3, pd.read_csv(out / "bom.csv"))
    T = np.array(summary["setup"]["transform"])
    np.testing.assert_allclose(element_tips(fx), pts @ T[:3, :3].T + T[:3, 3], atol=0.02)
    # the report's Locating section says the spin is left free, not that nothing is
    report = (out / "report.html").read_text()
    assert "6 of 6 (deterministic), the spin counted as fixed" in report and "None that moves its surface" in report
    # the setup sheet names the V as one datum, B, and the part is pushed into it
    sheet = (out / "setup.html").read_text()
    assert "<b>B: the round side, in a V" in sheet and "Push datum <b>B</b>, the round side, in a V" in sheet
