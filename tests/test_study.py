"""The study pipeline on real parts, with every top layout re-verified independently.

The re-checks share no code with fixturekit: trimesh's nearest-point and containment queries for
the contacts and normals, qhull's facets of the wrench hull for closure and p (tests/independent.py),
and trimesh ray casts for the fixel axes.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from configs import FIXTURE_QUICK, GRASP
from conftest import REALPARTS
from independent import axis_clear, qhull_closure

from fixturekit import PartError, StudyConfig, load_part, run_study
from fixturekit.status import OK, STATUSES

#: real parts and the units they were drawn in (tests/data/realparts/units.csv; README.md there gives the sizes)
with open(REALPARTS / "units.csv", newline="") as _f:
    REAL = {row["file"]: row["units"] for row in csv.DictReader(_f)}
EXAMPLES = ["block_pocket_holes.stl", "flange.stl", "ingot.stl", "jar.stl", "l_bracket.stl",
            "stepped_shaft.stl"]
TOP = 5
#: what the tests below do not look at, made cheaper: the refinement of the 2 best layouts (not 8)
#: and the fixture analysis of the 2 * TOP best (not 50); both still run
CHEAP = {"refine_top": 2, "analysis_top": 2 * TOP}


def _config(units: str) -> StudyConfig:
    # a smaller budget than the default keeps the suite fast; the pipeline is the same (CHEAP: the
    # fixture analysis still covers every layout re-verified below)
    return GRASP.replace(units=units).replace(max_layouts=5000, **CHEAP)


def _reverify(result) -> None:
    mesh = result.part.mesh
    cfg = result.config
    diag = result.part.diagonal
    layouts = result.layouts

    # the table is ranked: OK rows and only they have ranks 1..N, in order of p (p at or below
    # ranking.p_tie ties, and tied layouts go by their epsilon, larger first)
    ranked = layouts[layouts["rank"].notna()]
    assert (ranked["status"] == OK).all() and (layouts.loc[layouts["rank"].isna(), "status"] != OK).all()
    assert ranked["rank"].tolist() == list(range(1, len(ranked) + 1))
    tie = cfg.ranking.p_tie
    assert np.all(np.diff(np.maximum(ranked["p"].to_numpy(), tie)) >= 0)
    tied = ranked[ranked["p"] <= tie]
    eps = tied["epsilon"].dropna().to_numpy()
    assert np.all(np.diff(eps) <= 0) and tied["epsilon"].notna().is_monotonic_decreasing
    assert set(layouts["status"]) <= set(STATUSES)
    assert (layouts.loc[layouts["status"] != OK, "reason"].str.len() > 0).all()
    assert len(ranked) > 0, f"{result.part.name}: no accessible force-closure layout"
    counts = result.summary["counts"]
    assert counts["ranked"] == len(ranked) and counts["layouts_evaluated"] == len(layouts)
    assert sum(result.summary["statuses"].values()) == len(layouts)

    for _, row in ranked.head(TOP).iterrows():
        contacts = result.layout_contacts(int(row["layout_id"]))
        pts = contacts[["x", "y", "z"]].to_numpy()
        nrm = contacts[["nx", "ny", "nz"]].to_numpy()
        assert len(pts) == cfg.contacts and row["force_closure"] and row["category"] == "d"
        # on the surface
        _, dist, _ = mesh.nearest.on_surface(pts)
        assert np.all(dist <= 1e-6 * diag), dist
        # normals point into the material: a small step in is inside, a step out is outside
        step = 2e-3 * diag
        assert np.all(mesh.contains(pts + step * nrm)), "inward normal leaves the material"
        assert not np.any(mesh.contains(pts - step * nrm)), "outward step stays in the material"
        # closure verdict and p from the hull's facets
        closed, p = qhull_closure(pts, nrm, cfg.mu, cfg.cone_sides)
        # p below the LP's certified accuracy (about closure.certificate_tol) is reported as 0
        assert closed and p == pytest.approx(row["p"], rel=1e-6, abs=1e-7)
        # the fixels' approach axes are clear of the part over their length and stroke
        reach = cfg.fixel.length + cfg.fixel.stroke
        for q, n in zip(pts, nrm, strict=True):
            assert axis_clear(mesh, q, -n, reach, offset=cfg.access.contact_allowance)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(REAL))
def test_study_on_real_parts(realparts_dir, name):
    result = run_study(realparts_dir / name, _config(REAL[name]))
    _reverify(result)


@pytest.mark.parametrize("name", EXAMPLES)
def test_study_on_example_parts(parts_dir, name):
    result = run_study(parts_dir / name, _config("mm"))
    _reverify(result)


def test_open_surface_is_refused(realparts_dir):
    with pytest.raises(PartError, match=r"soup\.stl: not a closed solid"):
        run_study(realparts_dir / "soup.stl", _config("in"))


def test_units_do_not_change_the_verdicts(tmp_path, parts_dir):
    """The same part in mm and in metres: same layouts, same categories, same p."""
    mesh = load_part(parts_dir / "l_bracket.stl").mesh.copy()
    mesh.apply_scale(1e-3)
    path = tmp_path / "l_bracket_m.stl"
    mesh.export(path)
    config = GRASP.replace(max_layouts=1500, **CHEAP)
    mm = run_study(parts_dir / "l_bracket.stl", config)
    m = run_study(path, config.replace(units="m"))
    # the same layouts were searched (rows equal in p up to rounding may swap places)
    a = mm.layouts[mm.layouts["origin"] == "search"].sort_values("candidates").reset_index(drop=True)
    b = m.layouts[m.layouts["origin"] == "search"].sort_values("candidates").reset_index(drop=True)
    assert a["candidates"].tolist() == b["candidates"].tolist()
    assert a["category"].tolist() == b["category"].tolist()
    assert a["status"].tolist() == b["status"].tolist()
    # STL stores float32 coordinates, so the metre copy differs from the mm part in the 7th digit
    np.testing.assert_allclose(a["p"], b["p"], rtol=2e-6, atol=1e-12)
    np.testing.assert_allclose(a["min_clearance"] * 1e-3, b["min_clearance"], rtol=2e-5)


def test_study_is_deterministic_for_a_seed(parts_dir):
    config = GRASP.replace(max_layouts=1500, seed=7, **CHEAP)
    a = run_study(parts_dir / "flange.stl", config)
    b = run_study(parts_dir / "flange.stl", config)
    assert a.layouts.drop(columns=[]).equals(b.layouts)


def test_keep_free_face_gets_no_contacts(parts_dir):
    config = GRASP.replace(max_layouts=1500, keep_free=("+z",), **CHEAP)
    result = run_study(parts_dir / "block_pocket_holes.stl", config)
    kept = result.faces_table.loc[result.faces_table["kept_free"], "face_id"]
    assert len(kept) >= 1
    assert not result.contacts["face_id"].isin(kept).any()
    assert (result.faces_table.loc[result.faces_table["kept_free"], "candidates"] == 0).all()


def test_p_max_constraint_and_ranking_criteria(parts_dir):
    base = GRASP.replace(max_layouts=1500, **CHEAP)
    free = run_study(parts_dir / "ingot.stl", base)
    p_ok = free.ranked["p"].to_numpy()
    limit = float(np.median(p_ok))
    capped = run_study(parts_dir / "ingot.stl", base.replace(p_max=limit))
    assert (capped.ranked["p"] <= limit).all()
    assert len(capped.ranked) == int((p_ok <= limit).sum())
    assert (capped.layouts["status"] == "ABOVE_P_MAX").sum() == int((p_ok > limit).sum())
    by_clearance = run_study(parts_dir / "ingot.stl", base.replace(rank_by="clearance"))
    c = by_clearance.ranked["min_clearance"].to_numpy()
    assert np.all(np.diff(c) <= 0)


def test_fewest_fixels_criterion_searches_several_sizes(parts_dir):
    config = GRASP.replace(max_layouts=3000, min_contacts=3, rank_by="fixels", **CHEAP)
    result = run_study(parts_dir / "ingot.stl", config)
    assert set(result.layouts["n_contacts"]) == {3, 4}
    ranked = result.ranked
    assert np.all(np.diff(ranked["n_contacts"].to_numpy()) >= 0)
    # within one size, ties on fixel count are broken by p
    for _, group in ranked.groupby("n_contacts"):
        assert np.all(np.diff(group["p"].to_numpy()) >= 0)
    # every layout's contacts are listed, and only those
    sizes = result.contacts.groupby("layout_id").size()
    assert (sizes.loc[result.layouts["layout_id"]].to_numpy() == result.layouts["n_contacts"].to_numpy()).all()
    assert result.summary["search"]["sizes"] == [3, 4]


def test_a_study_with_no_possible_layout_says_why(tmp_path):
    import trimesh

    from fixturekit.report import write_report

    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(40, 30, 20)).export(path)
    config = GRASP.replace(contacts=8, max_per_face=1)
    result = run_study(path, config)
    assert len(result.layouts) == 0 and result.best is None
    note = result.summary["note"]
    assert "6 usable candidates for 8 contacts" in note
    assert result.summary["search"]["strategy"] == "none"
    html = (write_report(result, tmp_path / "out")["report"]).read_text()
    assert "No accessible force-closure layout found" in html and "6 usable candidates for 8 contacts" in html


def test_part_units_must_match_the_configuration(parts_dir):
    from fixturekit import ConfigError

    part = load_part(parts_dir / "ingot.stl", units="in")
    with pytest.raises(ConfigError, match="the part is in in but the configuration says units = 'mm'"):
        run_study(part, GRASP)


def test_progress_follows_the_one_protocol(parts_dir):
    """``progress(done, total, info)`` with ``info["stage"]``, as batches and sweeps report it."""
    calls = []
    config = GRASP.replace(min_contacts=3, max_layouts=400, **CHEAP)
    run_study(parts_dir / "l_bracket.stl", config, progress=lambda d, t, info: calls.append((d, t, dict(info))))
    assert calls
    assert {info["stage"] for _, _, info in calls} == {"search (3 fixels)", "search (4 fixels)"}
    assert all(0 <= d <= t for d, t, _ in calls)


# -- why nothing: the stage that emptied the pipeline, and settings computed from the part -------------


def test_why_nothing_names_the_stage_and_settings_that_get_past_it(tmp_path, capsys):
    """A 3.2 mm square bar 500 mm long: the relative tip radius (diagonal / 100 = 5 mm) leaves no
    face wide enough for a candidate. The note says so with the widest face's width, and the
    settings it names, applied as they are, give candidates and then ranked layouts."""
    import re

    import trimesh

    from fixturekit.cli import main
    from fixturekit.report.html import render_report

    path = tmp_path / "bar.stl"
    trimesh.creation.box(extents=(3.2, 3.2, 500.0)).export(path)
    config = FIXTURE_QUICK.replace(**{"search.max_layouts": 300})
    empty = run_study(path, config)
    note = empty.summary["note"]
    assert empty.summary["counts"]["candidates"] == 0 and empty.best is None
    tip, margin = empty.config.fixel.tip_radius, empty.config.candidates.inset_margin
    assert note.startswith(f"no candidates: faces under {2 * (tip + margin):.3g} mm wide get none with "
                           f"tip_radius {tip:.3g} mm and candidates.inset_margin {margin:.3g} mm")
    width = empty.summary["counts"]["usable_face_width"]
    assert 3.0 < width <= 3.2 + 1e-9 and "the widest usable face is 3.2 mm across" in note
    sets = dict(re.findall(r"--set (\S+)=(\S+)", note))
    assert float(sets["fixel.tip_radius"]) + float(sets.get("candidates.inset_margin", 0)) < width / 2
    fixed = run_study(path, config.replace(**{k: float(v) for k, v in sets.items()}))
    assert fixed.summary["counts"]["candidates"] > 0 and fixed.summary["counts"]["ranked"] > 0
    assert fixed.summary["note"] is None
    # the banner and the terminal line say it too
    assert f"Why: {note}." in render_report(empty).replace("&gt;", ">")
    assert main(["study", str(path), "--out", str(tmp_path / "out"), "--set", "search.max_layouts=300"]) == 0
    # (a scheme study's line is its verdict, "No fixture found: <why>"; the free search's says the same)
    line = [x for x in capsys.readouterr().err.splitlines() if x.startswith("bar.stl: ")]
    assert len(line) == 1 and "no candidates: faces under" in line[0] and "try --set fixel.tip_radius=" in line[0]
