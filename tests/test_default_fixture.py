"""The default study designs a fixture (issue 18): it locates the part, holds the loads in N, and
ranks by the least clamp force.

Each reported rank-1 fixture is checked from what the files hold (contacts.csv, summary.json)
with methods that share no code with fixturekit (tests/independent.py): the locators' rank by SVD,
force closure by a qhull hull test, every load case held with the reported preloads, and the
least total preload by a dense HiGHS LP built here.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import trimesh
from configs import FIXTURE_QUICK
from independent import clamp_lp, locator_rank, qhull_closure

from fixturekit import StudyConfig, run_study
from fixturekit.closure.wrenches import epsilon_quality
from fixturekit.config import MATERIALS
from fixturekit.report import write_report

STEEL = MATERIALS["steel"]
G = 9.81


def _block(tmp_path, name="block.stl", size=(100.0, 60.0, 40.0), at=(0.0, 0.0, 0.0), scale=1.0):
    mesh = trimesh.creation.box(extents=size)
    mesh.apply_translation(np.asarray(size) / 2 + np.asarray(at))
    mesh.apply_scale(scale)
    path = tmp_path / name
    mesh.export(path)
    return path


def _check_from_files(folder, mu, sides):
    """Re-check the rank-1 fixture from contacts.csv and summary.json alone; returns its total (N)."""
    summary = json.loads((folder / "summary.json").read_text())
    layouts = pd.read_csv(folder / "layouts.csv", low_memory=False)
    contacts = pd.read_csv(folder / "contacts.csv", low_memory=False)
    best = layouts[layouts["rank"] == 1].iloc[0]
    mine = contacts[contacts["layout_id"] == best["layout_id"]].sort_values("contact")
    pts = mine[["x", "y", "z"]].to_numpy(float)
    nrm = mine[["nx", "ny", "nz"]].to_numpy(float)
    roles = mine["role"].to_numpy(str)
    loc = roles == "locator"
    assert locator_rank(pts[loc], nrm[loc]) == 6, "the rank-1 locators do not fix the part"
    assert (roles == "clamp").sum() >= 1
    closed, p = qhull_closure(pts, nrm, mu=mu, sides=sides)
    assert closed and p == pytest.approx(best["p"], rel=1e-5, abs=1e-7)
    loads = np.array([[*case["force"], *case["moment"]] for case in summary["loads"]])
    assert len(loads) >= 2
    forces = mine.loc[mine["role"] == "clamp", "clamp_force"].to_numpy(float)
    _, _, held = clamp_lp(pts, nrm, roles, loads, mu=mu, sides=sides, fixed=forces)
    assert held.all(), f"load cases not held with the reported preloads: {np.flatnonzero(~held)}"
    status, least, _ = clamp_lp(pts, nrm, roles, loads, mu=mu, sides=sides)
    assert status == 0
    assert best["min_clamp_force"] == pytest.approx(least, rel=0.01)
    assert forces.sum() == pytest.approx(best["min_clamp_force"], rel=1e-6)
    return float(best["min_clamp_force"]), summary


def test_a_block_needs_exactly_the_clamp_force_that_balances_the_lift(tmp_path):
    """3-2-1 on a 100 x 60 x 40 mm steel block, frictionless, one load case: 500 N lifting the block
    through its centre of mass c = (50, 30, 20). The primary locators push up, the clamp opposite
    them presses down. On paper: V = 2.4e-4 m^3, W = 7850 * 2.4e-4 * 9.81 = 18.482 N. With the clamp
    at q, the primary locators carry sum N = P - (500 - W) >= 0 at the point
    (P q - (500 - W) c) / (P - 500 + W), which must lie in their triangle: P >= 500 - W, with equality
    only for q over c. So the hand-placed layout with its clamp at (50, 30, 40) needs exactly
    P = 481.518 N and no side clamp, and no study can do with less."""
    from fixturekit.study.check import check_layouts_given

    path = _block(tmp_path)
    config = StudyConfig.from_dict({"mu": 0.0, "setup": {"up": "+z"}, "hardware": {"build_top": 0},
                                    "loads": [{"name": "lift", "force": [0, 0, 500.0], "point": [50, 30, 20]}]})
    weight = STEEL * 100 * 60 * 40 * 1e-9 * G
    pts = np.array([[20, 10, 0], [80, 10, 0], [50, 50, 0], [0, 15, 20], [0, 45, 20], [30, 0, 20],
                    [50, 30, 40], [100, 30, 20], [50, 60, 20]], float)
    nrm = np.array([[0, 0, 1]] * 3 + [[1, 0, 0]] * 2 + [[0, 1, 0]] + [[0, 0, -1], [-1, 0, 0], [0, -1, 0]], float)
    given = pd.DataFrame({"layout_id": 7, "contact": range(9), "x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2],
                          "nx": nrm[:, 0], "ny": nrm[:, 1], "nz": nrm[:, 2],
                          "role": ["locator"] * 6 + ["clamp"] * 3})
    checked = check_layouts_given(path, given, config)
    row = checked.layouts.iloc[0]
    assert row["locating_rank"] == 6 and bool(row["clamp_holds"]) and bool(row["force_closure"])
    assert row["min_clamp_force"] == pytest.approx(500.0 - weight, rel=1e-6)
    forces = checked.contacts.sort_values("contact")["clamp_force"].to_numpy()[6:]
    assert forces == pytest.approx([500.0 - weight, 0.0, 0.0], abs=1e-6)
    # the study finds a fixture at that bound: within 0.5 %, never below
    result = run_study(path, config)
    best = result.best
    assert best is not None and best["locating_rank"] == 6 and bool(best["clamp_holds"])
    assert 500.0 - weight - 1e-6 <= best["min_clamp_force"] <= 1.005 * (500.0 - weight)
    mine = result.layout_contacts(best["layout_id"])
    pressing = mine[(mine["role"] == "clamp") & (mine["clamp_force"] > 1e-6)]
    assert len(pressing) == 1 and pressing["nz"].iloc[0] == pytest.approx(-1.0)     # on the top, down
    primary = mine[(mine["role"] == "locator") & np.isclose(mine["nz"], 1.0)]
    assert len(primary) == 3 and np.allclose(primary["z"], 0.0)                     # on the bottom
    assert result.summary["setup"]["up"] == [0.0, 0.0, 1.0]
    assert [c["name"] for c in result.summary["loads"]] == ["gravity", "lift"]
    assert result.summary["loads"][0]["force"][2] == pytest.approx(-weight)


def test_epsilon_of_twelve_frictionless_contacts_on_a_cube():
    """Two frictionless contacts on each face of the cube [-1, 1]^3, at +-d from the face centre
    along a tangent that cycles x -> y -> z. Face +-x gives the wrenches (-+1, 0, 0 | 0, 0, +-d/r)
    (moments about the centre over r = sqrt(3)), so the hull is the convex hull of three
    rectangles [-1, 1] x [-d/r, d/r] in orthogonal planes (f_x, m_z), (f_y, m_x), (f_z, m_y). Its
    support function is max_k (|u_fk| + (d/r)|u_mk|) >= (d/r) max_k |u_k| >= (d/r) / sqrt(3), with
    equality for the pure moment (1, 1, 1) / sqrt(3): epsilon = d / (r sqrt(3)) = d / 3."""
    d = 0.5
    eye = np.eye(3)
    pts, nrm = [], []
    for k in range(3):
        tangent = eye[(k + 1) % 3]
        for s in (1, -1):
            for o in (1, -1):
                pts.append(s * eye[k] + o * d * tangent)
                nrm.append(-s * eye[k])
    eps = epsilon_quality(np.array(pts)[None], np.array(nrm)[None], mu=0.0, cone_sides=4,
                          center=np.zeros(3), radius=np.sqrt(3))
    assert eps[0] == pytest.approx(d / 3, rel=1e-9)
    # the same contacts moved and scaled with the part: epsilon does not change
    moved = epsilon_quality((np.array(pts) * 25.4 + [10, -3, 7])[None], np.array(nrm)[None], mu=0.0,
                            cone_sides=4, center=np.array([10, -3, 7.0]), radius=25.4 * np.sqrt(3))
    assert moved[0] == pytest.approx(d / 3, rel=1e-9)


def test_epsilon_of_a_cubes_six_face_centre_contacts():
    """Face-centre contacts of the cube [-1, 1]^3 with 4-sided cones along the axes (the
    documented frames) carry no moment of their normals; only friction turns the part, mu per
    unit normal force at lever 1, so the pure moment direction (1, 1, 1) / sqrt(3) is met at
    mu / (r sqrt(3)) with r = sqrt(3): epsilon = mu / 3."""
    eye = np.eye(3)
    pts = np.concatenate([eye, -eye])
    for mu in (0.3, 0.5):
        eps = epsilon_quality(pts[None], -pts[None], mu=mu, cone_sides=4, center=np.zeros(3), radius=np.sqrt(3))
        assert eps[0] == pytest.approx(mu / 3, rel=1e-9)


def test_the_rank_keys_do_not_change_under_translation_and_units(tmp_path):
    """One 3-2-1 layout of a block scored in mm at the origin and in inches moved elsewhere: the
    locating rank, the total clamp preload (N), epsilon and the position error (as a length) agree."""
    from fixturekit.study.check import check_layouts_given

    mm = _block(tmp_path, "mm.stl")
    inch = _block(tmp_path, "in.stl", at=(300.0, -120.0, 55.0), scale=1 / 25.4)
    pts = np.array([[20, 10, 0], [80, 10, 0], [50, 50, 0], [0, 15, 20], [0, 45, 20], [30, 0, 20],
                    [50, 30, 40], [100, 30, 20], [50, 60, 20]], float)
    nrm = np.array([[0, 0, 1]] * 3 + [[1, 0, 0]] * 2 + [[0, 1, 0]] + [[0, 0, -1], [-1, 0, 0], [0, -1, 0]], float)
    roles = ["locator"] * 6 + ["clamp"] * 3
    rows = []
    for path, units, shift, scale in ((mm, "mm", 0.0, 1.0), (inch, "in", np.array([300.0, -120.0, 55.0]), 1 / 25.4)):
        p = (pts + shift) * scale
        table = pd.DataFrame({"layout_id": 1, "contact": range(9), "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                              "nx": nrm[:, 0], "ny": nrm[:, 1], "nz": nrm[:, 2], "role": roles})
        config = StudyConfig.from_dict({"units": units, "setup": {"up": "+z"},
                                        "fixture": {"tolerance": 0.01 * scale}})
        result = check_layouts_given(path, table, config)
        rows.append(result.layouts.iloc[0])
    a, b = rows
    assert a["locating_rank"] == b["locating_rank"] == 6
    assert bool(a["clamp_holds"]) and bool(b["clamp_holds"])
    assert b["min_clamp_force"] == pytest.approx(a["min_clamp_force"], rel=1e-6)
    assert b["epsilon"] == pytest.approx(a["epsilon"], rel=1e-6)
    assert b["position_error"] * 25.4 == pytest.approx(a["position_error"], rel=1e-6)
    assert b["p"] == pytest.approx(a["p"], rel=1e-6, abs=1e-9)


def _built_on_the_small_parts_plate(out, summary) -> None:
    """The angle block (33 x 25 x 36 mm) is too small for two side stops on one face on a 50 mm grid:
    by default it is built on the shipped small-parts plate (a 25 mm grid), the verdict says so,
    its files obey that catalogue, and the elements' tips are the contacts mapped by setup.transform."""
    from shop_files import assert_obeys_catalog, element_tips

    from fixturekit.hardware.catalog import load_catalog

    hardware = summary["hardware"]
    assert hardware["catalogs_tried"] == ["default_catalog.toml", "small_catalog.toml"]
    assert hardware["catalog"] == "small_catalog.toml" and hardware["buildable"] >= 1
    assert "Built from small_catalog.toml (default_catalog.toml built none" in summary["verdict"]
    small = load_catalog("small")
    fx, bom = pd.read_csv(out / "fixture.csv"), pd.read_csv(out / "bom.csv")
    assert_obeys_catalog(fx, small, 0.01 + 1e-3, bom)
    layouts, contacts = pd.read_csv(out / "layouts.csv"), pd.read_csv(out / "contacts.csv")
    first = layouts[layouts["rank"] == 1].iloc[0]
    assert bool(first["buildable"])
    mine = contacts[contacts["layout_id"] == first["layout_id"]].sort_values("contact")
    T = np.array(summary["setup"]["transform"])
    np.testing.assert_allclose(element_tips(fx), mine[["x", "y", "z"]].to_numpy() @ T[:3, :3].T + T[:3, 3], atol=0.02)


