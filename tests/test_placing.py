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
    return _Option(element, hole, 0.0, 0.0, collision.bvh_model(box))


def test_the_arrangement_backs_off_a_first_choice_that_blocks_another_contact():
    # contact 0 prefers a body at x = 0 that overlaps both of contact 1's bodies (x = 5 and x = 8);
    # its second choice, at x = 40, clears them. Taking each contact's first clear choice in turn
    # (contact 0 first: two options each, the lower index first) leaves contact 1 nothing.
    options = {0: [_box_option(0, 0, (0, 0, 0)), _box_option(0, 1, (40, 0, 0))],
               1: [_box_option(1, 2, (5, 0, 0)), _box_option(1, 3, (8, 0, 0))]}
    greedy_blocked = all(collision.distance_many(options[0][0].model, np.eye(4)[None], o.model)[0][0] < 1.0
                         for o in options[1])
    assert greedy_blocked
    chosen, stuck = _arrange(options, clearance=1.0)
    assert chosen == {0: 1, 1: 0} and stuck == {}
    gap = collision.distance_many(options[0][1].model, np.eye(4)[None], options[1][0].model)[0][0]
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
