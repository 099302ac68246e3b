"""Fixture schemes, roles and the analysis columns through run_study, check and the command line."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import trimesh
from configs import FIXTURE_QUICK, FIXTURE_QUICK_SETS

from fixturekit import run_study
from fixturekit.cli import EXIT_BAD_INPUT, EXIT_OK, main
from fixturekit.config import StudyConfig
from fixturekit.errors import ConfigError
from fixturekit.io.part import part_from_mesh
from fixturekit.study.check import check_layouts_given
from fixturekit.tables import CONTACT_EXTRAS, FIXTURE_COLUMNS

#: a milling load on the top face and a side cut, N
LOADS = [{"name": "face milling", "force": [300.0, 150.0, -400.0], "point": [50.0, 30.0, 40.0]},
         {"name": "side cut", "force": [-250.0, 0.0, 0.0], "point": [100.0, 30.0, 30.0]}]


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    path = tmp_path_factory.mktemp("box") / "box.stl"
    trimesh.creation.box(extents=(100, 60, 40)).apply_translation((50, 30, 20)).export(path)
    return path


def _config(**changes) -> StudyConfig:
    # schemes, roles and the analysis columns are the point: one set-up pose, no clamp-force
    # refinement rounds and no hardware build (configs.FIXTURE_QUICK) keep each study short
    data = FIXTURE_QUICK.replace(**{"search.max_seconds": 5.0, **changes}).to_dict()
    return StudyConfig.from_dict({**data, "loads": LOADS})


@pytest.fixture(scope="module")
def study_321(box):
    return run_study(box, _config(**{"fixture.scheme": "3-2-1"}))


def test_a_scheme_study_states_the_schemes_own_stop(study_321):
    from fixturekit.report.html import render_report

    search = study_321.summary["search"]
    scheme = search["scheme"]
    assert search["stop"] == "scheme" and scheme["layouts"] > 0 and study_321.summary["counts"]["ranked"] > 0
    assert search["stop_reason"].startswith(f"built {scheme['layouts']} 3-2-1 layouts over "
                                            f"{scheme['datum_triples']} datum triple")
    html = render_report(study_321)
    assert "too few usable candidates" not in html and "stopped: <strong>none" not in html
    assert f"Scheme 3-2-1: built {scheme['layouts']} 3-2-1 layouts" in html


def _face_normal(result, face: int) -> np.ndarray:
    return np.asarray(result.faces.normal[face], dtype=float)


def test_a_321_study_of_a_box_ranks_first_six_deterministic_locators_on_three_faces(study_321):
    r = study_321
    best = r.best
    assert best is not None and best["origin"] in ("scheme", "refined", "snapped")
    c = r.layout_contacts(int(best["layout_id"]))
    loc = c[c["role"] == "locator"]
    clamps = c[c["role"] == "clamp"]
    assert len(loc) == 6 and len(clamps) == 3
    # 3 on one face, 2 on another, 1 on a third, all planar
    counts = sorted(loc["face_id"].value_counts().tolist(), reverse=True)
    assert counts == [3, 2, 1]
    assert set(loc["face_id"][:3]) == {loc["face_id"].iloc[0]}
    assert loc["face_id"].iloc[3] == loc["face_id"].iloc[4] != loc["face_id"].iloc[0]
    datums = [int(loc["face_id"].iloc[i]) for i in (0, 3, 5)]
    normals = np.stack([_face_normal(r, f) for f in datums])
    assert abs(np.linalg.det(normals)) > 0.5            # mutually non-parallel (a box: orthogonal)
    assert best["deterministic"] and best["locating_rank"] == 6
    # each clamp opposes one datum face: its inward normal is minus that face's inward normal
    for k, f in enumerate(datums):
        np.testing.assert_allclose(clamps[["nx", "ny", "nz"]].to_numpy()[k], _face_normal(r, f), atol=1e-9)
    # every analysed layout of the scheme is deterministic and holds the loads
    analysed = r.ranked.head(r.config.fixture.analysis_top)
    assert analysed["deterministic"].all() and analysed["clamp_holds"].all()
    assert (analysed["placement_tolerance"] > 0).all()


def test_analysis_columns_are_documented_and_filled(study_321):
    r = study_321
    cols = list(r.layouts.columns)
    start = cols.index(next(iter(FIXTURE_COLUMNS)))
    assert cols[start:start + len(FIXTURE_COLUMNS)] == list(FIXTURE_COLUMNS)
    assert list(r.contacts.columns[-len(CONTACT_EXTRAS):]) == list(CONTACT_EXTRAS)
    best = r.best
    assert np.isfinite(best["d_optimality"]) and best["position_error"] > 0
    assert best["min_clamp_force"] >= 0 and np.isnan(best["load_capacity"])          # no rating
    # the clamp preloads in contacts.csv add up to the layout's min_clamp_force
    c = r.layout_contacts(int(best["layout_id"]))
    assert c.loc[c["role"] == "clamp", "clamp_force"].sum() == pytest.approx(best["min_clamp_force"], rel=1e-9)
    assert c.loc[c["role"] == "locator", "clamp_force"].isna().all()
    info = r.summary["fixture"]
    # the part's weight (steel by default) is a case of its own, and acts in the others
    assert info["load_cases"] == ["gravity", "face milling", "side cut"]
    assert info["layout"]["layout_id"] == best["layout_id"]


def test_named_datum_faces_are_used(box):
    r = run_study(box, _config(**{"fixture.scheme": "3-2-1", "fixture.primary": "-z", "fixture.secondary": "-y",
                                  "fixture.tertiary": "-x", "fixture.clamps": 1}))
    c = r.layout_contacts(int(r.best["layout_id"]))
    loc = c[c["role"] == "locator"]
    np.testing.assert_allclose(loc[["nx", "ny", "nz"]].to_numpy(),
                               [[0, 0, 1]] * 3 + [[0, 1, 0]] * 2 + [[1, 0, 0]], atol=1e-9)
    assert (c["role"] == "clamp").sum() == 1


def test_n21_puts_more_locators_on_the_primary_face(box):
    r = run_study(box, _config(**{"fixture.scheme": "N-2-1", "fixture.locators": 8, "fixture.clamps": 1}))
    c = r.layout_contacts(int(r.best["layout_id"]))
    loc = c[c["role"] == "locator"]
    assert sorted(loc["face_id"].value_counts().tolist(), reverse=True) == [5, 2, 1]
    assert r.best["deterministic"] and "over-constrained" in r.best["locating_warning"]


def test_free_scheme_roles_are_locators_and_clamps(box):
    r = run_study(box, _config(**{"search.max_layouts": 300, "fixture.scheme": "free"}))
    assert set(r.contacts["role"]) <= {"locator", "clamp"}
    per_layout = r.contacts.groupby("layout_id")["role"].apply(lambda s: int((s == "clamp").sum()))
    assert (per_layout == 1).all()


def test_rank_by_clamp_force_ranks_the_least_clamp_force_first(box):
    r = run_study(box, _config(**{"fixture.scheme": "3-2-1", "ranking.rank_by": "clamp_force"}))
    analysed = r.ranked.head(r.config.fixture.analysis_top)
    holding = analysed[analysed["clamp_holds"].fillna(False).astype(bool)]
    forces = holding["min_clamp_force"].to_numpy()
    # ascending, up to the 6 significant digits within which forces tie (LP noise)
    assert len(forces) > 1 and np.all(np.diff(forces) >= -1e-6 * forces.max())
    assert list(analysed["rank"]) == list(range(1, len(analysed) + 1))


def test_check_takes_the_users_roles(box):
    p = np.array([[10, 10, 0], [90, 10, 0], [50, 50, 0], [20, 0, 20], [80, 0, 20], [0, 30, 20], [50, 30, 40]], float)
    n = np.array([[0, 0, 1]] * 3 + [[0, 1, 0]] * 2 + [[1, 0, 0], [0, 0, -1]], float)
    df = pd.DataFrame({"layout_id": 7, "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                       "nx": n[:, 0], "ny": n[:, 1], "nz": n[:, 2], "role": ["locator"] * 6 + ["clamp"]})
    config = StudyConfig.from_dict({**StudyConfig(mu=0.0).to_dict(),
                                    "loads": [{"name": "pull", "force": [10.0, 0, 0], "point": [50, 30, 20]}]})
    r = check_layouts_given(box, df, config)
    row = r.layouts.iloc[0]
    assert row["layout_id"] == 7 and row["deterministic"] and row["locating_rank"] == 6
    # frictionless: pulling the part off the left locator (+x) is opposed by no clamp
    assert not row["clamp_holds"] and np.isnan(row["min_clamp_force"])
    assert list(r.contacts["role"]) == ["locator"] * 6 + ["clamp"]
    bad = df.assign(role=["locator"] * 6 + ["support"])
    with pytest.raises(ConfigError, match="role"):
        check_layouts_given(box, bad, config)


@pytest.mark.parametrize("toml, message", [
    ('[fixture]\nscheme = "4-3-2"\n', "fixture.scheme"),
    ('[fixture]\nclamps = -1\n', "fixture.clamps"),
    ('[fixture]\nprimary = "up"\n', "fixture.primary"),
    ('[[loads]]\nname = "cut"\nforce = [1, 2]\n', "force"),
    ('[[loads]]\nforce = [1, 2, 3]\n', "needs a name"),
    ('[[loads]]\nname = "cut"\nforce = [1, 2, 3]\ntorque = [0, 0, 1]\n', "loads[0].torque"),
])
def test_bad_fixture_or_loads_configuration_exits_2_with_one_line(box, tmp_path, capsys, toml, message):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    assert main(["study", str(box), "--out", str(tmp_path / "out"), "--config", str(cfg)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]


def test_command_line_scheme_flags_and_report_sections(box, tmp_path):
    cfg = tmp_path / "study.toml"
    cfg.write_text('[fixture]\nclamp_rating = 2000.0\ndensity = 2700.0\n\n[search]\nmax_seconds = 5.0\n\n'
                   '[[loads]]\nname = "face milling"\nforce = [300.0, 150.0, -400.0]\npoint = [50.0, 30.0, 40.0]\n')
    out = tmp_path / "out"
    assert main(["study", str(box), "--out", str(out), "--config", str(cfg), "--scheme", "3-2-1",
                 "--clamps", "2", "-q", *FIXTURE_QUICK_SETS]) == EXIT_OK
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["fixture"]["scheme"] == "3-2-1" and summary["config"]["fixture"]["clamps"] == 2
    assert summary["fixture"]["load_cases"] == ["gravity", "face milling"]
    layouts = pd.read_csv(out / "layouts.csv")
    assert {"locating_rank", "deterministic", "d_optimality", "position_error", "min_clamp_force",
            "load_capacity", "placement_tolerance"} <= set(layouts.columns)
    assert layouts["load_capacity"].iloc[0] > 1
    html = (out / "report.html").read_text()
    assert 'id="locating"' in html and 'id="clamping"' in html and "face milling" in html
    assert "deterministic" in html


def test_check_recomputes_the_analysis_of_a_321_layout_from_its_contacts(box, study_321):
    best = study_321.best
    given = study_321.layout_contacts(int(best["layout_id"]))[["layout_id", "contact", "x", "y", "z",
                                                                "nx", "ny", "nz", "role"]]
    r = check_layouts_given(box, given, study_321.config)
    row = r.layouts.iloc[0]
    assert row["n_contacts"] == 9 and list(r.contacts["role"]) == list(given["role"])
    for col in ("p", "locating_rank", "d_optimality", "position_error", "min_clamp_force", "placement_tolerance"):
        assert row[col] == pytest.approx(best[col], rel=1e-6, abs=1e-6), col


def test_the_readme_worked_example_configuration_is_valid():
    import re
    import tomllib
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```toml\n# block.toml\n(.*?)```", text, re.S).group(1)
    config = StudyConfig.from_dict(tomllib.loads(block))
    assert config.fixture.scheme == "3-2-1" and [c.name for c in config.loads] == ["face milling", "side milling"]
    assert config.rank_key() == "fixture" and config.setup.up == "+z" and config.fixture.clamp_rating == 2500.0


def test_a_scheme_the_part_cannot_take_is_reported_not_raised():
    # a hexagonal bar: in each pose its only side faces square to the plate are two parallel ones,
    # so no three datums 30 degrees from parallel, and it has no round side for a V
    prism = trimesh.creation.cylinder(radius=20.0, height=80.0, sections=6)
    prism.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    r = run_study(part_from_mesh(prism, name="hexagon.stl"), StudyConfig().replace(**{"fixture.scheme": "3-2-1"}))
    assert r.best is None and len(r.layouts) == 0
    assert r.summary["note"].startswith("no 3-2-1 layout") and "planar" in r.summary["note"]


def test_no_scheme_clamp_pushes_up_from_under_the_part(parts_dir):
    """The ingot (a frustum) set on its wide face: every clamp of every scheme layout presses from
    above or the side; none stands under the part between the rests pushing up (no catalogue
    clamp can, and the plate is there)."""
    r = run_study(parts_dir / "ingot.stl", _config(**{"fixture.scheme": "3-2-1"}))
    up = np.asarray(r.summary["setup"]["up"])
    clamps = r.contacts[r.contacts["role"] == "clamp"]
    assert len(clamps) and r.best is not None
    cos_primary = np.cos(np.radians(r.config.setup.primary_angle_deg))
    assert (clamps[["nx", "ny", "nz"]].to_numpy() @ up < cos_primary).all()


def test_a_rank_1_beyond_the_error_limit_is_said_to_locate_poorly():
    """The rear case's rank 1 moves the part 31.3 mm for +/-0.136 mm locators (230 tolerances, over
    fixture.error_limit's 50): the first line says so, where 0.466 mm (4.5 tolerances) reads as usual."""
    from fixturekit.study.tabulate import verdict

    config = StudyConfig().replace(**{"fixture.tolerance": 0.136})
    contacts = pd.DataFrame({"layout_id": [7] * 4, "contact": range(4), "face_id": [0, 0, 2, 5],
                             "role": ["locator", "locator", "locator", "clamp"]})

    def first_line(error):
        table = pd.DataFrame({"layout_id": [7], "rank": [1.0], "locating_rank": [6], "clamp_holds": [True],
                              "min_clamp_force": [476.0], "position_error": [error], "p": [0.479]})
        return verdict(table, contacts, {"units": "mm", "loads": [{}] * 13}, config)

    poor = first_line(31.3)
    assert poor.startswith("Locates the part poorly (3-2-1 on faces 0, 2); ")
    assert "position error 31.3 mm for +/-0.136 mm locators, 230 times their tolerance (over fixture.error_limit, 50)" \
        in poor
    good = first_line(0.466)
    assert good.startswith("Locates the part (3-2-1 on faces 0, 2); ") and "poorly" not in good
    assert "position error 0.466 mm for +/-0.136 mm locators; " in good and "times" not in good
