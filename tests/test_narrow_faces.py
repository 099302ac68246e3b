"""Clamps on narrow edge faces and swivel pads beside a fillet (issue 19: real parts that did not build).

- A plate's edge 6 mm tall (plate_holes.STL: a 12.7 mm plate whose edges are a 6.35 mm flat band
  under a fillet) takes only a tip that keeps half its radius inside it, so a 16 mm swivel pad
  (R8: 4 mm in from each edge) cannot sit on it and the 8 mm flat spindle end (R4) can. Each
  element keeps its own tip's inset: the largest fitting tip's for every element refused the edge
  to the small one too.
- A swivel pad turned onto a contact normal that leans 3.4° (the smoothed normal of a flat band
  just below a fillet) stands 8 sin 3.4° = 0.47 mm into the flat face under it; the real pad
  swivels flat onto the facet it touches, so the realisation turns it onto the facet's normal.
- plate_holes.STL itself: the default study (one pose, fewer layouts snapped and built) builds
  rank 1, and its fixture.csv and bom.csv obey the catalogue.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import trimesh

from fixturekit.config import HardwareConfig
from fixturekit.hardware.catalog import load_catalog
from fixturekit.hardware.placing import place_on_grid
from fixturekit.hardware.realise import realise_contacts

#: the plate part of the first test: 150 x 100 mm, its edges EDGE mm tall (set-up frame, mm)
SIZE, EDGE = (150.0, 100.0), 6.0


def _plate_faces() -> dict[str, np.ndarray]:
    """The plate part's faces as triangles (k, 3, 3), set-up frame: x in [-75, 75], y in [-50, 50],
    z in [0, EDGE]."""
    box = trimesh.creation.box(extents=(*SIZE, EDGE))
    box.apply_translation([0.0, 0.0, EDGE / 2])
    tris, normals = box.triangles, box.face_normals
    names = {"bottom": (0, 0, -1), "top": (0, 0, 1), "-x": (-1, 0, 0), "+x": (1, 0, 0), "-y": (0, -1, 0),
             "+y": (0, 1, 0)}
    return {k: tris[np.all(np.isclose(normals, v), axis=1)] for k, v in names.items()}


def test_a_6_mm_edge_takes_the_8_mm_flat_spindle_and_each_tip_keeps_its_own_inset():
    faces = _plate_faces()
    a, b = SIZE[0] / 2, SIZE[1] / 2
    # 3-2-1: three rests under it, two stops on -y, one on -x; push clamps on +x and +y, one down clamp
    points = np.array([[-50, -30, 0], [50, -30, 0], [0, 35, 0], [-40, -b, EDGE / 2], [40, -b, EDGE / 2],
                       [-a, 0, EDGE / 2], [a, 10, EDGE / 2], [10, b, EDGE / 2], [0, 0, EDGE]], dtype=float)
    normals = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 1, 0], [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, -1, 0],
                        [0, 0, -1]], dtype=float)
    roles = np.array(["locator"] * 6 + ["clamp"] * 3)
    regions = [faces[k] for k in ("bottom", "bottom", "bottom", "-y", "-y", "-x", "+x", "+y", "top")]
    outline = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    catalog, cfg = load_catalog(), HardwareConfig()
    inset = 1.0
    placements, why = place_on_grid(points, normals, roles, catalog, cfg, footprint=outline, regions=regions,
                                    inset=inset)
    assert placements, why
    tips = {e.id: e.tip_radius for e in catalog.elements}
    for p in placements:
        # the edge clamps: only the flat spindle end fits a 6 mm edge (a 16 mm swivel pad needs 8 mm)
        assert list(p.element[6:8]) == ["FK-PC-3000-F8", "FK-PC-3000-F8"]
        for i in range(3, 8):
            # every side tip keeps max(inset, half its radius) inside the edge's height [seat, seat + 6]
            keep = max(inset, 0.5 * tips[p.element[i]])
            z = p.points[i, 2] - p.seat
            assert keep - 1e-6 <= z <= EDGE - keep + 1e-6, (i, p.element[i], z)


def _box_in_plate() -> trimesh.Trimesh:
    """A 100 x 100 x 30 mm block standing 10 mm above the plate: x in [50, 150], y in [37, 137], z in [10, 40]."""
    box = trimesh.creation.box(extents=(100.0, 100.0, 30.0))
    box.apply_translation([100.0, 87.0, 25.0])
    return box


def test_a_swivel_pad_sits_flat_on_the_facet_under_a_leaning_contact_normal():
    # the contact on the block's face y = 37, 20 mm up, 15° round from the hole at (100, 0): the
    # plain push clamp's swivel (20°) takes the 15°, the flat spindle end (10°) does not. Its
    # normal leans 3.4° down, as the smoothed normal of a flat band just below a fillet does
    lean = np.radians(3.4)
    point = np.array([[100.0 + 37.0 * np.tan(np.radians(15.0)), 37.0, 20.0]])
    normal = np.array([[0.0, np.cos(lean), -np.sin(lean)]])
    catalog, cfg = load_catalog(), HardwareConfig()
    r = realise_contacts(point, normal, ["clamp"], [500.0], catalog, cfg, part_mesh=_box_in_plate())
    assert r.buildable, r.reason
    assert r.element[0] == "FK-PC-3000"
    np.testing.assert_allclose(r.hole_xy[0], [100.0, 0.0])
    np.testing.assert_allclose(r.pad_normals[0], [0.0, 1.0, 0.0], atol=1e-12)   # the facet's, not the lean
    np.testing.assert_allclose(r.normals[0], normal[0])                          # the contact keeps its own
    # the pad turned onto the leaning normal would stand 8 sin 3.4° = 0.47 mm into the face: its
    # lowest rim point, 8 cos 3.4° below the contact, lies at y = 37 + 0.47 on the pad's plane
    rim_depth = 8.0 * np.sin(lean)
    assert rim_depth == pytest.approx(0.474, abs=1e-3) and rim_depth > cfg.backoff


def test_a_pad_that_cannot_swivel_onto_the_facet_still_collides_in_words():
    # the same contact 25° round from its hole: beyond the push clamp's 20° swivel, and its pad
    # turned onto the leaning normal meets the block; no element realises it and the reason says so
    lean = np.radians(3.4)
    point = np.array([[100.0 + 37.0 * np.tan(np.radians(25.0)), 37.0, 20.0]])
    normal = np.array([[0.0, np.cos(lean), -np.sin(lean)]])
    catalog = load_catalog()
    keep = [e for e in catalog.elements if e.id in ("FK-PC-3000", "FK-PC-3000-F8")]
    sub = dataclasses.replace(catalog, elements=tuple(keep))
    r = realise_contacts(point, normal, ["clamp"], [500.0], sub, HardwareConfig(), part_mesh=_box_in_plate())
    assert not r.buildable
    assert r.reason.startswith("contact 0: ")


@pytest.mark.slow
def test_plate_holes_default_study_builds_a_fixture_that_obeys_the_catalogue(tmp_path, realparts_dir):
    from shop_files import assert_obeys_catalog, element_tips

    from fixturekit import StudyConfig, run_study
    from fixturekit.report import write_report

    # its best pose (resting on its unfilleted face), no clamp-force refinement, two fixtures snapped
    config = StudyConfig(units="mm").replace(**{"setup.up": "0,0,-1", "search.refine_rounds": 0,
                                                "hardware.snap_top": 2, "hardware.build_top": 2})
    result = run_study(realparts_dir / "plate_holes.STL", config)
    write_report(result, tmp_path)
    layouts = pd.read_csv(tmp_path / "layouts.csv", low_memory=False)
    first = layouts[layouts["rank"] == 1].iloc[0]
    assert bool(first["buildable"]), first["build_reason"]
    fx, bom = pd.read_csv(tmp_path / "fixture.csv"), pd.read_csv(tmp_path / "bom.csv")
    assert_obeys_catalog(fx, load_catalog(), 0.01 + 1e-3, bom)
    # the elements' tips are rank 1's contacts mapped by setup.transform
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["hardware"]["catalog"] == "default_catalog.toml"
    contacts = pd.read_csv(tmp_path / "contacts.csv", low_memory=False)
    mine = contacts[contacts["layout_id"] == first["layout_id"]].sort_values("contact")
    T = np.array(summary["setup"]["transform"])
    np.testing.assert_allclose(element_tips(fx), mine[["x", "y", "z"]].to_numpy() @ T[:3, :3].T + T[:3, 3], atol=0.02)
