"""The FreeCAD workbench: install/uninstall, the scripting module in freecadcmd, the GUI under xvfb.

FreeCAD scripts (``tests/freecad_scripts/``) run in FreeCAD's own Python and write results files;
the tests assert on those (see ``tests/freecad.py``). A part "from another CAD tool" is a solid
FreeCAD builds, writes as STEP and reads back.
"""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
import sysconfig
from pathlib import Path

import freecad_runner as freecad
import numpy as np
import pytest
import trimesh

from fixturekit import cli
from fixturekit.freecad import installer as workbench

MOD_FILES = sorted(workbench.SOURCE.glob("*.py"))


def _mod_dir(home: Path) -> Path:
    return home / ".local" / "share" / "FreeCAD" / "Mod"


# -- install / uninstall (no FreeCAD needed) -----------------------------------------------------

def test_install_copies_the_workbench_and_records_this_fixturekit(tmp_path, capsys):
    mod = tmp_path / "Mod"
    assert cli.main(["freecad", "install", "--mod-dir", str(mod)]) == 0
    out = capsys.readouterr().out
    folder = mod / "Fixturekit"
    assert f"installed the workbench into {folder}" in out
    for name in ("Init.py", "InitGui.py", "fixturekit_freecad.py", "fixturekit_freecad_gui.py",
                 "icons/fixturekit.svg", "icons/study.svg", "icons/layout.svg", "icons/report.svg",
                 "icons/check.svg"):
        assert (folder / name).is_file(), name
    settings = json.loads((folder / "fixturekit.json").read_text())
    command = settings["command"]
    assert " ".join(command) in out
    # the recorded command is this fixturekit: it runs and says its version
    run = subprocess.run([*command, "--version"], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == f"fixturekit {settings['version']}"

    assert cli.main(["freecad", "install", "--mod-dir", str(mod)]) == 0  # again: replaces it
    assert "replaced the workbench" in capsys.readouterr().out
    assert cli.main(["freecad", "uninstall", "--mod-dir", str(mod)]) == 0
    assert f"removed the workbench from {folder}" in capsys.readouterr().out
    assert not folder.exists() and mod.is_dir()
    assert cli.main(["freecad", "uninstall", "--mod-dir", str(mod)]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_install_and_uninstall_leave_a_foreign_folder_alone(tmp_path, capsys):
    folder = tmp_path / "Mod" / "Fixturekit"
    folder.mkdir(parents=True)
    (folder / "mine.txt").write_text("not fixturekit's")
    for action in ("install", "uninstall"):
        assert cli.main(["freecad", action, "--mod-dir", str(tmp_path / "Mod")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("fixturekit: error: ") and str(folder) in err
    assert (folder / "mine.txt").read_text() == "not fixturekit's"


def test_the_default_mod_folder_is_freecads_user_folder(tmp_path, monkeypatch):
    monkeypatch.delenv("XDG_DATA_HOME", raising=False)
    assert workbench.default_mod_dir(tmp_path) == _mod_dir(tmp_path)
    (tmp_path / ".FreeCAD" / "Mod").mkdir(parents=True)
    assert workbench.default_mod_dir(tmp_path) == tmp_path / ".FreeCAD" / "Mod"
    monkeypatch.setenv("HOME", str(tmp_path / "other"))
    assert workbench.default_mod_dir() == _mod_dir(tmp_path / "other")


def test_freecad_is_a_command_with_help():
    text = cli.build_parser().format_help()
    assert "freecad" in text and "install or remove the FreeCAD workbench" in text


@pytest.mark.parametrize("path", MOD_FILES, ids=lambda p: p.name)
def test_the_workbench_imports_only_freecad_and_the_standard_library(path):
    """It runs in FreeCAD's Python: fixturekit's stack (numpy, trimesh, ...) must not be imported."""
    allowed = {"FreeCAD", "FreeCADGui", "Part", "MeshPart", "Mesh", "WebGui", "PySide2", "__future__",
               "fixturekit_freecad", "fixturekit_freecad_command", "fixturekit_freecad_gui",
               "fixturekit_freecad_shapes"}
    stdlib = set(sys.stdlib_module_names)
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            found.add((node.module or "").split(".")[0])
    assert found <= allowed | stdlib, sorted(found - allowed - stdlib)


# -- in FreeCAD ----------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def freecad_home(tmp_path_factory) -> Path:
    """A private HOME whose FreeCAD user Mod folder holds the workbench, installed by the CLI."""
    freecad.require(freecad.FREECADCMD)
    home = tmp_path_factory.mktemp("freecad-home")
    exe = Path(sysconfig.get_path("scripts")) / "fixturekit"
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "fixturekit"]
    # the workbench files of the tree under test (a worktree beside an editable install of another)
    env = {"HOME": str(home), "PATH": "/usr/bin:/bin", "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    subprocess.run([*cmd, "freecad", "install"], env=env, check=True, capture_output=True, text=True)
    assert (_mod_dir(home) / "Fixturekit" / "fixturekit_freecad.py").is_file()
    return home


@pytest.fixture(scope="module")
def headless(freecad_home, tmp_path_factory) -> dict:
    return freecad.run_headless("headless.py", freecad_home, tmp_path_factory.mktemp("freecad-headless"))


def _ok(results: dict, name: str):
    value = results[name]
    assert not (isinstance(value, dict) and "exception" in value), value.get("traceback")
    return value




@pytest.mark.slow
@pytest.mark.freecad
def test_the_exported_mesh_carries_each_triangles_brep_face(headless):
    export = _ok(headless, "export")
    assert export["step_exists"]
    assert export["ids"] == export["triangles"] == export["mesh_facets"]
    # every B-rep face has triangles, and each sampled triangle lies on the face its id names
    assert export["distinct_ids"] == list(range(headless["part"]["faces"]))
    assert export["worst_distance"] <= 1e-3 * export["diagonal"]
    assert _ok(headless, "face_names") == {"Face12": 11, "11": "Face12"}


@pytest.mark.slow
@pytest.mark.freecad
def test_study_object_adds_fixel_solids_that_touch_the_part_without_entering_it(headless):
    study = _ok(headless, "study")
    assert study["label"] == "Fixture" and study["type"] == "App::DocumentObjectGroup"
    assert study["in_document"] == ["Fixture"]
    assert study["rank"] == 1 and study["ranked"] >= 1
    assert 0 <= study["p"] < 1 and study["safety_factor"] == pytest.approx(1 / study["p"], rel=1e-5) if study["p"] else True
    assert Path(study["report"]).is_file() and Path(study["report"]).name == "report.html"
    contacts = _rank1_contacts(Path(study["report"]).parent)
    assert len(study["fixels"]) == len(contacts) == 4
    for fixel, contact in zip(study["fixels"], contacts, strict=True):
        assert fixel["solids"] == 1 and fixel["volume"] > 0
        # touching: no gap, and Part's common volume with the part is about 0
        assert fixel["distance"] <= 1e-6
        assert fixel["common_volume"] <= 1e-6 * fixel["volume"]
        assert fixel["role"] == contact["role"] and fixel["face_id"] == int(contact["face_id"])
        assert fixel["base"] == pytest.approx([float(contact[k]) for k in "xyz"], abs=1e-6)
        assert math.isfinite(fixel["normal_force"]) or contact["normal_force"] == ""
        assert fixel["face"].startswith("Face")


@pytest.mark.slow
@pytest.mark.freecad
def test_with_face_ids_fixturekits_faces_are_the_brep_faces(headless):
    """Once ``fixturekit study`` takes ``--face-ids`` the workbench sends them: face id i is Face{i+1}."""
    study = _ok(headless, "study")
    if not study["brep_face_ids"]:
        pytest.skip("this fixturekit study has no --face-ids option yet: the workbench lets it segment the mesh")
    assert all(f["face"] == f"Face{f['face_id'] + 1}" for f in study["fixels"])
    import csv

    with open(Path(study["report"]).parent / "faces.csv", newline="") as f:
        faces = {int(r["face_id"]): r for r in csv.DictReader(f)}
    assert len(faces) == headless["part"]["faces"]
    top = int(headless["part"]["top"][4:]) - 1
    assert faces[top]["candidates"] == "0"  # kept free by its FreeCAD name


@pytest.mark.slow
@pytest.mark.freecad
def test_fixturekit_reading_the_step_file_names_faces_as_freecad_does(headless):
    result = _ok(headless, "study_step")
    assert result["part_args"][0].endswith("part.step") and result["brep_face_ids"]
    assert result["ranked"] >= 1 and len(result["fixels"]) == 4 and result["check_status"]
    for fixel in result["fixels"]:
        assert fixel["face"] == fixel["nearest"] == f"Face{fixel['face_id'] + 1}"
        assert fixel["face"] != headless["part"]["top"]
        assert fixel["distance"] <= 1e-6 and fixel["common_volume"] <= 1e-6 * fixel["volume"]


@pytest.mark.slow
@pytest.mark.freecad
def test_fixels_on_a_curved_face_touch_the_brep_not_the_mesh(headless):
    shaft = _ok(headless, "shaft")
    assert shaft["ranked"] >= 1 and len(shaft["fixels"]) == 4
    for fixel in shaft["fixels"]:
        assert fixel["face"] in shaft["cylinder"]
        assert fixel["distance"] <= 1e-6
        assert fixel["common_volume"] <= 1e-6 * fixel["volume"]


@pytest.mark.slow
@pytest.mark.freecad
def test_a_face_kept_free_by_its_freecad_name_gets_no_fixel(headless):
    top = headless["part"]["top"]
    assert all(f["face"] != top for f in _ok(headless, "study")["fixels"])
    assert all(f["face"] != top for f in _ok(headless, "layout2")["fixels"])


@pytest.mark.slow
@pytest.mark.freecad
def test_show_layout_switches_to_another_ranked_layout(headless):
    study, second = _ok(headless, "study"), _ok(headless, "layout2")
    assert second["rank"] == 2 and second["layout_id"] != study["layout_id"]
    assert [f["base"] for f in second["fixels"]] != [f["base"] for f in study["fixels"]]
    assert all(f["distance"] <= 1e-6 and f["common_volume"] <= 1e-6 * f["volume"] for f in second["fixels"])
    bad = headless["bad_rank"]
    assert bad["exception"] == "FixturekitError" and "rank 100000 does not exist" in bad["message"]


@pytest.mark.slow
@pytest.mark.freecad
def test_check_my_fixels_rescores_them_where_they_stand(headless):
    unmoved = _ok(headless, "check_unmoved")
    assert unmoved["status"] == "OK" and unmoved["check_p"] == pytest.approx(unmoved["study_p"], abs=1e-9)
    slid = _ok(headless, "check_slid")
    assert slid["row"]["status"] == slid["status"] and slid["status"]
    assert slid["distance"] <= 1e-6 and Path(slid["report"]).is_file()
    assert math.isfinite(slid["check_p"]) if slid["row"]["p"] else True
    lifted = _ok(headless, "check_lifted")
    assert lifted["status"] == lifted["check_status"] == "BAD_CONTACT"
    assert "contact 0: it is" in lifted["reason"] and "off the part's surface" in lifted["reason"]
    assert lifted["check_reason"] == lifted["reason"]


@pytest.mark.slow
@pytest.mark.freecad
def test_a_failed_study_raises_the_commands_one_line_error(headless):
    for name, expected in (("bad_option", "--mu"), ("unknown_option", "--no-such-option"),
                           ("not_a_solid", "not a solid")):
        err = headless[name]
        assert err["exception"] == "FixturekitError", name
        assert err["message"].startswith("fixturekit: error: ") and "\n" not in err["message"]
        assert expected in err["message"]


@pytest.mark.slow
@pytest.mark.freecad
def test_a_study_without_force_closure_gives_a_group_without_fixels(headless):
    result = _ok(headless, "no_closure")
    assert result["ranked"] == 0 and result["rank"] == 0 and result["fixels"] == 0 and result["p_is_nan"]
    assert result["status"]
    # the new study replaced the part's Fixture group and its fixels: the part, one wire, the group
    assert result["groups"] == ["Fixture"] and result["objects"] == 3


def _rank1_contacts(out: Path) -> list[dict]:
    import csv

    with open(out / "layouts.csv", newline="") as f:
        best = next(r for r in csv.DictReader(f) if r["rank"] in ("1", "1.0"))
    with open(out / "contacts.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["layout_id"] == best["layout_id"]]
    return sorted(rows, key=lambda r: int(r["contact"]))


@pytest.mark.slow
@pytest.mark.freecad
def test_fixel_solids_have_fixturekits_shape(freecad_home, tmp_path):
    """The workbench's Part solid of each fixel kind has the volume of fixturekit's own fixel mesh."""
    from fixturekit.access.fixels import fixel_mesh
    from fixturekit.config import FixelConfig

    kinds = [dict(kind="pin", tip="sphere"), dict(kind="pin", tip="flat"), dict(kind="rest"), dict(kind="clamp")]
    configs = [FixelConfig(**k, tip_radius=1.0, body_radius=2.0, length=20.0, stroke=5.0, pad_radius=3.0,
                           pad_thickness=0.5, segments=256) for k in kinds]
    expected = [float(fixel_mesh(c).volume) for c in configs]
    # FreeCAD's modules from the test's own interpreter (the reverse of the workbench's direction), in
    # a child process so that FreeCAD's start-up does not touch this one
    code = (f"import sys, json; sys.path.append('/usr/lib/freecad/lib'); sys.path.insert(0, {str(workbench.SOURCE)!r})\n"
            "import FreeCAD, Part, fixturekit_freecad as fk\n"
            f"fixels = {json.dumps([dict(k, tip_radius=1.0, body_radius=2.0, length=20.0, pad_radius=3.0, pad_thickness=0.5) for k in kinds])}\n"
            "out = []\n"
            "for f in fixels:\n"
            "    s = fk.fixel_shape(f)\n"
            "    b = s.BoundBox\n"
            "    out.append([s.Volume, s.isValid(), len(s.Solids), b.ZMin, b.ZMax])\n"
            "print('RESULT', json.dumps(out))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    line = next((x for x in proc.stdout.splitlines() if x.startswith("RESULT ")), None)
    assert line, proc.stderr[-2000:]
    for (volume, valid, solids, zmin, zmax), mesh_volume, kind in zip(json.loads(line[7:]), expected, kinds,
                                                                       strict=True):
        assert valid and solids == 1, kind
        assert zmin == pytest.approx(0, abs=1e-9) and zmax == pytest.approx(20.0), kind
        assert volume == pytest.approx(mesh_volume, rel=2e-3), kind


#: part -> plate for the hardware test: the block of test_hardware (plate coordinates
#: [80, 180] x [80, 140] x [25, 65]) stood in the part's frame on another axis, so that the
#: document frame and the plate's differ by a rotation as well as a shift
_PART_TO_PLATE = np.array([[0.0, 0.0, 1.0, 80.0], [1.0, 0.0, 0.0, 80.0], [0.0, 1.0, 0.0, 25.0], [0, 0, 0, 1.0]])


@pytest.mark.slow
@pytest.mark.freecad
def test_the_built_fixture_becomes_catalogue_solids_in_the_parts_frame(freecad_home, tmp_path):
    """A block realised on the plate by hand (tests/test_hardware.py, derived on paper): the
    workbench's "Fixture hardware" has the plate and one solid per element, Label'd with the
    catalogue id and the hole; each solid's bounds are its pieces' bounds mapped into the document,
    it touches the part without entering it, and the plate's top face is z = 0 on the plate."""
    from test_hardware import BLOCK, NORMALS, PART_POINTS, PRELOAD, ROLES

    from fixturekit.hardware.assembly import fixture_solids
    from fixturekit.hardware.bodies import element_solid
    from fixturekit.hardware.catalog import load_catalog
    from fixturekit.hardware.realise import realise_contacts

    T = _PART_TO_PLATE
    catalog = load_catalog()
    plate_block = trimesh.creation.box(extents=BLOCK)
    plate_block.apply_translation(BLOCK / 2 + [80.0, 80.0, 25.0])
    points = PART_POINTS + np.array([80.0, 80.0, 25.0])  # test_hardware's set-up: the block's corner at (80, 80, 25)
    r = realise_contacts(points, NORMALS, ROLES, PRELOAD, catalog, part_mesh=plate_block)
    assert r.buildable, r.reason
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "fixture-solids.json").write_text(json.dumps(fixture_solids(r, T)))
    back = np.linalg.inv(T)
    corners = trimesh.transform_points(plate_block.bounds, back)
    lower = corners.min(axis=0)
    (tmp_path / "case.json").write_text(json.dumps({"lower": lower.tolist(),
                                                    "size": (corners.max(axis=0) - lower).tolist()}))
    results = freecad.run_headless("hardware.py", freecad_home, tmp_path, timeout=120)
    assert "error" not in results, results["error"]["traceback"]
    assert results["none_without_file"]
    assert results["group"] == {"label": "Fixture hardware", "type": "App::DocumentObjectGroup",
                                "members": 1 + len(r)}
    tol = 1e-6 * float(np.linalg.norm(BLOCK))
    plate, lo_hi = results["plate"], catalog.plate.bounds
    assert plate["label"] == plate["catalog_id"] == catalog.plate.id and plate["valid"]
    np.testing.assert_allclose(plate["placement"], back, atol=1e-12)
    np.testing.assert_allclose(plate["bounds"], [*lo_hi[0], *lo_hi[1]], atol=tol)
    holes = len(catalog.plate.holes()[1])
    assert plate["top_z"] == [pytest.approx(0.0, abs=1e-9)]
    assert plate["top_area"] == pytest.approx(np.prod(lo_hi[1, :2] - lo_hi[0, :2])
                                              - holes * np.pi * (catalog.plate.hole_diameter / 2) ** 2, rel=1e-9)
    elements = results["elements"]
    assert [e["label"] for e in elements] == [f"{e} {h}" for e, h in zip(r.element, r.labels, strict=True)]
    assert [e["catalog_id"] for e in elements] == list(r.element)
    assert [e["hole"] for e in elements] == list(r.labels) and [e["role"] for e in elements] == ROLES
    for i, e in enumerate(elements):
        assert e["contact"] == i and e["height"] == pytest.approx(r.height[i])
        assert e["solids"] == 1 and e["valid"], e["label"]
        vertices = trimesh.transform_points(np.vstack([p.vertices for p in r.pieces(i)]), back)
        np.testing.assert_allclose(e["bounds"], [*vertices.min(axis=0), *vertices.max(axis=0)], atol=tol,
                                   err_msg=e["label"])
        # the exact solid against fixturekit's faceted one (32 facets around): the same pieces, sizes
        faceted = element_solid(catalog.element(r.element[i]), r.hole_xy[i], r.height[i], r.reach[i], r.angle[i])
        assert e["volume"] == pytest.approx(faceted.volume, rel=1e-2), e["label"]
        # its tip is on its contact: touching the part, not entering it
        assert e["distance"] <= 1e-6 and e["common_volume"] <= 1e-6 * e["volume"], e["label"]


@pytest.mark.slow
@pytest.mark.freecad
def test_the_workbench_in_freecads_gui(freecad_home, tmp_path, artifacts_dir):
    """Under xvfb-run: the Fixture workbench, its commands, the task panel, errors, a screenshot."""
    freecad.require(freecad.FREECAD_GUI, freecad.XVFB_RUN)
    results = freecad.run_gui("gui.py", freecad_home, tmp_path)
    assert "error" not in results, results.get("error")
    assert "FixtureWorkbench" in results["workbenches"] and results["active"] == "FixtureWorkbench"
    assert results["commands"] == ["Fixturekit_CheckFixels", "Fixturekit_OpenReport", "Fixturekit_RunStudy",
                                   "Fixturekit_ShowLayout"]
    assert results["task_panel"] is True
    # a failed study: the CLI's one line in the report view, no dialog, no traceback
    assert results["bad_group"] is False and results["dialogs"] == []
    report = results["report_view"]
    assert "fixturekit: error: --mu: " in report and "Traceback" not in report
    # the face picked in the 3-D view went to the keep-free list; the study placed its fixels
    assert results["picked"] and results["picked"][0].startswith("Face")
    group = results["group"]
    assert group and group["label"] == "Fixture" and group["rank"] == 1 and len(group["fixels"]) == 5
    # the study ran in a QProcess: the GUI's event loop kept turning, the status bar showed its
    # progress lines, and a second study was cancelled from the status bar's button
    assert results["study_state"] == "done" and results["ticks_during_study"] > 10
    assert any(m.startswith("fixturekit: search (5 fixels): ") for m in results["run_messages"])
    assert any(m.startswith("fixturekit: search (5 fixels): ") for m in results["status_messages"])
    assert results["cancel_button_in_status_bar"] and results["running_before_cancel"]
    assert results["cancel"] == {"state": "cancelled", "group": False, "process_running": False,
                                 "button_visible": False, "fixture_groups": 1}
    assert all(f["face"] != results["picked"][0] for f in group["fixels"])
    for f in group["fixels"]:
        colour = tuple(round(c, 2) for c in f["colour"][:3])
        assert colour == ((0.86, 0.16, 0.16) if f["role"] == "clamp" else (0.96, 0.58, 0.08))
    # Open report opened a web view, and said nothing went wrong
    assert results["report_windows"] == 1
    assert results["report_view_end"].count("fixturekit: error") == 1
    assert "cancelled" in results["report_view_end"]
    # the screenshots show the part (grey) and its fixels (their colours)
    for name in ("view.png", "screen.png"):
        counts = _colour_counts(tmp_path / name)
        assert counts["part"] > 5000 and counts["fixel"] > 200, (name, counts)
        (artifacts_dir / f"freecad-{name}").write_bytes((tmp_path / name).read_bytes())


def _colour_counts(path: Path) -> dict:
    """Pixels of the part's grey shades and of the fixels' orange and red."""
    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3).astype(int)
    r, g, b = rgb.T
    grey = (abs(r - g) < 12) & (abs(g - b) < 12) & (r > 60) & (r < 200)
    fixel = (r > 150) & (g < 170) & (b < 80)
    return {"part": int(grey.sum()), "fixel": int(fixel.sum())}


def test_missing_freecad_skips_or_fails_when_required(monkeypatch):
    monkeypatch.setattr(freecad.shutil, "which", lambda name: None)
    monkeypatch.delenv("FIXTUREKIT_REQUIRE_FREECAD", raising=False)
    with pytest.raises(pytest.skip.Exception, match="freecadcmd not installed"):
        freecad.require(freecad.FREECADCMD)
    monkeypatch.setenv("FIXTUREKIT_REQUIRE_FREECAD", "1")
    with pytest.raises(pytest.fail.Exception, match="FreeCAD tests required but freecadcmd"):
        freecad.require(freecad.FREECADCMD)
