"""The hardware layer: catalogue files, realisation on the plate grid, element bodies, loading, shop outputs.

The block tests are worked on paper (comments give the derivation); the held-out catalogue is
written here, with another pitch and other elements, and its results are checked from the
written fixture.csv and bom.csv alone.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh
from independent import locator_rank
from shop_files import assert_obeys_catalog, element_tips

from fixturekit.config import HardwareConfig, StudyConfig
from fixturekit.errors import ConfigError
from fixturekit.hardware.catalog import catalog_from_dict, load_catalog
from fixturekit.hardware.checks import check_realised, loading_check
from fixturekit.hardware.placing import snap_contacts
from fixturekit.hardware.realise import grid_label, realise_contacts, seat_lift
from fixturekit.hardware.shop import (
    bom_table,
    clamp_order,
    datum_groups,
    datum_labels,
    face_side,
    fixture_table,
    setup_html,
)

# -- the block of the paper derivation ----------------------------------------------------------

#: part coordinates: a 100 x 60 x 40 mm block on [0, 100] x [0, 60] x [0, 40]
BLOCK = np.array([100.0, 60.0, 40.0])
#: the set-up transform: the block's corner to (80, 80, 25) on the plate (25 mm: the rest buttons)
SETUP = np.eye(4)
SETUP[:3, 3] = (80.0, 80.0, 25.0)
#: 3-2-1 plus one clamp, part coordinates: 3 on the bottom (z = 0, inward +z), 2 on the y = 0 face
#: (inward +y), 1 on the x = 0 face (inward +x), the clamp on the top (inward -z)
PART_POINTS = np.array([[20, 20, 0], [70, 20, 0], [70, 50, 0], [20, 0, 20], [70, 0, 20], [0, 20, 20],
                        [50, 30, 40]], dtype=float)
NORMALS = np.array([[0, 0, 1]] * 3 + [[0, 1, 0]] * 2 + [[1, 0, 0]] + [[0, 0, -1]], dtype=float)
ROLES = ["locator"] * 6 + ["clamp"]
PRELOAD = [1500.0]


def _box(lo, size) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=size)
    box.apply_translation(np.asarray(lo) + np.asarray(size) / 2)
    return box


def _to_plate(points: np.ndarray, transform: np.ndarray) -> np.ndarray:
    return points @ transform[:3, :3].T + transform[:3, 3]


@pytest.fixture(scope="module")
def catalog():
    return load_catalog()


@pytest.fixture(scope="module")
def block_plate() -> trimesh.Trimesh:
    mesh = _box((0, 0, 0), BLOCK)
    mesh.apply_transform(SETUP)
    return mesh


@pytest.fixture(scope="module")
def block_fixture(catalog, block_plate):
    points = _to_plate(PART_POINTS, SETUP)
    return realise_contacts(points, NORMALS, ROLES, PRELOAD, catalog, part_mesh=block_plate)


def test_the_default_catalogue_is_a_16_mm_bore_50_mm_grid_system(catalog):
    plate = catalog.plate
    assert (plate.pitch, plate.hole_diameter) == (50.0, 16.0)
    assert plate.grid_shape == (12, 8)
    kinds = {(e.role, e.direction) for e in catalog.elements}
    assert {("locator", "up"), ("locator", "side"), ("clamp", "down")} <= kinds
    assert all(e.force_max and e.force_max > 0 for e in catalog.elements if e.role == "clamp")
    assert any(e.height[1] > e.height[0] and e.parts > 1 for e in catalog.elements), "no riser stack"


def test_grid_labels_are_column_letters_and_row_numbers():
    assert grid_label(2, 3) == "C4"
    assert grid_label(0, 0) == "A1"
    assert grid_label(26, 9) == "AA10"
    assert list(grid_label([0, 25, -1], [0, 1, 0])) == ["A1", "Z2", ""]


def test_the_block_3_2_1_holes_and_heights_come_out_as_derived_on_paper(block_fixture, block_plate):
    """On paper, plate coordinates (block on [80, 180] x [80, 140] x [25, 65]):

    - 0, 1 at (100, 100, 25), (150, 100, 25): above holes C3 and D3 at 25 mm, so the single-part
      rest button FK-RB-25-25 (exactly 25 mm, reach 0);
    - 2 at (150, 130, 25) is above no hole: the offset support FK-OS-40-50 (reach 20-50 mm) in the
      nearest free hole, D4 (150, 150), reach 20 mm towards -y;
    - 3, 4 at (100, 80, 45), (150, 80, 45), pushing +y: 45 mm is above FK-SL-25-40's 40 mm, so
      FK-SL-25-90 (before FK-SA-40-75 in the file, same parts and reach) 30 mm behind, in C2, D2;
    - 5 at (80, 100, 45), pushing +x: FK-SL-25-90 in B3 (50, 100), reach 30 mm;
    - the clamp at (130, 110, 65), 1500 N: holes within a swing clamp's 25-60 mm are taken (C3,
      D3, C2, D2) or put its post into the block (C4, D4 is taken); the toggle clamp FK-TC-2000
      (rated 2000 N >= 1500 N, reach 40-90 mm) clears the block first in E3 (200, 100), reach
      sqrt(70^2 + 10^2) = 70.71 mm, pointing 180 - atan(10/70) = 171.87 degrees.
    """
    r = block_fixture
    assert r.buildable, r.reason
    assert list(r.element) == ["FK-RB-25-25", "FK-RB-25-25", "FK-OS-40-50", "FK-SL-25-90", "FK-SL-25-90",
                               "FK-SL-25-90", "FK-TC-2000"]
    assert list(r.labels) == ["C3", "D3", "D4", "C2", "D2", "B3", "E3"]
    np.testing.assert_allclose(r.height, [25, 25, 25, 45, 45, 45, 65])
    np.testing.assert_allclose(r.reach, [0, 0, 20, 30, 30, 30, np.hypot(70, 10)])
    np.testing.assert_allclose(r.angle[2:], [-90, 90, 90, 0, 180 - np.degrees(np.arctan2(10, 70))])
    np.testing.assert_allclose(r.element_contacts(), r.points, atol=1e-9)
    assert list(datum_groups(r)) == [0, 0, 0, 1, 1, 2, -1]
    build = check_realised(block_plate, r)
    assert build.status == "OK", build.reason
    assert loading_check(block_plate, r).status == "OK"


def test_the_fixture_and_bom_tables(block_fixture):
    table = fixture_table(block_fixture)
    assert list(table.columns[:7]) == ["contact", "role", "element", "hole_x", "hole_y", "height", "reach"]
    assert table["force"].iloc[6] == 1500.0 and table["force"].iloc[:6].isna().all()
    bom = bom_table(block_fixture)
    assert list(bom.columns) == ["element", "description", "quantity"]
    assert bom["element"].iloc[0] == "FK-BP-600x400-D16" and bom["quantity"].iloc[0] == 1
    assert dict(zip(bom["element"].iloc[1:], bom["quantity"].iloc[1:], strict=True)) == {
        "FK-RB-25-25": 2, "FK-OS-40-50": 1, "FK-SL-25-90": 3, "FK-TC-2000": 1}


def test_a_contact_out_of_reach_or_over_its_rating_gets_a_reason_in_words(catalog):
    points = np.array([[100.0, 100.0, 212.0], [130.0, 110.0, 65.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    r = realise_contacts(points, normals, ["locator", "clamp"], [9000.0], catalog)
    assert r.status == "NOT_BUILDABLE"
    assert r.contact_reason[0] == "contact 0: no locator reaches 212.0 mm above the plate (the highest reaches 150.0 mm)"
    assert r.contact_reason[1].startswith("contact 1: its preload of 9000 N exceeds the rating of every clamp")
    # 53° up: the angle side stop tilts to 45° (8° off, within 10°), but its pivot would be 30 to
    # 70 mm below the contact (reach tan 45°), under its lowest 20 mm: the contact must be 50 mm high
    tilted = realise_contacts(points[:1] * [1, 1, 0.2], [[0.0, 0.6, 0.8]], ["locator"], None, catalog)
    assert tilted.contact_reason[0] == ("contact 0: it is 42.4 mm above the plate, below every fitting locator's "
                                        "lowest setting (50.0 mm)")
    steep = realise_contacts(points[:1] * [1, 1, 0.2], [[0.0, 0.5, np.sqrt(0.75)]], ["locator"], None, catalog)
    assert "no locator pushes within 10°" in steep.contact_reason[0]
    assert "a side locator tilts from 45° down to 45° up, the normal is 60° up" in steep.contact_reason[0]


def test_seat_lift_and_snap(catalog):
    # the block resting on z = 0: the least lift that fits every contact is 15 mm (RB-25-15 under
    # the bottom, SL-25-40 at 35 mm, the clamp at 55 mm)
    points = _to_plate(PART_POINTS, SETUP) - [0, 0, 25]
    assert seat_lift(points, NORMALS, ROLES, catalog) == 15.0
    # moved off the grid by (3, 4): bottom contacts stay (offset supports reach them), and so do
    # the side contacts: their ball tips may push up to 10° off the normal, and the holes behind
    # them are 34 and 42 mm away, 3 and 4 mm off their axes (atan(3/34) = 5.0°, atan(4/42) = 5.4°)
    snapped = snap_contacts(_to_plate(PART_POINTS, SETUP) + np.array([3.0, 4.0, 0.0]), NORMALS, ROLES, catalog)
    np.testing.assert_allclose(snapped.moved, 0.0, atol=1e-12)
    # moved by (12, 4): the y = 0 face's contacts are 12 mm off the axes of the holes
    # (100, 50) and (150, 50), 34 mm behind; each slides until its hole is 10° off its normal:
    # 12 - 34 tan 10° = 6.005 mm, to x = 100 + 34 tan 10°; the x = 0 face's contact stays
    # (4 mm off the axis of (50, 100), 42 mm behind: 5.4°)
    shifted = _to_plate(PART_POINTS, SETUP) + np.array([12.0, 4.0, 0.0])
    snapped = snap_contacts(shifted, NORMALS, ROLES, catalog)
    slide = 12 - 34 * np.tan(np.radians(10))
    np.testing.assert_allclose(snapped.moved, [0, 0, 0, slide, slide, 0, 0], atol=1e-9)
    np.testing.assert_allclose(snapped.points[3], [100 + 34 * np.tan(np.radians(10)), 84, 45])
    np.testing.assert_allclose(snapped.points[4], [150 + 34 * np.tan(np.radians(10)), 84, 45])
    # and every snapped contact is realised where it is, by the element the snap chose
    r = realise_contacts(snapped.points, NORMALS, ROLES, PRELOAD, catalog)
    assert r.buildable, r.reason
    np.testing.assert_allclose(r.element_contacts(), snapped.points, atol=1e-9)
    np.testing.assert_allclose(r.hole_xy[3:5], [[100, 50], [150, 50]])


def test_the_loading_check_finds_the_element_under_an_overhang(catalog, block_fixture, block_plate):
    """A 10 mm flange over the -y side, its underside at z = 55: the secondary side stops' posts
    (FK-SL-25-90, Ø25 in C2 and D2, their tops at 45 + 12.5 = 57.5 mm) stand under it, so lowering
    the part meets them 57.5 - 55 = 2.5 mm above its seat."""
    flange = _box((130 - 50, 60, 55), (100, 40, 10))
    part = trimesh.boolean.union([block_plate, flange], engine="manifold")
    check = loading_check(part, block_fixture)
    assert check.status == "BLOCKED"
    assert list(check.blocking) == [3, 4]
    np.testing.assert_allclose(check.blocked_at, 2.5, atol=1e-3)
    assert "element FK-SL-25-90 in C2 (contact 3) blocks loading" in check.reason


def test_an_element_inside_the_part_is_a_collision(catalog, block_plate):
    # a rest button under the block's bottom face, then the block moved down onto it by 10 mm
    r = realise_contacts([[100.0, 100.0, 25.0]], [[0, 0, 1.0]], ["locator"], None, catalog)
    sunk = block_plate.copy()
    sunk.apply_translation([0, 0, -10])
    check = check_realised(sunk, r)
    assert check.status == "COLLIDES" and "meets the part" in check.reason


# -- a held-out catalogue ----------------------------------------------------------------------

HELD_OUT = (Path(__file__).parent / "data" / "held_out_catalog.toml").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    path = tmp_path_factory.mktemp("catalog") / "held_out.toml"
    path.write_text(HELD_OUT, encoding="utf-8")
    return load_catalog(path)


@pytest.mark.parametrize("angle", [0.0, 30.0, -65.0])
def test_a_held_out_catalogue_is_obeyed_checked_from_the_written_tables(held_out, tmp_path, angle):
    """A 90 x 50 x 30 block turned ``angle`` about z on the plate; contacts snapped to the held-out
    grid, realised, written to fixture.csv and bom.csv, and checked from those files alone."""
    c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
    setup = np.eye(4)
    setup[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    setup[:3, 3] = (200.0, 150.0, 30.0)
    part = _box((0, 0, 0), (90, 50, 30))
    part.apply_transform(setup)
    local = np.array([[15, 12, 0], [75, 12, 0], [45, 40, 0], [20, 0, 15], [70, 0, 15], [0, 25, 15],
                      [45, 25, 30]], dtype=float)
    normals_local = np.array([[0, 0, 1]] * 3 + [[0, 1, 0]] * 2 + [[1, 0, 0]] + [[0, 0, -1]], dtype=float)
    points = _to_plate(local, setup)
    normals = normals_local @ setup[:3, :3].T
    snapped = snap_contacts(points, normals, ROLES, held_out)
    assert snapped.ok.all()
    r = realise_contacts(snapped.points, normals, ROLES, [900.0], held_out, part_mesh=part)
    assert r.buildable, r.reason
    assert check_realised(part, r).status == "OK"
    fixture_table(r).to_csv(tmp_path / "fixture.csv", index=False)
    bom_table(r).to_csv(tmp_path / "bom.csv", index=False)

    fx = pd.read_csv(tmp_path / "fixture.csv")
    bom = pd.read_csv(tmp_path / "bom.csv")
    assert_obeys_catalog(fx, held_out, 0.01, bom)
    # where the elements put the contacts: on the block's faces, at the snapped points
    put = element_tips(fx)
    np.testing.assert_allclose(put, snapped.points, atol=1e-6)
    back = _to_plate(put, np.linalg.inv(setup))
    on_face = [abs(back[0, 2]), abs(back[1, 2]), abs(back[2, 2]), abs(back[3, 1]), abs(back[4, 1]),
               abs(back[5, 0]), abs(back[6, 2] - 30)]
    np.testing.assert_allclose(on_face, 0, atol=1e-6)


def test_held_out_extra_fields_are_kept(held_out):
    assert held_out.element("HX-CL-1200").extra == (("price_eur", 130),)
    assert held_out.plate.grid_shape == (12, 9)


# -- bad catalogue files: one line naming the file, the element and the field -------------------

@pytest.mark.parametrize(("change", "message"), [
    (("HX-SUP-20-70", "height = [20.0, 70.0]", "height = [70.0, 20.0]"),
     r"element 'HX-SUP-20-70': 'height' must be \[min, max\]"),
    (("HX-STOP-15", 'direction = "side"', 'direction = "sideways"'),
     r"element 'HX-STOP-15': 'direction' must be 'up' or 'side' or 'down', got 'sideways'"),
    (("HX-CL-1200", "force_max = 1200.0", ""), r"element 'HX-CL-1200': 'force_max' is missing"),
    (("HX-STOP-15", "diameter = 20.0", 'diameter = "big"'), r"element 'HX-STOP-15': 'diameter' must be a positive"),
    (("HX-STOP-15", "reach = [12.0, 40.0]", "reach = [5.0, 40.0]"),
     r"element 'HX-STOP-15': 'reach' must start at least at the body's radius"),
    (("plate", "pitch = 40.0", "pitch = -40.0"), r"\[plate\]: 'pitch' must be a positive number"),
    (("plate", "hole_diameter = 12.0", "hole_diameter = 50.0"), r"\[plate\]: 'hole_diameter' 50 mm must be smaller"),
    (("HX-CL-1200", 'id = "HX-CL-1200"', 'id = "HX-STOP-15"'), r"element 'HX-STOP-15': 'id' is given twice"),
    (("plate", "thickness = 20.0", "thickness = 20.0 ="), r"not valid TOML"),
])
def test_bad_catalogue_files_give_one_line_config_errors(tmp_path, change, message):
    where, old, new = change  # replace the first ``old`` in that element's table
    start = HELD_OUT.index("[plate]" if where == "plate" else f'id = "{where}"')
    assert old in HELD_OUT[start:]
    path = tmp_path / "bad.toml"
    path.write_text(HELD_OUT[:start] + HELD_OUT[start:].replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_catalog(path)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(f"{path}: ")
    assert re.search(message, text), text


def test_a_missing_catalogue_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"no-such\.toml: no such catalogue file"):
        load_catalog(tmp_path / "no-such.toml")
    with pytest.raises(ConfigError, match=r"x: no \[\[element\]\] tables"):
        catalog_from_dict({"plate": {"pitch": 50.0, "hole_diameter": 16.0, "size": [100.0, 100.0],
                                     "thickness": 10.0}}, source="x")


def test_the_hardware_configuration_section():
    config = StudyConfig.from_dict({"hardware": {"angle_tol_deg": 5.0, "catalog": "mine.toml"}})
    assert config.hardware == HardwareConfig(catalog="mine.toml", angle_tol_deg=5.0)
    with pytest.raises(ConfigError, match=r"hardware.angle_tol_deg must be in \[0, 90\)"):
        StudyConfig().replace(**{"hardware.angle_tol_deg": 95.0})


# -- the setup sheet ---------------------------------------------------------------------------

def test_the_setup_sheet_names_holes_heights_datums_and_clamp_forces(block_fixture, block_plate):
    """The block's datums by where they are on the plate (bottom outward -z, the y = 0 face -y, the
    x = 0 face -x), and its one clamp (the toggle clamp in E3, 1500 N of 2000, its pad touching the
    top face at 65 mm) by its hole, id, force and setting."""
    page = setup_html(block_plate, block_fixture, part_name="block", datums=["face 1", "face 3", "face 5"])
    for text in ("C3", "25.0 mm", "E3", "1500 N", "<svg",
                 "A: the underside (face 1)", "B: the −y side face (face 3)", "C: the −x side face (face 5)",
                 "Rest datum <b>A</b>, the underside (face 1), on locators 0 (C3), 1 (D3), 2 (D4).",
                 "Push datum <b>B</b>, the −y side face (face 3), against locators 3 (C2), 4 (D2).",
                 "Close clamp 6, <b>FK-TC-2000 at E3</b>, onto A: holds with <b>1500 N</b> (rated 2000 N). "
                 "Toggle clamps are set by the spindle's pad height: set the pad to touch at 65.0 mm, then close."):
        assert text in page, text
    assert "<script" not in page and "http" not in page.split("</style>", 1)[1]
    assert datum_labels(block_fixture) == ["A: the underside", "B: the −y side face", "C: the −x side face"]


@pytest.mark.parametrize(("outward", "words"), [
    ((0, 0, -1), "the underside"), ((0.1, 0, 1), "the top face"), ((-1, 0, 0), "the −x side face"),
    ((0, 1, 0.2), "the +y side face"), ((np.cos(np.radians(120)), np.sin(np.radians(120)), 0),
                                        "the side face facing 120° from +x"),
    ((np.sin(np.radians(30)), 0, -np.cos(np.radians(30))), "the underside"),     # 30° off vertical: 60° tilt
    ((np.cos(np.radians(45)), 0, -np.sin(np.radians(45))), "the face sloping down towards +x"),
])
def test_a_faces_side_is_named_from_its_outward_normal_on_the_plate(outward, words):
    """Within 20° of vertical the underside or the top; within 20° of horizontal a side face named by
    the grid axis it faces (within 10°) or its angle; between, a sloped face."""
    if words == "the underside" and outward[0]:
        words = "the face sloping down towards +x"               # 60° from the horizontal is not 70°
    assert face_side(outward) == words


def _side_and_down_clamps(catalog, block_plate):
    """The block with a down clamp on its top (contact 6) and a push clamp on its y = 60 face at
    (100, 140, 45) on the plate, pushing -y against the secondary datum from C5 (100, 200), 60 mm
    behind (contact 7, after the down clamp in contact order)."""
    points = np.vstack([_to_plate(PART_POINTS, SETUP), _to_plate([[20, 60, 20]], SETUP)])
    normals = np.vstack([NORMALS, [[0, -1.0, 0]]])
    return realise_contacts(points, normals, [*ROLES, "clamp"], [*PRELOAD, 400.0], catalog, part_mesh=block_plate)


def test_side_clamps_close_before_down_clamps(catalog, block_plate):
    """Once a down clamp holds, the part cannot slide onto its side stops: the sheet's numbered clamp
    steps list the push clamp (contact 7) before the toggle clamp (contact 6), every clamp once, and
    say how each is set."""
    r = _side_and_down_clamps(catalog, block_plate)
    assert r.buildable, r.reason
    assert r.catalog.element(r.element[7]).direction == "side"
    assert clamp_order(r) == [7, 6]
    page = setup_html(block_plate, r, part_name="block")
    steps = re.findall(r'<li><span class="clamp" data-contact="(\d+)">Close clamp (\d+), <b>([^<]+) at ([A-Z]+\d+)</b>',
                       page)
    fx = fixture_table(r)
    clamps = fx[fx["role"] == "clamp"]
    assert [int(c) for c, _, _, _ in steps] == [7, 6]
    assert sorted(int(n) for _, n, _, _ in steps) == sorted(clamps["contact"])
    for c, _, element, hole in steps:
        row = fx.loc[int(c)]
        assert (element, hole) == (row["element"], row["hole"])
    assert "side clamps first" in page
    assert ("<b>FK-PC-3000 at C5</b>, against B: holds with <b>400 N</b> (rated 3000 N). Push clamps are set by "
            "the spindle: set the pad to touch 60.0 mm from the hole's centre at 45.0 mm, then close.") in page


def test_the_elevation_tags_do_not_overlap_and_point_at_their_contacts(catalog, block_plate):
    """One numbered tag per element above the elevation, no two closer than their diameter, each
    with a leader line ending at its contact (x, z), drawn to the view's scale."""
    r = _side_and_down_clamps(catalog, block_plate)
    page = setup_html(block_plate, r, part_name="block")
    elevation = page[page.index('aria-label="Elevation'):]
    elevation = elevation[:elevation.index("</svg>")]
    tags = [(float(x), int(n)) for x, n in re.findall(
        r'<circle class="tag" cx="([\d.]+)"[^>]*/><text class="tagtext"[^>]*>(\d+)</text>', elevation)]
    assert sorted(n for _, n in tags) == list(range(len(r)))
    xs = np.sort([x for x, _ in tags])
    assert np.diff(xs).min() >= 2 * 8.0 - 0.1
    ends = np.array([[float(a), float(b)] for a, b in re.findall(
        r'<polyline class="leader"[^>]*points="[^"]* ([\d.]+),([\d.]+)"/>', elevation)])
    assert len(ends) == len(r)
    # the leader ends are the contacts' (x, z) under one affine map (scale s, y flipped): fit and check
    xz = r.points[:, [0, 2]]
    A = np.column_stack([xz[:, 0], np.ones(len(r))])
    (sx, ox), *_ = np.linalg.lstsq(A, ends[:, 0], rcond=None)
    B = np.column_stack([xz[:, 1], np.ones(len(r))])
    (sz, oz), *_ = np.linalg.lstsq(B, ends[:, 1], rcond=None)
    assert sx > 0 and sz == pytest.approx(-sx, rel=5e-3)       # SVG coordinates to 0.1
    np.testing.assert_allclose(ends[:, 0], sx * xz[:, 0] + ox, atol=0.15)
    np.testing.assert_allclose(ends[:, 1], sz * xz[:, 1] + oz, atol=0.15)


