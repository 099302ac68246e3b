"""`fixturekit check` on the paper's Example 1 layouts, each placed on a part made to match it.

For a layout of contacts r_i with inward normals n_i, the matching part is the convex solid
{x : n_i . (x - r_i) >= 0 for every i} clipped by a bounding box: each contact lies on its own
planar face, strictly inside it, and the face's inward normal is n_i. The part is built with
qhull's half-space intersection (scipy), independently of fixturekit's geometry code.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh
from configs import FIXTURE_QUICK
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection

from fixturekit import ray_shooting_test
from fixturekit.cli import EXIT_BAD_INPUT, EXIT_OK, main
from fixturekit.report import REPORT_FILES, read_contacts, read_layouts
from fixturekit.status import BAD_CONTACT, DESCRIPTIONS, NOT_CLOSED, OK, STATUSES

S3 = math.sqrt(3.0)
MU = 0.3
SIDES = 100

#: Example 1(d): force-closure, p = 0.1649
R_D = np.array([[0, -30, 10 * S3], [0, 30, 10 * S3], [15 * S3 / 2, 0, 15 * S3], [-15 * S3 / 2, 0, 15 * S3]])
N_D = np.array([[0, S3 / 2, 1 / 2], [0, -S3 / 2, 1 / 2], [-3 / 5, 0, -4 / 5], [3 / 5, 0, -4 / 5]])
#: Example 1(c): rank 6 but not force-closure, p = 1.9245
R_C = np.array([[0, -40, 15 * S3], [15, 0, 10 * S3], [0, 40, 15 * S3], [-15, 0, 10 * S3]])
N_C = np.array([[0, S3 / 2, 1 / 2], [-S3 / 2, 0, 1 / 2], [0, -S3 / 2, 1 / 2], [S3 / 2, 0, 1 / 2]])
#: bounding boxes (mm) that keep each solid finite without touching the contacts' faces near them
BOX_D = ((-60.0, -60.0, -20.0), (60.0, 60.0, 60.0))
BOX_C = ((-60.0, -60.0, -20.0), (60.0, 60.0, 40.0))


def matching_solid(points: np.ndarray, normals: np.ndarray, box) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The convex solid whose faces hold the contacts, and each contact's least margin.

    Returns the mesh and, per contact, its least distance to the planes of the OTHER faces
    (positive: the contact is strictly inside its own face).
    """
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
    # qhull's form A x + b <= 0; material on the inward side: -n.x + n.r <= 0
    A = np.vstack([-normals, np.eye(3), -np.eye(3)])
    b = np.concatenate([np.einsum("ij,ij->i", normals, points), -hi, lo])
    # an interior point: the centre of the largest ball inside (Chebyshev centre, an LP)
    norm = np.linalg.norm(A, axis=1)
    lp = linprog(c=[0, 0, 0, -1], A_ub=np.column_stack([A, norm]), b_ub=-b,
                 bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    assert lp.status == 0 and lp.x[3] > 0
    hull = HalfspaceIntersection(np.column_stack([A, b]), lp.x[:3])
    mesh = trimesh.convex.convex_hull(hull.intersections)
    signed = -(points @ A.T + b) / norm  # (m, planes): distance inside each plane
    own = np.arange(len(points))
    assert np.allclose(signed[own, own], 0.0, atol=1e-9)
    signed[own, own] = np.inf
    return mesh, signed.min(axis=1)


def write_contacts(path: Path, points: np.ndarray, normals: np.ndarray, layout_id: int = 1) -> Path:
    pd.DataFrame({
        "layout_id": layout_id, "contact": np.arange(len(points)),
        "x": points[:, 0], "y": points[:, 1], "z": points[:, 2],
        "nx": normals[:, 0], "ny": normals[:, 1], "nz": normals[:, 2],
    }).to_csv(path, index=False)
    return path


def call(capsys, *args) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def part_d(tmp_path_factory) -> Path:
    mesh, margin = matching_solid(R_D, N_D, BOX_D)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    # every contact strictly inside its own face, far from the face's edges
    assert np.all(margin > 10.0), margin
    path = tmp_path_factory.mktemp("ingot_d") / "ingot_d.stl"
    mesh.export(path)
    return path


@pytest.fixture(scope="module")
def part_c(tmp_path_factory) -> Path:
    mesh, margin = matching_solid(R_C, N_C, BOX_C)
    assert mesh.is_watertight and mesh.volume > 0 and np.all(margin > 10.0), margin
    path = tmp_path_factory.mktemp("ingot_c") / "ingot_c.stl"
    mesh.export(path)
    return path


def test_matching_part_holds_the_contacts_on_their_faces(part_d):
    mesh = trimesh.load(part_d, force="mesh")
    _closest, distance, tri = trimesh.proximity.closest_point(mesh, R_D)
    assert np.all(distance < 1e-5)  # STL stores float32 vertices
    # the face under each contact has the contact's inward normal as its outward normal, negated
    assert np.allclose(mesh.face_normals[tri], -N_D / np.linalg.norm(N_D, axis=1, keepdims=True), atol=1e-6)


def test_example_1d_through_check_matches_the_core(part_d, tmp_path):
    csv = write_contacts(tmp_path / "contacts.csv", R_D, N_D, layout_id=42)
    out = tmp_path / "report"
    proc = subprocess.run([sys.executable, "-m", "fixturekit", "check", str(part_d), "--contacts", str(csv),
                           "--cone-sides", str(SIDES), "--mu", str(MU), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == EXIT_OK, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    for name in REPORT_FILES.values():
        assert (out / name).is_file(), name

    core = ray_shooting_test(R_D, N_D, mu=MU, cone_sides=SIDES)
    assert core.category == "d" and round(core.p, 4) == 0.1649

    layouts = read_layouts(out / "layouts.csv")
    assert len(layouts) == 1
    row = layouts.iloc[0]
    assert int(row["layout_id"]) == 42  # the user's id is kept
    assert row["status"] == OK and row["category"] == "d" and bool(row["force_closure"])
    assert int(row["wrench_rank"]) == 6 and int(row["rank"]) == 1 and bool(row["accessible"])
    # layouts.csv holds 6 significant digits (fixturekit.tables.FLOAT_DIGITS)
    assert row["p"] == pytest.approx(core.p, rel=5e-6)
    assert round(float(row["p"]), 4) == 0.1649
    assert row["safety_factor"] == pytest.approx(1.0 / core.p, rel=5e-6)
    # the contacts are taken as given, not snapped
    contacts = read_contacts(out / "contacts.csv").sort_values("contact")
    assert np.allclose(contacts[["x", "y", "z"]].to_numpy(), R_D, rtol=5e-6, atol=1e-9)
    assert np.allclose(contacts[["nx", "ny", "nz"]].to_numpy(), N_D, rtol=5e-6, atol=1e-12)
    assert len(set(contacts["face_id"])) == 4  # four contacts on four different faces
    # the printed table says the same
    printed = re.search(r"^\s*42\s+OK\s+d\s+(\S+)", proc.stdout, flags=re.M)
    assert printed and round(float(printed.group(1)), 4) == 0.1649


def test_several_layouts_in_one_file_keep_their_ids(part_d, tmp_path, capsys):
    # layout 42 is Example 1(d); layout 7 slides contact 0 along its face (n1 is normal to x) and
    # lists the contacts in another order: each is scored as the core scores it
    moved = R_D.copy()
    moved[0, 0] += 4.0
    order = np.array([2, 0, 3, 1])
    csv = tmp_path / "two.csv"
    pd.concat([pd.read_csv(write_contacts(tmp_path / "a.csv", R_D, N_D, layout_id=42)),
               pd.read_csv(write_contacts(tmp_path / "b.csv", moved[order], N_D[order], layout_id=7))]
              ).to_csv(csv, index=False)
    out = tmp_path / "report"
    code, _, err = call(capsys, "check", part_d, "--contacts", csv, "--cone-sides", SIDES, "--mu", MU,
                        "--out", out)
    assert code == EXIT_OK, err
    layouts = read_layouts(out / "layouts.csv").set_index("layout_id")
    assert sorted(layouts.index) == [7, 42]
    for lid, (pts, nrm) in {42: (R_D, N_D), 7: (moved[order], N_D[order])}.items():
        core = ray_shooting_test(pts, nrm, mu=MU, cone_sides=SIDES)
        assert layouts.loc[lid, "category"] == core.category == "d"
        assert layouts.loc[lid, "p"] == pytest.approx(core.p, rel=5e-6)
    assert layouts.loc[7, "p"] != pytest.approx(layouts.loc[42, "p"], rel=1e-4)
    contacts = read_contacts(out / "contacts.csv")
    assert contacts.groupby("layout_id").size().to_dict() == {7: 4, 42: 4}


def test_example_1d_p_does_not_depend_on_units(part_d, tmp_path, capsys):
    # the same part and contacts in metres: p is a ratio of lengths in wrench space
    mesh = trimesh.load(part_d, force="mesh")
    mesh.apply_scale(1e-3)
    part_m = tmp_path / "ingot_d_m.stl"
    mesh.export(part_m)
    csv = write_contacts(tmp_path / "contacts_m.csv", R_D * 1e-3, N_D)
    out = tmp_path / "report"
    code, _, err = call(capsys, "check", part_m, "--contacts", csv, "--units", "m", "--cone-sides", SIDES,
                        "--mu", MU, "--out", out)
    assert code == EXIT_OK, err
    row = read_layouts(out / "layouts.csv").iloc[0]
    core = ray_shooting_test(R_D, N_D, mu=MU, cone_sides=SIDES)
    assert row["category"] == "d" and row["p"] == pytest.approx(core.p, rel=5e-6)


def test_example_1c_through_check_is_not_closed(part_c, tmp_path, capsys):
    csv = write_contacts(tmp_path / "contacts.csv", R_C, N_C)
    out = tmp_path / "report"
    code, _, err = call(capsys, "check", part_c, "--contacts", csv, "--cone-sides", SIDES, "--mu", MU,
                        "--out", out)
    assert code == EXIT_OK, err
    core = ray_shooting_test(R_C, N_C, mu=MU, cone_sides=SIDES)
    assert core.category == "c" and round(core.p, 4) == 1.9245
    row = read_layouts(out / "layouts.csv").iloc[0]
    assert row["status"] == NOT_CLOSED and not bool(row["force_closure"]) and pd.isna(row["rank"])
    assert len(str(row["reason"])) > 0
    assert row["category"] == "c" and row["p"] == pytest.approx(core.p, rel=5e-6)
    assert round(float(row["p"]), 4) == 1.9245


# -- errors ---------------------------------------------------------------------------------------


def _assert_one_line_error(code, out: str, err: str, *needles: str) -> None:
    assert code == EXIT_BAD_INPUT, err
    assert "Traceback" not in out + err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("fixturekit: error: "), err
    for needle in needles:
        assert needle in lines[0], lines[0]


def _bad_contact_file(tmp_path: Path) -> Path:
    """Five layouts, unsorted ids and interleaved rows: 42 and 9 are Example 1(d); 3 has a contact
    5 mm off the surface, 5 an outward normal, 8 a NaN and a zero-length normal."""
    off = R_D.copy()
    off[2] -= 5.0 * N_D[2]  # 5 mm out of the part, along the outward normal of its face
    outward = N_D.copy()
    outward[1] = -outward[1]
    nan, zero = R_D.copy(), N_D.copy()
    nan[0, 1] = np.nan
    zero[3] = 0.0
    frames = [pd.read_csv(write_contacts(tmp_path / f"{lid}.csv", pts, nrm, layout_id=lid))
              for lid, pts, nrm in ((42, R_D, N_D), (3, off, N_D), (5, R_D, outward), (8, nan, zero), (9, R_D, N_D))]
    both = pd.concat(frames, ignore_index=True)
    # rows of one layout need not be adjacent: interleave them
    both = both.iloc[np.argsort(np.tile(np.arange(4), 5), kind="stable")]
    path = tmp_path / "mixed.csv"
    both.to_csv(path, index=False)
    return path


def test_a_bad_contact_rejects_only_its_own_layout(part_d, tmp_path, capsys):
    out = tmp_path / "report"
    code, printed, err = call(capsys, "check", part_d, "--layouts", _bad_contact_file(tmp_path), "--mu", MU,
                              "--cone-sides", SIDES, "--out", out)
    assert code == EXIT_OK, err
    layouts = read_layouts(out / "layouts.csv").set_index("layout_id")
    assert sorted(layouts.index) == [3, 5, 8, 9, 42]
    core = ray_shooting_test(R_D, N_D, mu=MU, cone_sides=SIDES)
    for lid in (42, 9):  # the good layouts are scored as the core scores them
        assert layouts.loc[lid, "status"] == OK and layouts.loc[lid, "p"] == pytest.approx(core.p, rel=5e-6)
    expected = {3: ("contact 2", "off the part's surface"), 5: ("contact 1", "out of the material"),
                8: ("contact 0", "not a finite number")}
    for lid, needles in expected.items():
        assert layouts.loc[lid, "status"] == BAD_CONTACT and pd.isna(layouts.loc[lid, "rank"])
        assert all(n in layouts.loc[lid, "reason"] for n in needles), layouts.loc[lid, "reason"]
        assert re.search(rf"^\s*{lid}\s+BAD_CONTACT\s", printed, flags=re.M)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["layouts_bad_contact"] == 3 and summary["statuses"]["BAD_CONTACT"] == 3
    # layouts 42 and 9 are the same contacts: checked once
    assert summary["counts"]["candidates"] == 4
    contacts = read_contacts(out / "contacts.csv")
    assert contacts.groupby("layout_id").size().to_dict() == {3: 4, 5: 4, 8: 4, 9: 4, 42: 4}


def test_bad_contact_is_a_documented_status():
    assert BAD_CONTACT in STATUSES and DESCRIPTIONS[BAD_CONTACT]


# -- the command line of check: --layouts, the deprecated --contacts, the study's options -----------


def test_check_takes_layouts_and_contacts_is_a_deprecated_alias(part_d, tmp_path, capsys):
    csv = write_contacts(tmp_path / "layouts.csv", R_D, N_D, layout_id=42)
    code, out, err = call(capsys, "check", part_d, "--layouts", csv, "--mu", MU, "--cone-sides", SIDES, "-q")
    assert code == EXIT_OK, err
    assert re.search(r"^\s*42\s+OK\s+d\s", out, flags=re.M) and "deprecated" not in err
    code, out_old, err = call(capsys, "check", part_d, "--contacts", csv, "--mu", MU, "--cone-sides", SIDES, "-q")
    assert code == EXIT_OK, err
    assert out_old == out  # the old spelling still works, with the same result
    notes = [line for line in err.splitlines() if "deprecated" in line]
    assert len(notes) == 1 and "--layouts" in notes[0]


@pytest.mark.parametrize("args, needle", [
    ([], "--layouts"),
    (["--layouts", "nowhere.csv"], "nowhere.csv"),
    (["--layouts", "a.csv", "--contacts", "b.csv"], "--layouts"),
    (["--layouts", "a.csv", "--set", "friction=1"], "friction"),
    (["--layouts", "a.csv", "--set", "mu"], "--set"),
])
def test_check_bad_layouts_options_are_one_line(part_d, tmp_path, capsys, args, needle):
    code, out, err = call(capsys, "check", part_d, *args)
    assert code == EXIT_BAD_INPUT and "Traceback" not in out + err
    assert len(err.splitlines()) == 1 and needle in err


def test_check_takes_the_study_options(part_d, tmp_path, capsys):
    csv = write_contacts(tmp_path / "layouts.csv", R_D, N_D, layout_id=42)
    toml = tmp_path / "check.toml"
    toml.write_text("mu = 0.1\n[fixel]\nkind = \"rest\"\n")
    out = tmp_path / "report"
    code, _, err = call(capsys, "check", part_d, "--layouts", csv, "--out", out, "--config", toml,
                        "--mu", MU, "--cone-sides", SIDES, "--keep-free", "+z", "--baseplate", "--seed", 7,
                        "--solver", "HIGHS", "--rank-by", "clearance", "--set", "search.max_layouts=77", "-q")
    assert code == EXIT_OK, err
    config = json.loads((out / "summary.json").read_text())["config"]
    assert config["mu"] == MU and config["fixel"]["kind"] == "rest"  # the flag over the file
    assert config["candidates"]["keep_free"] == ["+z"] and config["access"]["baseplate"] is True
    assert config["seed"] == 7 and config["closure"]["lp_solver"] == "HIGHS"
    assert config["ranking"]["rank_by"] == "clearance" and config["search"]["max_layouts"] == 77
    code, _, err = call(capsys, "check", part_d, "--layouts", csv, "--out", out, "--config", toml,
                        "--baseplate", "--no-baseplate", "-q")
    assert code == EXIT_OK, err
    assert json.loads((out / "summary.json").read_text())["config"]["access"]["baseplate"] is False


def test_layouts_below_the_certified_accuracy_rank_first_as_bounds(tmp_path):
    """On a 40 mm cube centred on the origin, two mirror-symmetric layouts balance exactly
    (every contact's mirror image pushes back: w_c = 0, p = 0 in exact arithmetic); the study
    reports p as the bound, ranks both before an ordinary layout, and ties by layout id."""
    from fixturekit.config import StudyConfig
    from fixturekit.study.check import check_layouts_given

    path = tmp_path / "cube.stl"
    trimesh.creation.box((40.0, 40.0, 40.0)).export(path)
    centres = [(20, 0, 0), (-20, 0, 0), (0, 20, 0), (0, -20, 0), (0, 0, 20), (0, 0, -20)]
    mirrored = [(20, 5, 0), (-20, 5, 0), (0, 20, 5), (0, -20, 5), (5, 0, 20), (5, 0, -20)]
    ordinary = [(20, 5, 0), (-20, 5, 0), (0, 20, 5), (0, -20, 5), (8, 3, 20), (5, 0, -20)]
    rows = []
    for lid, layout in ((30, ordinary), (10, centres), (20, mirrored)):
        for x, y, z in layout:
            n = -np.array([x, y, z], float) * (np.abs([x, y, z]) == 20) / 20
            rows.append({"layout_id": lid, "x": x, "y": y, "z": z, "nx": n[0], "ny": n[1], "nz": n[2]})
    config = StudyConfig().replace(mu=0.3)
    result = check_layouts_given(path, pd.DataFrame(rows), config)
    t = result.layouts.set_index("layout_id")
    tol = config.closure.certificate_tol
    assert t.loc[[10, 20], "p_is_bound"].tolist() == [True, True]
    assert t.loc[[10, 20], "p"].tolist() == [tol, tol]
    assert t.loc[[10, 20], "safety_factor"].tolist() == [1 / tol, 1 / tol]
    assert all(f"p <= {tol:.3g}" in r for r in t.loc[[10, 20], "reason"])
    assert not t.loc[30, "p_is_bound"] and tol < t.loc[30, "p"] < 1
    assert t.loc[[10, 20, 30], "rank"].tolist() == [1, 2, 3]
    assert result.summary["best"]["p_is_bound"] is True
    assert result.summary["best"]["layout_id"] == 10


# -- a study's own contacts.csv ---------------------------------------------------------------------


def test_check_of_a_studys_own_contacts_reproduces_its_verdicts(parts_dir, tmp_path):
    """contacts.csv of a study, rows shuffled (layout ids unsorted, a layout's rows apart), checked
    again: every layout gets the study's status and p, and the pair table holds only the pairs the
    layouts use (no (n, n) table over the file's contacts)."""
    from fixturekit import check_layouts_given, run_study
    from fixturekit.report import write_report
    from fixturekit.study.check import read_contacts_csv

    # the default 3-2-1 study, made cheap (statuses and p do not depend on the pose search, the
    # clamp refinement, the hardware or how many layouts get the fixture analysis)
    config = FIXTURE_QUICK.replace(**{"search.max_layouts": 600, "fixture.analysis_top": 5})
    study = run_study(parts_dir / "l_bracket.stl", config)
    out = tmp_path / "study"
    write_report(study, out, all_layouts=True)
    contacts = read_contacts_csv(out / "contacts.csv", units="mm")
    shuffled = contacts.sample(frac=1.0, random_state=3)
    checked = check_layouts_given(parts_dir / "l_bracket.stl", shuffled, config)
    assert checked.candidate_access.pair_clearance is None
    n = len(checked.candidates.face_id)
    assert len(checked.candidate_access.pair_keys) < n * (n - 1) // 2
    # the given order is kept: layouts in the order their ids first appear
    assert list(pd.unique(checked.contacts["layout_id"])) == list(checked.layouts["layout_id"])
    mine = read_layouts(out / "layouts.csv").set_index("layout_id")
    again = checked.layouts.set_index("layout_id")
    assert sorted(again.index) == sorted(mine.index)
    assert (again["status"] == mine.loc[again.index, "status"]).all()
    scored = mine.loc[again.index, "p"].notna() & (mine.loc[again.index, "category"] != "")
    # contacts.csv holds 6 significant digits: p moves by about that much (p near 0 saturates)
    assert np.allclose(again.loc[scored[scored].index, "p"], mine.loc[scored[scored].index, "p"], rtol=1e-3, atol=1e-5)
