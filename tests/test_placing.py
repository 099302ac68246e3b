"""Placing on the grid where faces are not rectangles, and arranging crowded elements.

- A face with a hole (or an L-shaped face) as a raster: checked against shapely's exact polygon
  distances, and a snap that would put a rest button in the face's hole goes to the nearest hole
  on the face instead.
- The arrangement of elements: when one contact's preferred element blocks every choice of
  another, the search takes that contact's second choice; every pair it returns is clear.
- Swivel pads, and the shipped catalogues by name (a small part built on the small-parts plate:
  tests/test_default_fixture.py's angle block).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh

from fixturekit.access import collision
from fixturekit.config import HardwareConfig
from fixturekit.hardware.catalog import load_catalog
from fixturekit.hardware.placing import _face_raster, _on_face, snap_points
from fixturekit.hardware.realise import _arrange, _Option

#: a 120 mm square face on [-10, 110]^2 with a 20 mm square hole on [40, 60]^2 (plate mm)
OUTER, INNER = (-10.0, 110.0), (40.0, 60.0)


def _square_with_hole() -> np.ndarray:
    """(8, 3, 2) triangles of the face: four trapezoids between the outer and inner squares."""
    (a, b), (c, d) = OUTER, INNER
    outer = np.array([[a, a], [b, a], [b, b], [a, b]])
    inner = np.array([[c, c], [d, c], [d, d], [c, d]])
    tris = []
    for k in range(4):
        o0, o1, i0, i1 = outer[k], outer[(k + 1) % 4], inner[k], inner[(k + 1) % 4]
        tris += [[o0, o1, i1], [o0, i1, i0]]
    return np.array(tris)


def _polygon() -> shapely.Polygon:
    (a, b), (c, d) = OUTER, INNER
    return shapely.Polygon([(a, a), (b, a), (b, b), (a, b)], holes=[[(c, c), (d, c), (d, d), (c, d)]])


@pytest.mark.parametrize("inset", [0.0, 4.0])
def test_the_face_raster_agrees_with_shapely(inset):
    lo, cell, cells = _face_raster(_square_with_hole(), inset)
    polygon = _polygon()
    rng = np.random.default_rng(3)
    points = rng.uniform(-20, 120, size=(4000, 2))
    on = _on_face(points[None], lo[None], cell, cells)[0]
    inside = shapely.contains_xy(polygon, points[:, 0], points[:, 1])
    depth = np.where(inside, shapely.distance(polygon.exterior, shapely.points(points)), 0.0)
    depth = np.minimum(depth, [shapely.distance(polygon.interiors[0], shapely.Point(p)) for p in points])
    depth = np.where(inside, depth, -1.0)
    slack = cell * np.sqrt(2)                      # a cell's diagonal: the raster's resolution
    assert on.any() and (~on).any()
    assert (depth[on] >= inset - slack).all()      # on the raster: on the face, inset from its edges
    assert on[depth >= inset + slack].all()        # well inside the face: on the raster


def test_a_rest_button_does_not_snap_into_the_faces_hole():
    # a locator on the face's underside at (45, 30), 15 mm above the plate: only the 15 mm rest
    # button fits (reach 0), so it snaps to a hole centre. The nearest, (50, 50), is in the face's
    # hole (20.6 mm away); the next, (50, 0), 30.4 mm away, is on the face
    catalog, cfg = load_catalog(), HardwareConfig()
    point = np.array([[[45.0, 30.0, 15.0]]])
    normal, roles = np.array([[0.0, 0.0, 1.0]]), np.array(["locator"])
    inset = 4.0
    extent = np.array([[[[OUTER[0] + inset] * 2, [OUTER[1] - inset] * 2]]])       # (1, 1, 2, 2)
    lo, cell, cells = _face_raster(_square_with_hole(), inset)
    boxed, moved_boxed, _, _ = snap_points(point, normal, roles, catalog, cfg, limits=extent)
    shaped, moved, element, _ = snap_points(point, normal, roles, catalog, cfg, limits=extent,
                                            shapes=[(lo[None], cell, cells)])
    np.testing.assert_allclose(boxed[0, 0, :2], [50.0, 50.0])            # the extent alone: into the hole
    np.testing.assert_allclose(shaped[0, 0, :2], [50.0, 0.0])            # the face: the next hole on it
    assert moved[0, 0] == pytest.approx(np.hypot(5.0, 30.0))
    assert catalog.elements[element[0, 0]].id == "FK-RB-25-15"
    assert shapely.contains_xy(_polygon(), *shaped[0, 0, :2])
    assert moved_boxed[0, 0] < moved[0, 0]


def _box_option(element: int, hole: int, lo) -> _Option:
    box = trimesh.creation.box(extents=(10.0, 10.0, 10.0))
    box.apply_translation(np.asarray(lo, dtype=float) + 5.0)
    return _Option(element, hole, 0.0, 0.0, (box,))


def test_the_arrangement_backs_off_a_first_choice_that_blocks_another_contact():
    # contact 0 prefers a body at x = 0 that overlaps both of contact 1's bodies (x = 5 and x = 8);
    # its second choice, at x = 40, clears them. Taking each contact's first clear choice in turn
    # (contact 0 first: two options each, the lower index first) leaves contact 1 nothing.
    options = {0: [_box_option(0, 0, (0, 0, 0)), _box_option(0, 1, (40, 0, 0))],
               1: [_box_option(1, 2, (5, 0, 0)), _box_option(1, 3, (8, 0, 0))]}
    greedy_blocked = all(collision.distance_many(options[0][0].model(), np.eye(4)[None], o.model())[0][0] < 1.0
                         for o in options[1])
    assert greedy_blocked
    chosen, stuck = _arrange(options, clearance=1.0)
    assert chosen == {0: 1, 1: 0} and stuck == {}
    gap = collision.distance_many(options[0][1].model(), np.eye(4)[None], options[1][0].model())[0][0]
    assert gap >= 1.0


def test_the_arrangement_never_shares_a_hole_and_says_who_is_in_the_way():
    # three contacts and two holes, each contact able to use either: no arrangement exists
    options = {i: [_Option(i, 0, 0.0, 0.0, None), _Option(i, 1, 0.0, 0.0, None)] for i in range(3)}
    chosen, stuck = _arrange(options, clearance=1.0)
    assert len(chosen) == 2 and len({options[i][a].hole for i, a in chosen.items()}) == 2
    (left,) = set(options) - set(chosen)
    assert stuck[left] == set(chosen)


def _one_clamp_catalog(swivel: float | None):
    from fixturekit.hardware.catalog import catalog_from_dict

    clamp = {"id": "CL", "role": "clamp", "direction": "down", "height": [10.0, 80.0], "reach": [30.0, 60.0],
             "diameter": 30.0, "tip_radius": 8.0, "tip": "flat", "force_max": 2000.0}
    if swivel is not None:
        clamp["swivel"] = swivel
    plate = {"pitch": 50.0, "hole_diameter": 16.0, "size": [300.0, 300.0], "thickness": 20.0}
    return catalog_from_dict({"plate": plate, "element": [clamp]}, source="c.toml")


def test_a_swivel_pad_clamps_a_slope_a_fixed_pad_cannot():
    from fixturekit.errors import ConfigError
    from fixturekit.hardware.bodies import element_primitives
    from fixturekit.hardware.realise import realise_contacts

    # a clamp on a face sloping 18° (inward normal 18° off -z), 40 mm from the hole at (100, 100)
    tilt = np.radians(18.0)
    normal = np.array([[np.sin(tilt), 0.0, -np.cos(tilt)]])
    point = np.array([[140.0, 100.0, 40.0]])
    fixed = realise_contacts(point, normal, ["clamp"], [500.0], _one_clamp_catalog(None))
    assert not fixed.buildable and "within 10° of its inward normal" in fixed.reason
    swivel = realise_contacts(point, normal, ["clamp"], [500.0], _one_clamp_catalog(20.0))
    assert swivel.buildable and swivel.element[0] == "CL"
    # the pad turns onto the face: its axis (the tip primitive's z) is the inward normal
    tip = element_primitives(swivel.catalog.element("CL"), swivel.hole_xy[0], swivel.height[0], swivel.reach[0],
                             swivel.angle[0], normal=normal[0])[0]
    np.testing.assert_allclose(tip.pose[:3, 2], normal[0], atol=1e-12)
    np.testing.assert_allclose(tip.pose[:3, 3] + tip.size[1] * tip.pose[:3, 2], point[0], atol=1e-9)
    with pytest.raises(ConfigError, match="'swivel' must be below 45 degrees"):
        _one_clamp_catalog(50.0)


# -- the shipped catalogues ---------------------------------------------------------------------

def test_the_shipped_catalogues_by_name():
    from fixturekit.cli.common import SHIPPED_CATALOGS
    from fixturekit.hardware.catalog import SHIPPED, load_catalog

    assert set(SHIPPED_CATALOGS) == set(SHIPPED)          # the CLI's own copy of the names
    assert load_catalog("small").source == "small_catalog.toml"
    assert load_catalog("default").source == load_catalog().source == "default_catalog.toml"
    assert load_catalog("small").plate.pitch < load_catalog().plate.pitch


def _pocket_clamp_catalog(spindle: float):
    from fixturekit.hardware.catalog import catalog_from_dict

    clamp = {"id": "CL", "role": "clamp", "direction": "down", "height": [10.0, 80.0], "reach": [45.0, 55.0],
             "diameter": 16.0, "tip_radius": 6.0, "tip": "flat", "arm_width": 12.0, "arm_thickness": 8.0,
             "force_max": 2000.0, "spindle": spindle}
    plate = {"pitch": 50.0, "hole_diameter": 12.0, "size": [300.0, 300.0], "thickness": 20.0}
    return catalog_from_dict({"plate": plate, "element": [clamp]}, source="c.toml")


def test_a_clamp_on_a_pockets_floor_reaches_over_the_wall_on_its_spindle():
    """An 80 x 80 x 40 mm block centred on the hole at (100, 100) with a 50 x 50 x 20 mm pocket: a
    clamp on the pocket's floor at the centre (z = 20) must come from a hole 50 mm away, beyond the
    pocket's walls (25 to 40 mm from the centre, 40 mm high). With its arm on its 6 mm pad (28 to
    36 mm high) every arm meets a wall; on a spindle the arm rises over it (its underside at
    20 + 6 + lift >= 40: a lift of 14 mm at least)."""
    from fixturekit.hardware.bodies import element_primitives, part_model, piece_hits_part
    from fixturekit.hardware.realise import realise_contacts
    from fixturekit.hardware.shop import _operation, fixture_table

    block = trimesh.creation.box(extents=(80.0, 80.0, 40.0))
    block.apply_translation((100.0, 100.0, 20.0))
    pocket = trimesh.creation.box(extents=(50.0, 50.0, 20.0 + 1.0))
    pocket.apply_translation((100.0, 100.0, 30.5))
    part = block.difference(pocket)
    assert part.is_watertight and part.volume == pytest.approx(80 * 80 * 40 - 50 * 50 * 20)
    point, normal = np.array([[100.0, 100.0, 20.0]]), np.array([[0.0, 0.0, -1.0]])
    flat = realise_contacts(point, normal, ["clamp"], [300.0], _pocket_clamp_catalog(0.0), part_mesh=part)
    assert not flat.buildable and "meets the part" in flat.reason
    hung = realise_contacts(point, normal, ["clamp"], [300.0], _pocket_clamp_catalog(40.0), part_mesh=part)
    assert hung.buildable and 14.0 <= hung.lift[0] <= 40.0
    assert not piece_hits_part(hung.pieces(0, backoff=0.05), part_model(part))    # the pad backed off its touch
    pad = element_primitives(hung.catalog.element("CL"), hung.hole_xy[0], hung.height[0], hung.reach[0],
                             hung.angle[0], normal=normal[0], lift=hung.lift[0])[0]
    np.testing.assert_allclose(pad.pose[:3, 3], [100.0, 100.0, 26.0], atol=1e-9)   # the pad stands on the contact
    assert fixture_table(hung)["spindle"].iloc[0] == pytest.approx(hung.lift[0])
    # the setup sheet's step says how far the arm stands up
    assert f"the arm {hung.lift[0]:.1f} mm above the pad" in _operation(hung, 0)


# -- tilting side elements (issue 19: steep side datums) -----------------------------------------

#: a side face sloping 30° off vertical: its inward normal points 30° below horizontal, towards -x
SLOPE = np.radians(30.0)
SLOPED_NORMAL = np.array([-np.cos(SLOPE), 0.0, -np.sin(SLOPE)])
#: the contact on it, 40 mm in front of the hole at (100, 100) (hole C3), 20 mm above the plate
SLOPED_CONTACT = np.array([60.0, 100.0, 20.0])


def _tilt_catalog(tilt=(-45.0, 45.0), pivot=(20.0, 90.0)):
    from fixturekit.hardware.catalog import catalog_from_dict

    fixed = {"id": "SL", "role": "locator", "direction": "side", "height": [10.0, 90.0], "reach": [15.0, 70.0],
             "diameter": 25.0, "tip_radius": 5.0}
    tilting = {"id": "AS", "role": "locator", "direction": "side", "height": list(pivot), "reach": [30.0, 70.0],
               "diameter": 40.0, "tip_radius": 8.0, "tip": "flat", "tilt": list(tilt), "parts": 3}
    plate = {"pitch": 50.0, "hole_diameter": 16.0, "size": [300.0, 300.0], "thickness": 20.0}
    return catalog_from_dict({"plate": plate, "element": [fixed, tilting]}, source="t.toml")


def _sloped_block() -> trimesh.Trimesh:
    """A block 60 mm deep and 40 mm high whose +x face slopes 30° through the contact (its outward
    normal (cos 30°, 0, sin 30°)): the face runs from x = 71.5 at the plate to x = 48.5 at the top."""
    foot, top = 60.0 + 20.0 * np.tan(SLOPE), 60.0 - 20.0 * np.tan(SLOPE)
    corners = [(x, y, z) for y in (70.0, 130.0) for x, z in ((-20.0, 0.0), (-20.0, 40.0), (foot, 0.0), (top, 40.0))]
    part = trimesh.convex.convex_hull(np.array(corners))
    assert part.is_watertight and abs((part.vertices - SLOPED_CONTACT) @ SLOPED_NORMAL).min() < 1e-9
    return part


def test_a_tilting_stop_sets_its_head_to_a_30_degree_slope_a_fixed_stop_cannot():
    """Derived on paper: the push must be the inward normal, 30° down towards -x, so the hole lies
    straight behind the contact along +x: (100, 100), 40 mm away (C3; (150, 100) is 90 mm away, out
    of reach, and (100, 50) or (100, 150) turn the push 44° off the normal). The head is set to
    -30°, its pivot 40 tan 30° = 23.1 mm above the contact (43.1 mm, in the 20-90 mm range)."""
    from fixturekit.hardware.bodies import element_primitives, part_model, piece_hits_part
    from fixturekit.hardware.checks import _swept_down, check_realised, loading_check
    from fixturekit.hardware.realise import realise_contacts
    from fixturekit.hardware.shop import _loading_steps, datum_groups, fixture_table, setup_html

    part = _sloped_block()
    point, normal = SLOPED_CONTACT[None], SLOPED_NORMAL[None]
    catalog = _tilt_catalog()
    r = realise_contacts(point, normal, ["locator"], None, catalog, part_mesh=part)
    assert r.buildable and r.element[0] == "AS" and r.labels[0] == "C3"
    np.testing.assert_allclose(r.hole_xy[0], [100.0, 100.0])
    assert r.reach[0] == pytest.approx(40.0) and r.angle[0] == pytest.approx(180.0)
    assert r.tilt[0] == pytest.approx(-30.0)
    # the pad's axis is the push (the inward normal), its face on the contact; the plunger starts at the pivot
    tip, post, plunger = element_primitives(catalog.element("AS"), r.hole_xy[0], r.height[0], r.reach[0],
                                            r.angle[0], normal=normal[0], tilt=r.tilt[0])
    np.testing.assert_allclose(tip.pose[:3, 2], SLOPED_NORMAL, atol=1e-12)
    np.testing.assert_allclose(tip.pose[:3, 3] + tip.size[1] * tip.pose[:3, 2], SLOPED_CONTACT, atol=1e-9)
    pivot = 20.0 + 40.0 * np.tan(SLOPE)
    np.testing.assert_allclose(plunger.pose[:3, 3], [100.0, 100.0, pivot], atol=1e-9)
    assert plunger.size[1] == pytest.approx(40.0 / np.cos(SLOPE))
    assert post.size[1] == pytest.approx(pivot + 20.0)                     # the post: D / 2 above the pivot
    # its solid clears the part (FCL), backed off its touch, and the build check agrees
    assert not piece_hits_part(r.pieces(0, backoff=HardwareConfig().backoff), part_model(part))
    assert check_realised(part, r).status == "OK"
    # lowered straight down, the face (facing up) comes through the pad; lowered beside the stop and
    # pushed onto it, the part meets nothing
    lowered = loading_check(part, r)
    assert piece_hits_part(_swept_down(r.pieces(0, backoff=HardwareConfig().backoff), 0.0, lowered.lift),
                           part_model(part))
    assert lowered.status == "OK" and lowered.slide[0] > 0
    fx = fixture_table(r)
    assert fx["tilt"].iloc[0] == pytest.approx(-30.0)
    assert catalog.element("AS").tilt[0] <= fx["tilt"].iloc[0] <= catalog.element("AS").tilt[1]
    assert "the head at 30° down, its pivot 43.1 mm above the plate" in _loading_steps(r, datum_groups(r), None)[0]
    sheet = setup_html(part, r, loading=lowered)
    assert "180.0°, head 30° down" in sheet and "mm back from locator 0, then pushed onto it" in sheet
    # the fixed stop alone: no direction within its 10°
    fixed_only = _tilt_catalog(tilt=(0.0, 0.0))
    r0 = realise_contacts(point, normal, ["locator"], None, fixed_only, part_mesh=part)
    assert not r0.buildable and "no locator pushes within 10° of its inward normal" in r0.reason
    assert "tilts" not in r0.reason
    # a vertical face: the fixed stop wins (one part against three)
    flat = realise_contacts(point, np.array([[-1.0, 0.0, 0.0]]), ["locator"], None, catalog)
    assert flat.buildable and flat.element[0] == "SL" and flat.tilt[0] == 0.0


def test_a_slope_steeper_than_the_tilt_range_is_refused_in_words():
    from fixturekit.errors import ConfigError
    from fixturekit.hardware.realise import realise_contacts

    steep = np.radians(60.0)
    normal = np.array([[-np.cos(steep), 0.0, -np.sin(steep)]])
    r = realise_contacts(SLOPED_CONTACT[None], normal, ["locator"], None, _tilt_catalog())
    assert not r.buildable
    assert ("no locator pushes within 10° of its inward normal (-0.50, 0.00, -0.87) (the catalogue's locators "
            "push side; a side locator tilts from 45° down to 45° up, the normal is 60° down)") in r.reason
    with pytest.raises(ConfigError, match=r"t.toml: element 'AS': 'tilt' must be \[lo, hi\]"):
        _tilt_catalog(tilt=(30.0, -30.0))
    from fixturekit.hardware.catalog import catalog_from_dict
    up = {"id": "UP", "role": "locator", "direction": "up", "height": [10.0, 20.0], "reach": [0.0, 0.0],
          "diameter": 16.0, "tip_radius": 5.0, "tilt": [-10.0, 10.0]}
    plate = {"pitch": 50.0, "hole_diameter": 16.0, "size": [300.0, 300.0], "thickness": 20.0}
    with pytest.raises(ConfigError, match=r"u\.toml: element 'UP': 'tilt' is for an element pushing sideways"):
        catalog_from_dict({"plate": plate, "element": [up]}, source="u.toml")


def test_a_contact_on_a_slope_slides_down_its_face_until_the_pivot_is_in_range():
    """The tilting stop's pivot at most 50 mm high. From z0 = 36 on the 30° face (16 mm above the
    contact above, so x0 = 60 - 16 tan 30°, 40 + 16 tan 30° in front of the hole) the pivot would be
    36 + (40 + 16 tan 30°) tan 30° = 64.4 mm. Sliding down the face to z, the depth is
    40 + (z - 20) tan 30° and the pivot z + 40 tan 30° + (z - 20) / 3 = 50: z = 25.18 mm, on the face's
    plane, straight in front of the hole."""
    from fixturekit.hardware.realise import realise_contacts

    catalog = _tilt_catalog(pivot=(20.0, 50.0))
    z0 = 36.0
    start = np.array([[[60.0 - (z0 - 20.0) * np.tan(SLOPE), 100.0, z0]]])
    targets, moved, element, _ = snap_points(start, SLOPED_NORMAL[None], np.array(["locator"]), catalog)
    z = (50.0 + 20.0 / 3.0 - 40.0 * np.tan(SLOPE)) * 0.75
    assert catalog.elements[element[0, 0]].id == "AS"
    np.testing.assert_allclose(targets[0, 0], [60.0 - (z - 20.0) * np.tan(SLOPE), 100.0, z], atol=1e-3)
    assert abs((targets[0, 0] - SLOPED_CONTACT) @ SLOPED_NORMAL) < 1e-9              # on the face's plane
    assert moved[0, 0] == pytest.approx((z0 - z) / np.cos(SLOPE), abs=1e-3)          # along the slope
    r = realise_contacts(targets[0], SLOPED_NORMAL[None], ["locator"], None, catalog)
    assert r.buildable and r.tilt[0] == pytest.approx(-30.0)
    assert r.height[0] - r.reach[0] * np.tan(np.radians(r.tilt[0])) <= 50.0 + HardwareConfig().position_tol


def test_a_side_contact_on_an_18_degree_slope_moves_along_the_face_not_off_it():
    """A swivel push clamp (20°) on a face 18° off vertical, the contact below the clamp's lowest
    setting (10 mm): it rises to 10 mm up the face, so it moves towards the hole by 8 tan 18° and
    stays on the face's plane (a vertical move would leave it 8 sin 18° = 2.5 mm off)."""
    from fixturekit.hardware.catalog import catalog_from_dict

    clamp = {"id": "PC", "role": "clamp", "direction": "side", "height": [10.0, 60.0], "reach": [30.0, 80.0],
             "diameter": 32.0, "tip_radius": 8.0, "tip": "flat", "swivel": 20.0, "force_max": 3000.0}
    plate = {"pitch": 50.0, "hole_diameter": 16.0, "size": [300.0, 300.0], "thickness": 20.0}
    catalog = catalog_from_dict({"plate": plate, "element": [clamp]}, source="c.toml")
    a = np.radians(18.0)
    normal = np.array([[-np.cos(a), 0.0, np.sin(a)]])          # the face overhangs: pushed 18° upward
    start = np.array([[[60.0, 100.0, 2.0]]])
    targets, moved, _, _ = snap_points(start, normal, np.array(["clamp"]), catalog)
    np.testing.assert_allclose(targets[0, 0], [60.0 + 8.0 * np.tan(a), 100.0, 10.0], atol=1e-9)
    assert abs((targets[0, 0] - start[0, 0]) @ normal[0]) < 1e-9
    assert moved[0, 0] == pytest.approx(8.0 / np.cos(a))