@pytest.mark.slow
def test_a_default_study_of_a_real_part_is_a_fixture_checked_from_its_files(tmp_path, realparts_dir):
    """angle_block.STL (inches), a default study: rank 1 locates (rank 6), has a clamp, is force
    closure by qhull, holds every listed load case with its reported preloads, and its total is
    the least an independent LP finds; it is built on the small-parts plate. The same part moved and
    given in millimetres, and another seed, give the same least total of the searched fixtures
    within 5% (rank 1 is the best buildable one, whose total depends on the grid as well; a 4x
    budget is benchmarks/bench_fixture.py's)."""
    part = realparts_dir / "angle_block.STL"
    config = StudyConfig(units="in")
    result = run_study(part, config)
    out = tmp_path / "default"
    write_report(result, out)
    total, summary = _check_from_files(out, config.mu, config.cone_sides)
    assert summary["verdict"].startswith("Locates the part (3-2-1 on faces ")
    assert " N in total" in summary["verdict"] and summary["setup"]["pose"]
    _built_on_the_small_parts_plate(out, summary)
    # the same part moved and in millimetres
    mesh = trimesh.load(part, force="mesh")
    mesh.apply_scale(25.4)
    mesh.apply_translation([400.0, -250.0, 75.0])
    moved = tmp_path / "moved_mm.stl"
    mesh.export(moved)
    def searched_best(res) -> float:
        t = res.layouts
        fit = t["rank"].notna() & (t["locating_rank"] == 6) & t["clamp_holds"].fillna(False).astype(bool)
        return float(t.loc[fit & (t["origin"] != "snapped"), "min_clamp_force"].min())

    assert total == pytest.approx(float(result.best["min_clamp_force"]), rel=1e-6)     # the files' rank 1
    totals = [searched_best(result)]
    # the search, not the grid, in the pose the default study chose (moving the part does not turn it)
    searched = {"hardware.build_top": 0, "setup.up": ",".join(str(u) for u in summary["setup"]["up"])}
    for path, cfg in ((moved, StudyConfig(units="mm")), (part, StudyConfig(units="in", seed=1))):
        other = run_study(path, cfg.replace(**searched))
        assert other.best is not None and other.best["locating_rank"] == 6
        totals.append(searched_best(other))
    assert max(totals) <= 1.05 * min(totals), totals


@pytest.mark.slow
def test_a_default_study_of_a_step_part_is_a_fixture_checked_from_its_files(tmp_path):
    """A STEP part (a block drawn in inches, its B-rep faces as datums): rank 1 re-checked from the
    files as above. The default 3-2-1 study with one set-up pose, no clamp-refinement rounds and no
    hardware build (configs.FIXTURE_QUICK): the full default is the real part's test above."""
    from conftest import ROOT

    config = FIXTURE_QUICK
    result = run_study(ROOT / "tests" / "data" / "cad" / "block_inch.step", config)
    out = tmp_path / "step"
    write_report(result, out)
    _, summary = _check_from_files(out, config.mu, config.cone_sides)
    assert summary["verdict"].startswith("Locates the part (3-2-1 on faces ")
    assert summary["file_units"] == "in" and summary["units"] == "mm"