def test_spread_keeps_the_gap_and_moves_no_tag_that_need_not_move():
    from fixturekit.hardware.shop import _spread

    xs = np.array([100.0, 101.0, 102.0, 300.0, 50.0])
    got = _spread(xs, 19.0, 0.0, 1000.0)
    np.testing.assert_allclose(got, [82.0, 101.0, 120.0, 300.0, 50.0])     # the cluster centred on its mean
    assert np.diff(np.sort(got)).min() >= 19.0 - 1e-9
    np.testing.assert_allclose(_spread(np.array([10.0, 50.0, 90.0]), 19.0, 0.0, 100.0), [10.0, 50.0, 90.0])
    np.testing.assert_allclose(_spread(np.array([99.0, 98.0]), 19.0, 0.0, 100.0), [100.0, 81.0])


@pytest.mark.browser
def test_the_setup_sheet_prints_on_one_a4_page(block_fixture, block_plate, tmp_path, artifacts_dir):
    from browser import open_page

    build = check_realised(block_plate, block_fixture)
    loading = loading_check(block_plate, block_fixture)
    page_html = setup_html(block_plate, block_fixture, part_name="block 100 x 60 x 40 mm",
                           datums=["face 1 (-z)", "face 3 (-y)", "face 5 (-x)"], build=build, loading=loading,
                           setup_note="resting on its -z face, 25 mm above the plate")
    path = tmp_path / "setup.html"
    path.write_text(page_html, encoding="utf-8")
    with open_page(path.as_uri(), viewport=(794, 1123)) as (page, log):
        page.screenshot(path=str(artifacts_dir / "setup-sheet.png"), full_page=True)
        pdf = page.pdf(format="A4", print_background=True, prefer_css_page_size=True)
        assert not log.console_errors and not log.page_errors and not log.network_requests
    (artifacts_dir / "setup-sheet.pdf").write_bytes(pdf)
    assert pdf.startswith(b"%PDF")
    assert re.findall(rb"/Count (\d+)", pdf) == [b"1"]
    assert len(re.findall(rb"/Type\s*/Page\b", pdf)) == 1