def _random_snaps(rng, count: int):
    """Random snap_points problems on the shipped catalogue: up, down and side contacts (some on
    slopes a tilting element takes), P moved copies, and half the time the faces' limits, rasters
    and the part's outline, and half of those the insets (the arguments place_on_grid passes)."""
    from fixturekit.hardware.placing import _side, _tangent
    from fixturekit.hardware.realise import _table

    catalog = load_catalog()
    cfg = HardwareConfig()
    _, hole_xy = catalog.plate.holes()
    for _ in range(count):
        m, P = int(rng.integers(3, 9)), int(rng.integers(1, 25))
        kind = rng.choice(["up", "down", "side"], size=m)
        elevation = np.where(kind == "side", rng.choice([0.0, 0.0, 18.0, -30.0, 40.0], size=m), 0.0)
        phi = rng.uniform(0, 2 * np.pi, m)
        e = np.radians(elevation)
        normals = np.where((kind == "side")[:, None], np.column_stack([np.cos(e) * np.cos(phi), np.cos(e) * np.sin(phi),
                                                                      np.sin(e)]),
                           np.where((kind == "up")[:, None], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]))
        roles = np.where(kind == "down", "clamp", rng.choice(["locator", "clamp"], size=m)).astype(object)
        roles[kind == "up"] = "locator"
        base = np.column_stack([rng.uniform(150, 450, m), rng.uniform(100, 300, m), rng.uniform(5, 90, m)])
        points = base[None] + np.column_stack([rng.uniform(0, 50, (P, 2)), np.zeros(P)])[:, None, :]
        kw = {}
        if rng.random() < 0.5:
            side = _side(normals, _table(catalog), cfg)
            coords = np.stack([np.column_stack([points[:, i, :2] @ _tangent(normals[i]), points[:, i, 2]]) if side[i]
                               else points[:, i, :2] for i in range(m)], axis=1)               # (P, m, 2)
            kw["limits"] = np.stack([coords - rng.uniform(0, 40, (P, m, 2)), coords + rng.uniform(0, 40, (P, m, 2))],
                                    axis=2)
            shapes = []
            for i in range(m):
                tris = coords[0, i] + rng.uniform(-40, 40, (6, 3, 2))
                lo, cell, cells = _face_raster(tris, float(rng.uniform(0, 3)))
                shapes.append(None if rng.random() < 0.3 else (lo[None] + coords[:, i] - coords[0, i], cell, cells))
            kw["shapes"] = shapes
            kw["outside"] = rng.uniform(-60, 40, (P, len(hole_xy)))
            if rng.random() < 0.5:           # the limits keep the smallest tip's inset: larger tips go further in
                kw["insets"] = rng.uniform(0, 5, m)
        yield points, normals, roles, catalog, cfg, kw


def test_snap_points_equals_the_one_element_at_a_time_reference_bit_for_bit(rng):
    """snap_points tries every element that fits a contact at once; the reference
    (tests/placing_reference.py, the code before) one after another. On random problems both give
    the same targets, moves, elements and holes to the last bit; most contacts do snap, some to a
    tilting element and some (where no stop reaches) to a pin."""
    from placing_reference import snap_points_reference

    snapped = tilted = pins = total = 0
    for points, normals, roles, catalog, cfg, kw in _random_snaps(rng, 120):
        fast = snap_points(points, normals, roles, catalog, cfg, **kw)
        ref = snap_points_reference(points, normals, roles, catalog, cfg, **kw)
        for a, b in zip(fast, ref, strict=True):
            assert np.array_equal(a, b)
        snapped += int(np.isfinite(fast[1]).sum())
        total += fast[1].size
        chosen = [catalog.elements[e] for e in fast[2].ravel() if e >= 0]
        tilted += sum(bool(np.any(e.tilt)) for e in chosen)
        pins += sum(e.pin for e in chosen)
    assert snapped > total // 3 and tilted > 0 and pins > 0
