"""Locating pins (issue 19): a pin standing up from the plate touches a bolt hole's wall that a
fixel standing on its normal cannot reach, the catalogue's pins in offset holders realise such a
contact (a stop wins where one fits), and the flange, located in a V by its rim, gets its spin
stopped by a pin in a bolt hole and is built, checked from its files.

The independent checks share no code with fixturekit: the locating rank by numpy's SVD of a
Jacobian built here, force closure by qhull and the clamping by a dense HiGHS LP
(tests/independent.py), the catalogue from fixture.csv and bom.csv (tests/shop_files.py), and the
pin's fit in its hole from the flange's construction (parts/make_parts.py).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import trimesh
from independent import files_closed_and_held, locator_rank
from shop_files import assert_obeys_catalog, element_tips

from fixturekit import StudyConfig, run_study
from fixturekit.access import solids
from fixturekit.access.checks import pin_reach
from fixturekit.config import HardwareConfig, resolve_lengths
from fixturekit.errors import ConfigError
from fixturekit.hardware.bodies import element_primitives
from fixturekit.hardware.catalog import catalog_from_dict, load_catalog
from fixturekit.hardware.placing import place_on_grid
from fixturekit.hardware.realise import BUILDABLE, realise_contacts
from fixturekit.io.part import part_from_mesh
from fixturekit.report import write_report
from fixturekit.study.evaluate import Timer, evaluate_contacts

PLATE = {"pitch": 50.0, "hole_diameter": 16.0, "size": [400.0, 300.0], "thickness": 20.0}
PIN = {"id": "T-PIN-6", "role": "locator", "direction": "side", "pin": True, "height": [12.0, 90.0],
       "reach": [20.0, 60.0], "diameter": 20.0, "tip_radius": 3.0, "arm_width": 12.0, "arm_thickness": 8.0,
       "parts": 2}
STOP = {"id": "T-STOP", "role": "locator", "direction": "side", "height": [10.0, 60.0], "reach": [15.0, 40.0],
        "diameter": 20.0, "tip_radius": 4.0}


def _plate_with_holes() -> trimesh.Trimesh:
    """A 100 x 60 x 15 block from z = 0: a through hole of radius 5 at (-30, 0), a blind hole of
    radius 5 and depth 8 from the top at (0, 0), a through hole of radius 1 at (30, 0)."""
    block = solids.translate(solids.box((100.0, 60.0, 15.0), center=True), (0.0, 0.0, 7.5))
    through = solids.translate(solids.cylinder(19.0, 5.0, segments=48), (-30.0, 0.0, -2.0))
    blind = solids.translate(solids.cylinder(10.0, 5.0, segments=48), (0.0, 0.0, 7.0))
    narrow = solids.translate(solids.cylinder(19.0, 1.0, segments=24), (30.0, 0.0, -2.0))
    return solids.to_trimesh(solids.difference(block, through, blind, narrow))


def _wall(centre, radius, angle_deg, z):
    """A point on a hole's wall and its inward normal (into the material: away from the axis)."""
    u = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg)), 0.0])
    return np.array([centre[0], centre[1], z]) + radius * u, u


def test_a_pin_from_the_plate_reaches_a_through_holes_wall_and_nothing_a_pin_cannot_stand_in():
    mesh = _plate_with_holes()
    # the fixel's tip radius is the pin's: 1.5, thinner than the big holes, thicker than the narrow one
    config = resolve_lengths(StudyConfig().replace(**{"fixel.tip_radius": 1.5, "fixel.length": 10.0}), 100.0)
    cases = [
        (*_wall((-30.0, 0.0), 5.0, 90.0, 7.5), True),     # the through hole's wall: a pin from below
        (*_wall((-30.0, 0.0), 5.0, 200.0, 2.0), True),    # ... low in it
        (*_wall((0.0, 0.0), 5.0, 90.0, 11.0), False),     # the blind hole, open upwards only
        (*_wall((30.0, 0.0), 1.0, 90.0, 7.5), False),     # a hole narrower than the pin
        (np.array([50.0, 10.0, 7.5]), np.array([-1.0, 0.0, 0.0]), True),    # the block's +x side: a pin beside it
        (np.array([-10.0, 0.0, 15.0]), np.array([0.0, 0.0, -1.0]), False),  # the top face: a pin's side is vertical
    ]
    points = np.array([c[0] for c in cases])
    normals = np.array([c[1] for c in cases])
    expected = np.array([c[2] for c in cases])
    np.testing.assert_array_equal(pin_reach(mesh, points, normals, config), expected)
    # upside down (the part resting on its top), the blind hole opens towards the plate
    flipped = resolve_lengths(config.replace(**{"setup.up": "-z"}), 100.0)
    assert pin_reach(mesh, points[2:3], normals[2:3], flipped)[0]