# -- the fixture as CAD solids -------------------------------------------------------------------

def _in_frame(piece, vertices: np.ndarray) -> np.ndarray:
    """The vertices in the primitive's own frame (its pose inverted)."""
    return trimesh.transform_points(vertices, np.linalg.inv(piece.pose))


def test_each_checked_piece_is_its_primitive_faceted(block_fixture):
    """The pieces the checks test are the primitives CAD builds: every vertex of a piece lies on or
    in its exact primitive (tested in the primitive's own frame), and reaches its extent."""
    from fixturekit.hardware.bodies import element_primitives

    r = block_fixture
    for i, element in enumerate(r.elements()):
        primitives = element_primitives(element, r.hole_xy[i], r.height[i], r.reach[i], r.angle[i])
        pieces = r.pieces(i)
        assert len(primitives) == len(pieces) >= 2 and primitives[0].kind in ("sphere", "cylinder")
        for piece, mesh in zip(primitives, pieces, strict=True):
            np.testing.assert_allclose(piece.pose[:3, :3] @ piece.pose[:3, :3].T, np.eye(3), atol=1e-12)
            v = _in_frame(piece, np.asarray(mesh.vertices))
            if piece.kind == "sphere":
                assert np.linalg.norm(v, axis=1) == pytest.approx(piece.size[0], rel=1e-9)
            elif piece.kind == "cylinder":
                radius, height = piece.size
                assert np.hypot(v[:, 0], v[:, 1]) == pytest.approx(radius, rel=1e-9)
                assert v[:, 2].min() == pytest.approx(0, abs=1e-9) and v[:, 2].max() == pytest.approx(height)
            else:
                np.testing.assert_allclose(v.min(axis=0), 0, atol=1e-9)
                np.testing.assert_allclose(v.max(axis=0), piece.size, rtol=1e-12)


def test_fixture_solids_map_the_plate_to_the_parts_frame_in_mm(block_fixture):
    from fixturekit.hardware.assembly import fixture_solids

    data = fixture_solids(block_fixture, SETUP)
    assert data["units"] == "mm" and [e["element"] for e in data["elements"]] == list(block_fixture.element)
    assert [e["hole"] for e in data["elements"]] == list(block_fixture.labels)
    np.testing.assert_allclose(np.array(data["to_part"]) @ SETUP, np.eye(4), atol=1e-12)
    assert data["plate"]["upper"][2] == 0.0 and len(data["plate"]["holes"]) == 12 * 8
    # a part in inches: the plate is mm, the part's frame scaled to mm stays rigid
    inch = np.diag([25.4, 25.4, 25.4, 1.0])
    inch[:3, 3] = SETUP[:3, 3]
    to_part = np.array(fixture_solids(block_fixture, inch, mm_per_unit=25.4)["to_part"])
    np.testing.assert_allclose(to_part[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(to_part[:3, 3], -SETUP[:3, 3], atol=1e-12)
    with pytest.raises(ValueError, match="not a rotation"):
        fixture_solids(block_fixture, inch)
    bad = realise_contacts(np.array([[100.0, 100.0, 212.0]]), np.array([[0.0, 0.0, 1.0]]), ["locator"], None,
                           block_fixture.catalog)
    with pytest.raises(ValueError, match="must be buildable: contact 0: no locator reaches"):
        fixture_solids(bad, SETUP)


# -- the default study builds its rank-1 fixture from the default catalogue ----------------------

EXAMPLE_BLOCK = Path(__file__).resolve().parents[1] / "parts" / "block_pocket_holes.step"


@pytest.fixture(scope="module")
def built_study(tmp_path_factory):
    """The default study of the example block (80 x 60 x 30 mm, a pocket and holes), its report
    written; the best 2 fixtures snapped and 3 built (8 and 10 by default: the same rank 1, and
    buildable layouts and others to order)."""
    import fixturekit as fk
    from fixturekit.report import write_report

    out = tmp_path_factory.mktemp("built")
    result = fk.run_study(EXAMPLE_BLOCK, fk.StudyConfig().replace(**{"hardware.snap_top": 2, "hardware.build_top": 3}))
    write_report(result, out)
    return result, out


@pytest.mark.slow
def test_the_default_study_builds_rank_1_from_the_catalogue_checked_from_its_files(built_study, catalog):
    """Rank 1 is buildable: every element from the catalogue, in a grid hole, within its ranges
    and rating, and the contacts of contacts.csv, mapped by summary.json's setup.transform, are
    where fixture.csv's holes, reaches, angles and heights put the elements' tips."""
    import json

    _, out = built_study
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hardware"]["buildable"] >= 1 and summary["hardware"]["snapped"] >= 1
    # the first line says so, with the number of elements the shop mounts
    assert summary["verdict"].endswith(f"Built from default_catalog.toml: {summary['hardware']['elements']} elements on "
                                       "the baseplate grid (setup.html, fixture.csv, bom.csv).")
    layouts = pd.read_csv(out / "layouts.csv")
    first = layouts.sort_values("rank").iloc[0]
    # ranks 1..n, each once, every buildable layout before every other
    ranked = layouts[layouts["rank"].notna()].sort_values("rank")
    assert list(ranked["rank"]) == list(range(1, len(ranked) + 1))
    built = ranked["buildable"].to_numpy(float) == 1          # 1, 0, or empty where not built
    assert built[0] and not np.any(~built[:-1] & built[1:])
    assert bool(first["buildable"]) and first["locating_rank"] == 6
    fx = pd.read_csv(out / "fixture.csv")
    # the realisation's tolerance and fixture.csv's 6 digits
    assert_obeys_catalog(fx, catalog, 0.01 + 1e-3, pd.read_csv(out / "bom.csv"))
    contacts = pd.read_csv(out / "contacts.csv")
    mine = contacts[contacts["layout_id"] == first["layout_id"]].sort_values("contact")
    T = np.array(summary["setup"]["transform"])
    plate = mine[["x", "y", "z"]].to_numpy() @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(element_tips(fx), plate, atol=0.02)
    # the transform is rigid (a turn about +z at most: the part keeps its set-up pose) and in mm
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    # the locators fix the part (an independent SVD), and each side element pushes within 10° of its
    # normal (a swivel pad: within its turn)
    loc = mine["role"].to_numpy() == "locator"
    normals = mine[["nx", "ny", "nz"]].to_numpy() @ T[:3, :3].T
    assert locator_rank(plate[loc], normals[loc]) == 6
    side = np.abs(normals[:, 2]) < 0.5
    a = np.radians(fx["angle"].to_numpy())
    push = np.column_stack([np.cos(a), np.sin(a)])[side]
    horizontal = normals[side, :2] / np.linalg.norm(normals[side, :2], axis=1, keepdims=True)
    turn = np.array([max(10.0, catalog.element(e).swivel) for e in fx["element"]])[side]
    assert np.all(np.sum(push * horizontal, axis=1) >= np.cos(np.radians(turn)) - 1e-9)
    assert (out / "setup.html").exists() and (out / "bom.csv").exists()


def test_the_verdict_says_whether_rank_1_is_built_and_why_not():
    from fixturekit.study.tabulate import _hardware_sentence

    why = ("contact 2: no free grid hole within reach of an element that fits (the nearest free hole is 54.4 mm "
           "away horizontally; those elements reach 15.0 to 75.0 mm); contact 4: every element and hole that fits "
           "meets the part or another element (3 tried, the first FK-OS-40-50 at H5)")
    row = pd.Series({"buildable": False, "build_reason": why})
    assert _hardware_sentence(row, {"catalog": "c.toml", "transform": None}) == \
        " Not buildable from c.toml: contact 2: no free grid hole within reach of an element that fits."
    built = pd.Series({"buildable": True, "build_reason": ""})
    assert _hardware_sentence(built, {"catalog": "c.toml", "transform": [[1.0]], "elements": 7}) == \
        " Built from c.toml: 7 elements on the baseplate grid (setup.html, fixture.csv, bom.csv)."
    assert _hardware_sentence(built, None) == ""