@pytest.mark.parametrize(("change", "message"), [
    ({"role": "clamp", "force_max": 100.0}, r"'pin' is for a locator pushing sideways"),
    ({"direction": "up"}, r"'pin' is for a locator pushing sideways"),
    ({"reach": [10.0, 60.0]}, r"'reach' of a pin must start at least at the holder's radius plus the pin's, 13 mm"),
    ({"pin": "yes"}, r"'pin' must be true or false"),
])
def test_a_bad_pin_is_a_one_line_config_error(change, message):
    with pytest.raises(ConfigError, match=message) as info:
        catalog_from_dict({"plate": PLATE, "element": [{**PIN, **change}]}, source="pins.toml")
    assert str(info.value).startswith("pins.toml: ") and "\n" not in str(info.value)


def test_a_hole_wall_gets_a_pin_and_a_flat_side_a_stop():
    """Hand-derived: the part of the first test seated 20 mm up, its through hole's centre at
    (150, 100). A contact on the hole's wall facing +y at z = 27.5 is realised by the pin, its
    holder in a hole 20-60 mm from the contact (any direction), the pin's axis 3 mm behind the
    contact, inside the hole; a contact on the block's -x side gets the stop, whose hole lies
    behind it."""
    mesh = _plate_with_holes()
    mesh.apply_translation([180.0, 100.0, 20.0])
    catalog = catalog_from_dict({"plate": PLATE, "element": [STOP, PIN]}, source="t.toml")
    wall, n = _wall((150.0, 100.0), 5.0, 90.0, 27.5)
    side, n_side = np.array([130.0, 100.0, 27.5]), np.array([1.0, 0.0, 0.0])
    r = realise_contacts(np.array([wall, side]), np.array([n, n_side]), ["locator", "locator"], None, catalog,
                         HardwareConfig(), part_mesh=mesh)
    assert r.status == BUILDABLE, r.reason
    assert list(r.element) == ["T-PIN-6", "T-STOP"]
    hole = r.hole_xy[0]
    assert np.isclose(hole / 50.0, np.round(hole / 50.0)).all()
    assert 20.0 - 1e-6 <= np.linalg.norm(wall[:2] - hole) <= 60.0 + 1e-6
    pin = element_primitives(catalog.element("T-PIN-6"), hole, r.height[0], r.reach[0], r.angle[0], normal=n)[0]
    assert pin.kind == "cylinder" and pin.size[0] == pytest.approx(3.0)
    axis = pin.pose[:3, 3]
    np.testing.assert_allclose(axis[:2], wall[:2] - 3.0 * n[:2], atol=1e-9)
    assert np.linalg.norm(axis[:2] - [150.0, 100.0]) + 3.0 <= 5.0 + 1e-9       # the pin fits the hole
    assert pin.pose[2, 3] + pin.size[1] == pytest.approx(27.5 + 3.0)           # its top r above the contact
    # the stop pushes from behind the contact, along the normal
    assert r.hole_xy[1, 0] < side[0] and np.isclose(r.angle[1], 0.0, atol=10.0)


def test_the_flange_is_located_in_a_v_with_a_pin_in_a_bolt_hole_and_built_checked_from_its_files(parts_dir, tmp_path):
    """The example flange (a disc of diameter 100 x 15, six bolt holes of diameter 10 on a 75 pitch
    circle) has no three flat datums. A default study with one pose and fewer layouts snapped and
    built: rank 1 rests on 3 locators on its underside, is pushed into a V on its rim, and a pin
    in a bolt hole stops its spin. From the files alone: the six locators fix it (numpy SVD), it
    is force closure (qhull) and held by its preloads (HiGHS), fixture.csv and bom.csv obey the
    default catalogue, the tips are where setup.transform puts the contacts, and the pin fits
    its bolt hole."""
    # the best fixture snapped (rank 1 is a scheme layout either way), 4 built
    config = StudyConfig().replace(**{"setup.poses": 1, "search.refine_rounds": 0, "hardware.snap_top": 1,
                                      "hardware.build_top": 4})
    out = tmp_path / "out"
    write_report(run_study(parts_dir / "flange.stl", config), out)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"].startswith("Locates the part (3-2-1 on faces "), summary["verdict"]
    assert "a V on the round side (face " in summary["verdict"] and "the spin stopped on face " in summary["verdict"]
    assert "Built from default_catalog.toml" in summary["verdict"]
    # the best fixture snaps onto the grid: its underside contacts, by the bore and the bolt holes,
    # are taken in from the edge the raster let them near (FaceSurface.pull_in; before, none snapped)
    assert summary["hardware"]["snapped"] >= 1
    layouts = pd.read_csv(out / "layouts.csv", low_memory=False)
    contacts = pd.read_csv(out / "contacts.csv", low_memory=False)
    best = layouts[layouts["rank"] == 1].iloc[0]
    assert best["locating_rank"] == 6 and bool(best["buildable"])
    mine = contacts[contacts["layout_id"] == best["layout_id"]].sort_values("contact")
    pts, nrm = mine[["x", "y", "z"]].to_numpy(float), mine[["nx", "ny", "nz"]].to_numpy(float)
    roles = mine["role"].to_numpy(str)
    loc = np.flatnonzero(roles == "locator")
    assert len(loc) == 6
    # 3 up on the underside (z = 0), 2 in a V on the rim (radius 50, radial normals), 1 on a bolt hole's wall
    np.testing.assert_allclose(nrm[loc[:3]], [[0.0, 0.0, 1.0]] * 3, atol=1e-9)
    np.testing.assert_allclose(pts[loc[:3], 2], 0.0, atol=1e-9)
    rim = pts[loc[3:5], :2]
    np.testing.assert_allclose(np.linalg.norm(rim, axis=1), 50.0, rtol=2e-3)
    radial = -rim / np.linalg.norm(rim, axis=1, keepdims=True)
    assert np.all(np.sum(radial * nrm[loc[3:5], :2], axis=1) >= np.cos(np.radians(5.0)))
    assert abs(np.degrees(np.arccos(nrm[loc[3]] @ nrm[loc[4]])) - 90.0) <= 15.0
    bolts = 37.5 * np.column_stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)])
    p_pin, n_pin = pts[loc[5]], nrm[loc[5]]
    k = int(np.argmin(np.linalg.norm(bolts - p_pin[:2], axis=1)))
    assert np.linalg.norm(p_pin[:2] - bolts[k]) == pytest.approx(5.0, rel=5e-3)       # on the wall (a 24-gon)
    assert 0.0 < p_pin[2] < 15.0 and abs(n_pin[2]) < 1e-6
    away = (p_pin[:2] - bolts[k]) / np.linalg.norm(p_pin[:2] - bolts[k])
    assert away @ n_pin[:2] >= np.cos(np.radians(8.0))             # into the material, away from the hole's axis
    # it stops the spin: its normal has a lever about the flange's axis
    assert abs(np.cross(p_pin, n_pin)[2]) / np.linalg.norm(p_pin[:2]) >= np.sin(np.radians(5.0))
    assert locator_rank(pts[loc], nrm[loc]) == 6
    forces = mine.loc[mine["role"] == "clamp", "clamp_force"].to_numpy(float)
    closed, p, held = files_closed_and_held(pts, nrm, roles, summary, forces, mu=config.mu, sides=config.cone_sides)
    assert closed and p == pytest.approx(best["p"], rel=1e-5, abs=1e-7) and held
    fx = pd.read_csv(out / "fixture.csv")
    catalog = load_catalog(None)
    assert_obeys_catalog(fx, catalog, 0.01 + 1e-3, pd.read_csv(out / "bom.csv"))
    T = np.array(summary["setup"]["transform"])
    np.testing.assert_allclose(element_tips(fx), pts @ T[:3, :3].T + T[:3, 3], atol=0.02)
    # the bolt hole's contact is a pin's, thinner than the hole, its axis inside the hole
    element = catalog.element(fx.loc[fx["contact"] == loc[5], "element"].item())
    assert element.pin and element.tip_radius < 5.0
    axis = p_pin[:2] - element.tip_radius * n_pin[:2] / np.linalg.norm(n_pin[:2])
    assert np.linalg.norm(axis - bolts[k]) + element.tip_radius <= 5.0 + 0.02
    sheet = (out / "setup.html").read_text()
    assert "<b>B: the round side, in a V" in sheet and "<b>C: the wall of a hole, on a pin" in sheet
    assert "Turn the part until datum <b>C</b>" in sheet


def test_a_placement_takes_a_stop_before_a_pin_where_both_reach():
    """One side contact on a flat face facing -x (inward normal +x): a pin's holder reaches it where
    it is (moving 0 mm), a flat-padded stop only after the contact slides 2.5 mm along its face to a
    hole straight behind it. The placement found first takes the stop: a pin counts a pitch."""
    # a flat-padded stop: its hole straight behind the contact, which lands 2.5 mm off a hole's row
    # in every offset tried (5 mm steps)
    catalog = catalog_from_dict({"plate": PLATE, "element": [{**STOP, "tip": "flat"}, PIN]}, source="t.toml")
    point, normal = np.array([[0.0, 2.5, 20.0]]), np.array([[1.0, 0.0, 0.0]])
    wall = np.array([[0.0, -30.0, 0.0], [0.0, 30.0, 0.0], [0.0, 30.0, 40.0], [0.0, -30.0, 40.0]])
    placements, why = place_on_grid(point, normal, ["locator"], catalog, HardwareConfig(), regions=[wall], keep=3)
    assert placements, why
    assert placements[0].element[0] == "T-STOP" and placements[0].moved[0] > 0
    # the stop's hole is behind the contact within the ball's angle
    p = placements[0].points[0]
    holes = catalog.plate.holes()[1]
    d = p[:2] - holes
    reach = np.linalg.norm(d, axis=1)
    fits = (reach >= 15.0 - 0.01) & (reach <= 40.0 + 0.01) & (np.abs(d[:, 1]) <= 0.01) & (d[:, 0] > 0)
    assert fits.any()


def test_a_moved_contact_on_a_pinned_face_is_checked_for_a_pin_as_its_candidates_were():
    """A layout given as contacts (a refined or snapped one) with a contact on a through hole's wall:
    the fixel on its normal crosses the hole (COLLIDES or NO_ACCESS); on a face the study's pins use
    (``pin_faces``) the pin from the plate reaches it, and the layout is accessible."""
    part = part_from_mesh(_plate_with_holes(), name="holes.stl")
    config = resolve_lengths(StudyConfig().replace(**{"fixel.tip_radius": 1.5, "fixel.length": 10.0}), 100.0)
    wall, n = _wall((-30.0, 0.0), 5.0, 90.0, 7.5)
    top = [np.array([x, y, 15.0]) for x, y in ((10.0, 20.0), (40.0, -20.0), (-40.0, -20.0))]
    points = np.array([[wall, *top]])
    normals = np.array([[n] + [np.array([0.0, 0.0, -1.0])] * 3])
    face_id = np.array([[7, 1, 1, 1]])
    args = (part, 8, points, normals, face_id, config, Timer(), np.zeros(0, dtype=np.int64), "refined")
    without, _, _ = evaluate_contacts(*args)
    pinned, _, _ = evaluate_contacts(*args, pin_faces=np.array([7]))
    assert without.access_status[0] in ("COLLIDES", "NO_ACCESS") and pinned.access_status[0] == "OK"
