"""The shop's side of issue 19 end to end: ``--catalog FILE`` on the command line, a held-out
catalogue obeyed on a held-out part (checked from fixture.csv, bom.csv and summary.json alone),
and the rank-1 assembly (fixture-best.glb / .stl) holding the plate and the catalogue elements.

The held-out part is ``tests/data/cad/block_inch.step`` (an 80 x 60 x 30 mm block drawn in
inches), used for hardware nowhere else; the held-out catalogue is
``tests/data/held_out_catalog.toml`` (a 40 mm grid of 12 mm bores, other ids, down clamps only:
hence ``--clamps 1``, the one clamp on the face opposite the primary datum; the default three
clamps put two on side faces, which no element of that catalogue pushes on).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh
from shop_files import assert_obeys_catalog, element_tips

from fixturekit.cli import EXIT_BAD_INPUT, build_parser, main
from fixturekit.cli.common import config_from_args
from fixturekit.hardware.bodies import element_solid
from fixturekit.hardware.catalog import load_catalog

DATA = Path(__file__).parent / "data"
HELD_OUT = DATA / "held_out_catalog.toml"
INCH_BLOCK = DATA / "cad" / "block_inch.step"


def call(capsys, *args) -> tuple[int, str, str]:
    """``fixturekit ARGS`` in-process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _config(*argv):
    return config_from_args(build_parser().parse_args([str(a) for a in argv]))


def _one_line_error(code, out: str, err: str, needle: str) -> str:
    assert code == EXIT_BAD_INPUT, err
    assert "Traceback" not in out + err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fixturekit: error: ") and needle in lines[0], lines[0]
    return lines[0]


# -- --catalog FILE ------------------------------------------------------------------------------

COMMANDS = {"study": ["study", "p.stl", "--out", "o"], "batch": ["batch", "p.stl", "q.stl", "--out", "o"],
            "sweep": ["sweep", "p.stl", "--out", "o"]}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_catalog_is_the_same_as_setting_hardware_catalog(command, tmp_path):
    toml = tmp_path / "study.toml"
    toml.write_text(f"[hardware]\ncatalog = {json.dumps(str(HELD_OUT))}\n")
    by_option = _config(*COMMANDS[command], "--catalog", HELD_OUT)
    assert by_option.hardware.catalog == str(HELD_OUT)
    assert by_option == _config(*COMMANDS[command], "--config", toml)
    if command != "sweep":  # sweep's --set is its grid
        assert by_option == _config(*COMMANDS[command], "--set", f"hardware.catalog={HELD_OUT}")
    assert _config(*COMMANDS[command]).hardware.catalog == ""          # the shipped catalogue


def test_check_builds_no_hardware_and_has_no_catalog_option(capsys):
    code, _, err = call(capsys, "check", "p.stl", "--layouts", "l.csv", "--catalog", HELD_OUT)
    assert code == 2 and "unrecognized arguments: --catalog" in err


def _bad_catalogues(tmp: Path) -> dict[str, tuple[Path, str]]:
    """name -> (a catalogue path, what the one error line must say after the path)."""
    text = HELD_OUT.read_text(encoding="utf-8")
    (tmp / "not_toml.toml").write_text(text.replace("thickness = 20.0", "thickness = 20.0 ="))
    (tmp / "bad_field.toml").write_text(text.replace("height = [20.0, 70.0]", "height = [70.0, 20.0]"))
    (tmp / "no_elements.toml").write_text(text.split("[[element]]")[0])
    (tmp / "a_folder.toml").mkdir()
    return {
        "missing": (tmp / "nowhere.toml", "no such catalogue file"),
        "a folder": (tmp / "a_folder.toml", "is a folder, not a catalogue file"),
        "not TOML": (tmp / "not_toml.toml", "not valid TOML"),
        "bad field": (tmp / "bad_field.toml", "element 'HX-SUP-20-70': 'height' must be [min, max]"),
        "no elements": (tmp / "no_elements.toml", "no [[element]] tables"),
    }


@pytest.mark.parametrize("how", ["--catalog", "--set", "--config"])
@pytest.mark.parametrize("case", ["missing", "a folder", "not TOML", "bad field", "no elements"])
def test_a_bad_catalogue_is_one_line_naming_the_file_and_exit_2(case, how, parts_dir, tmp_path, capsys):
    path, problem = _bad_catalogues(tmp_path)[case]
    given = {"--catalog": ["--catalog", path], "--set": ["--set", f"hardware.catalog={path}"]}.get(how)
    if given is None:
        toml = tmp_path / "study.toml"
        toml.write_text(f"[hardware]\ncatalog = {json.dumps(str(path))}\n")
        given = ["--config", toml]
    part = parts_dir / "block_pocket_holes.stl"
    # the sweep's variants in this process (--workers 1): with --set each fails on its own, and
    # starting worker processes for that costs seconds
    for command in (["study", part], ["batch", part, parts_dir / "ingot.stl"],
                    ["sweep", part, "--set", "mu=0.2,0.3", "--workers", "1"]):
        out = tmp_path / "out"
        code, stdout, err = call(capsys, *command, "--out", out, *given)
        if command[0] == "sweep" and how == "--set":
            # a sweep's --set is its grid: each variant names its catalogue, and fails on its own
            assert code == 1 and err.count(f"{path}: {problem}") >= 2 and "Traceback" not in err, err
            continue
        line = _one_line_error(code, stdout, err, f"{path}: {problem}")
        assert line.startswith(f"fixturekit: error: {path}: {problem}")   # the file first, then the problem
        assert not out.exists(), f"{command[0]}: bad input left {out} behind"


def test_a_missing_catalogue_fails_before_the_heavy_imports(parts_dir, tmp_path):
    probe = ("import json, sys\nfrom fixturekit.cli import main\ncode = main(sys.argv[1:])\n"
             "print(json.dumps({'code': code, 'heavy': sorted(m for m in ('numpy', 'pandas', 'trimesh', "
             "'cvxpy', 'fcl') if m in sys.modules)}))\n")
    proc = subprocess.run([sys.executable, "-c", probe, "study", str(parts_dir / "ingot.stl"), "--out",
                           str(tmp_path / "out"), "--catalog", str(tmp_path / "nowhere.toml")],
                          capture_output=True, text=True, timeout=120, check=False)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    _one_line_error(result["code"], "", proc.stderr, "nowhere.toml: no such catalogue file")
    assert result["heavy"] == []


def test_the_library_refuses_a_bad_catalogue_before_the_search(parts_dir, tmp_path):
    """run_study reads the catalogue first (a bad one costs no search); a batch's task makes it
    that part's failed row with the one line, and the batch's other rows are written."""
    from fixturekit import run_study
    from fixturekit.config import StudyConfig
    from fixturekit.errors import ConfigError
    from fixturekit.runs.tasks import study_task

    bad = _bad_catalogues(tmp_path)["bad field"][0]
    config = StudyConfig().replace(**{"hardware.catalog": str(bad)})
    with pytest.raises(ConfigError, match=r"bad_field\.toml: element 'HX-SUP-20-70': 'height'"):
        run_study(parts_dir / "ingot.stl", config)
    (tmp_path / "task").mkdir()
    record = study_task(str(parts_dir / "ingot.stl"), config.to_dict(), str(tmp_path / "task"))
    assert record["status"] == "failed" and record["error_kind"] == "config"
    assert record["error"].startswith(f"{bad}: element 'HX-SUP-20-70'") and "\n" not in record["error"]


def test_a_batch_reruns_a_part_whose_catalogue_file_changed(parts_dir, tmp_path):
    """The results store keys a task by its catalogue's content, not only its path."""
    from fixturekit.config import StudyConfig
    from fixturekit.runs.batch import make_job

    catalog = tmp_path / "mine.toml"
    catalog.write_text(HELD_OUT.read_text(encoding="utf-8"))
    config = StudyConfig().replace(**{"hardware.catalog": str(catalog)}).to_dict()
    part = parts_dir / "ingot.stl"
    before = make_job(part, config).key
    assert make_job(part, config).key == before
    catalog.write_text(HELD_OUT.read_text(encoding="utf-8").replace("force_max = 1200.0", "force_max = 1500.0"))
    assert make_job(part, config).key != before
    # no catalogue file named: the key is the configuration's alone, as before
    plain = StudyConfig().to_dict()
    assert make_job(part, plain).key.config_sha256 == make_job(part, {**plain}).key.config_sha256


# -- the held-out catalogue on a held-out part, end to end -----------------------------------------

@pytest.fixture(scope="module")
def held_out_study(tmp_path_factory):
    """``fixturekit study block_inch.step --catalog held_out_catalog.toml --clamps 1 --out DIR``."""
    import logging

    out = tmp_path_factory.mktemp("held_out")
    # main() configures the 'fixturekit' logger; a module fixture runs outside conftest's per-test
    # restore, so it puts the logger back itself (or later tests' caplog would see nothing)
    logger = logging.getLogger("fixturekit")
    saved = (list(logger.handlers), logger.level, logger.propagate)
    try:
        # the best 2 fixtures snapped and 3 built (8 and 10 by default): the catalogue is the point
        code = main(["study", str(INCH_BLOCK), "--out", str(out), "--catalog", str(HELD_OUT), "--clamps", "1", "-q",
                     "--set", "hardware.snap_top=2", "--set", "hardware.build_top=3"])
    finally:
        logger.handlers[:], logger.level, logger.propagate = saved
    assert code == 0
    return out


@pytest.mark.slow
def test_the_held_out_catalogue_is_obeyed_on_a_held_out_part_checked_from_its_files(held_out_study):
    """From fixture.csv, bom.csv and summary.json alone, with the catalogue's own figures: every
    hole on its 40 mm grid and inside the plate, every id from it, every height and reach within
    its element's range, every clamp within its rating, and rank 1's contacts (contacts.csv),
    mapped by setup.transform, where fixture.csv puts the elements' tips."""
    out = held_out_study
    catalog = load_catalog(HELD_OUT)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["file_units"] == "in" and summary["units"] == "mm"
    assert summary["hardware"]["catalog"] == str(HELD_OUT) and summary["hardware"]["buildable"] >= 1
    assert summary["setup"]["frame"] == "plate (mm)"
    fx = pd.read_csv(out / "fixture.csv")
    bom = pd.read_csv(out / "bom.csv")
    layouts = pd.read_csv(out / "layouts.csv")
    first = layouts[layouts["rank"] == 1].iloc[0]
    assert bool(first["buildable"])
    contacts = pd.read_csv(out / "contacts.csv")
    mine = contacts[contacts["layout_id"] == first["layout_id"]].sort_values("contact")
    assert list(fx["contact"]) == list(mine["contact"]) and list(fx["role"]) == list(mine["role"])

    assert (catalog.plate.pitch, catalog.plate.id) == (40.0, "HX-PLATE-40")
    assert_obeys_catalog(fx, catalog, 0.01 + 1e-3, bom)    # hardware.position_tol and fixture.csv's 6 digits
    assert (fx.loc[fx["role"] == "clamp", "force"] > 0).all()
    assert (fx["role"] == "clamp").sum() == 1
    T = np.array(summary["setup"]["transform"])
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    on_plate = mine[["x", "y", "z"]].to_numpy() @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(element_tips(fx), on_plate, atol=0.02)


# -- the assembly holds the hardware --------------------------------------------------------------

def _placed(scene: trimesh.Scene) -> dict[str, trimesh.Trimesh]:
    """Each geometry of a loaded scene, moved by its node's transform."""
    out = {}
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        mesh = scene.geometry[name].copy()
        mesh.apply_transform(transform)
        out[name] = mesh
    return out


def _to_plate(vertices: np.ndarray, T: np.ndarray) -> np.ndarray:
    return vertices @ T[:3, :3].T + T[:3, 3]


@pytest.mark.slow
def test_the_assembly_holds_the_plate_and_the_elements_in_the_parts_frame(held_out_study):
    """fixture-best.glb loaded back: the part where the part file has it, the plate whose top face
    is z = 0 of plate coordinates (setup.transform maps it there), one body per row of
    fixture.csv with the bounds of that element's solid; fixture-best.stl is the same triangles."""
    from fixturekit import load_part

    out = held_out_study
    catalog = load_catalog(HELD_OUT)
    summary = json.loads((out / "summary.json").read_text())
    T = np.array(summary["setup"]["transform"])
    fx = pd.read_csv(out / "fixture.csv")
    layouts = pd.read_csv(out / "layouts.csv")
    contacts = pd.read_csv(out / "contacts.csv")
    mine = contacts[contacts["layout_id"] == layouts.loc[layouts["rank"] == 1, "layout_id"].iloc[0]]
    mine = mine.sort_values("contact")
    meshes = _placed(trimesh.load(out / "fixture-best.glb", force="scene"))
    elements = sorted((n for n in meshes if n.startswith("element_")), key=lambda n: int(n.split("_")[1]))
    assert set(meshes) == {"part", "plate", *elements}
    assert len(elements) == len(fx)
    # the part, in the part file's frame (mm)
    part = load_part(INCH_BLOCK).mesh
    np.testing.assert_allclose(meshes["part"].bounds, part.bounds, atol=1e-4)
    # the plate: mapped by setup.transform, its box is the catalogue plate's and its top is z = 0
    plate = _to_plate(meshes["plate"].vertices, T)
    np.testing.assert_allclose([plate.min(axis=0), plate.max(axis=0)], catalog.plate.bounds, atol=1e-6)
    top = meshes["plate"].face_normals @ T[:3, :3].T
    up = np.isclose(top[:, 2], 1.0, atol=1e-9)
    np.testing.assert_allclose(_to_plate(meshes["plate"].triangles_center[up], T)[:, 2], 0.0, atol=1e-6)
    # ... and that top face is the plate less its bores (regular 24-gons inscribed in the 12 mm circles)
    size, holes = catalog.plate.size, len(catalog.plate.holes()[1])
    bores = holes * 12 * np.sin(2 * np.pi / 24) * (catalog.plate.hole_diameter / 2) ** 2
    assert meshes["plate"].area_faces[up].sum() == pytest.approx(size[0] * size[1] - bores, rel=1e-6)  # GLB: float32
    seat = _to_plate(meshes["part"].vertices, T)[:, 2].min()
    assert seat > 0, "the part rests on its elements, above the plate"
    # each element: the solid of its fixture.csv row, where that row puts it
    normals = mine[["nx", "ny", "nz"]].to_numpy() @ T[:3, :3].T
    for i, (name, row) in enumerate(zip(elements, fx.itertuples(), strict=True)):
        assert name.split("_", 2)[2].startswith(row.element + "_")
        solid = element_solid(catalog.element(row.element), np.array([row.hole_x, row.hole_y]), row.height,
                              row.reach, row.angle, normal=normals[i])
        got = _to_plate(meshes[name].vertices, T)
        np.testing.assert_allclose([got.min(axis=0), got.max(axis=0)], solid.bounds, atol=0.01)
    # the STL: one mesh of the same triangles (the part, the plate, the elements)
    stl = trimesh.load(out / "fixture-best.stl", force="mesh")
    assert len(stl.faces) == sum(len(m.faces) for m in meshes.values())
    np.testing.assert_allclose(stl.bounds, trimesh.util.concatenate(list(meshes.values())).bounds, atol=1e-4)


# -- the setup sheet of the held-out fixture --------------------------------------------------------

@pytest.mark.slow
def test_the_setup_sheet_says_what_each_step_does(held_out_study):
    page = (held_out_study / "setup.html").read_text(encoding="utf-8")
    fx = pd.read_csv(held_out_study / "fixture.csv")
    assert "datum face face" not in page
    assert "3-2-1 + 1 clamp · 7 elements" in page
    assert "Rest datum <b>A</b>, the underside (face " in page      # the primary datum rests on the rests
    (clamp,) = fx.index[fx["role"] == "clamp"]
    assert (f"Close clamp {clamp}, <b>HX-CL-1200 at {fx.loc[clamp, 'hole']}</b>, onto A: holds with "
            f"<b>{fx.loc[clamp, 'force']:.0f} N</b> (rated 1200 N).") in page
    assert "the part lowers onto its locators from" in page


def _side_words(outward: np.ndarray) -> str:
    """The side a plate-frame outward normal names, by its largest component (the sheet's words)."""
    k = int(np.argmax(np.abs(outward)))
    if k == 2:
        return "the underside" if outward[2] < 0 else "the top face"
    return f"the {'+' if outward[k] > 0 else '−'}{'xy'[k]} side face"


@pytest.mark.slow
def test_each_datum_is_named_by_the_side_its_face_normal_faces_on_the_plate(held_out_study):
    """The sheet's "A: the underside (face 5)": face 5's outward normal (faces.csv, part frame)
    mapped by setup.transform points the way the words say; A, B, C are the faces of rank 1's
    locators (contacts.csv) in scheme order, primary first."""
    out = held_out_study
    page = (out / "setup.html").read_text(encoding="utf-8")
    T = np.array(json.loads((out / "summary.json").read_text())["setup"]["transform"])
    faces = pd.read_csv(out / "faces.csv").set_index("face_id")
    named = re.findall(r"<b>([ABC]): (the [^<(]+?) \(face (\d+)\)</b>", page)
    assert [letter for letter, _, _ in named] == ["A", "B", "C"]
    layouts = pd.read_csv(out / "layouts.csv")
    contacts = pd.read_csv(out / "contacts.csv")
    mine = contacts[(contacts["layout_id"] == layouts.loc[layouts["rank"] == 1, "layout_id"].iloc[0])
                    & (contacts["role"] == "locator")].sort_values("contact")
    assert [int(f) for _, _, f in named] == list(dict.fromkeys(mine["face_id"]))
    for _, words, face in named:
        normal = np.array([float(v) for v in str(faces.loc[int(face), "normal"]).strip("[]() ").replace(",", " ").split()])
        outward = T[:3, :3] @ normal
        assert words == _side_words(outward), (face, outward)
    assert named[0][1] == "the underside"


@pytest.mark.slow
@pytest.mark.browser
def test_the_plan_labels_overlap_nothing_but_the_plate(held_out_study):
    """In the browser: no element's tag or label covers another's, nor any element's post."""
    from browser import open_page

    with open_page((held_out_study / "setup.html").as_uri(), viewport=(794, 1123)) as (page, log):
        boxes = page.evaluate("""() => {
            const svg = document.querySelector('svg.view');
            const box = e => { const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
            return {labels: [...svg.querySelectorAll('text.label')].map(box),
                    tags: [...svg.querySelectorAll('circle.tag')].map(box),
                    posts: [...svg.querySelectorAll('circle.post')].map(box)};
        }""")
        assert not log.console_errors and not log.page_errors
    fx = pd.read_csv(held_out_study / "fixture.csv")
    assert len(boxes["labels"]) == len(boxes["tags"]) == len(boxes["posts"]) == len(fx)

    def overlap(a, b) -> bool:
        return min(a[2], b[2]) - max(a[0], b[0]) > 0.5 and min(a[3], b[3]) - max(a[1], b[1]) > 0.5

    marks = [*boxes["labels"], *boxes["tags"]]
    for i, a in enumerate(marks):
        for j, b in enumerate(marks):
            if i < j and j - i != len(fx):              # a label and its own tag touch
                assert not overlap(a, b), (i, j)
        for b in boxes["posts"]:
            assert not overlap(a, b), i


# -- the report's 3-D view shows the fixture as built ----------------------------------------------

def _report_scene(report: Path) -> trimesh.Scene:
    """The GLB report.html embeds, loaded back."""
    import base64
    import io

    text = report.read_text(encoding="utf-8")
    data = re.search(r'src="data:model/gltf-binary;base64,([A-Za-z0-9+/=]+)"', text).group(1)
    return trimesh.load(io.BytesIO(base64.b64decode(data)), file_type="glb", force="scene")


@pytest.mark.slow
def test_the_reports_3d_view_shows_the_built_fixture_not_fixels(held_out_study):
    """The report's scene draws rank 1 as fixture-best.glb holds it: the plate and one body per row
    of fixture.csv (same names, same bodies: the report's, turned into plate coordinates by
    setup.transform and to glTF's y-up, are fixture-best.glb's), under rank 1's materials by role;
    rank 1 has no fixel bodies, other layouts keep theirs."""
    out = held_out_study
    fx = pd.read_csv(out / "fixture.csv")
    T = np.array(json.loads((out / "summary.json").read_text())["setup"]["transform"])
    rank1 = int(pd.read_csv(out / "layouts.csv").set_index("rank").loc[1, "layout_id"])
    scene = _report_scene(out / "report.html")
    placed = _placed(scene)
    elements = sorted((n for n in placed if n.startswith("element_")), key=lambda n: int(n.split("_")[1]))
    assert len(elements) == len(fx)
    assert [n.split("_", 2)[2] for n in elements] == [f"{e}_{h}" for e, h in zip(fx["element"], fx["hole"], strict=True)]
    assert f"plate-{rank1}" in placed
    assert f"layout-{rank1}" not in scene.geometry and f"clamps-{rank1}" not in scene.geometry   # no fixels
    assert any(n.startswith("layout-") for n in scene.geometry), "the other layouts keep their fixels"
    for name, row in zip(elements, fx.itertuples(), strict=True):
        kind = "clamps" if row.role == "clamp" else "layout"
        assert scene.geometry[name].visual.material.name == f"{kind}-{rank1}"
    best = _placed(trimesh.load(out / "fixture-best.glb", force="scene"))
    y_up = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1.0]])
    for name in [*elements, "plate"]:
        mine = placed[name if name != "plate" else f"plate-{rank1}"]
        theirs = trimesh.transform_points(best[name].vertices, y_up @ T)
        np.testing.assert_allclose(mine.bounds, [theirs.min(axis=0), theirs.max(axis=0)], atol=1e-3)
    # the part stands on the plate: plate coordinates' +z is the view's +y
    part = placed["part"]
    assert part.bounds[0, 1] > placed[f"plate-{rank1}"].bounds[1, 1] - 1e-6


@pytest.mark.slow
@pytest.mark.browser
def test_the_built_fixture_is_shown_for_rank_1_and_hidden_for_the_others(held_out_study):
    """In the browser: rank 1 opens with its plate, its elements (locators and the clamp) and its
    force arrows visible; selecting another layout shows that layout's fixels and hides the plate."""
    from browser import open_page, wait_for

    layouts = pd.read_csv(held_out_study / "layouts.csv")
    ranked = layouts[layouts["rank"].notna()].sort_values("rank")
    best, other = (int(v) for v in ranked["layout_id"].iloc[:2])
    visible = """() => document.getElementById('viewer').model.materials
        .filter(m => /^(layout|clamps|normals|plate)-/.test(m.name) && m.pbrMetallicRoughness.baseColorFactor[3] > 0)
        .map(m => m.name).filter((n, i, all) => all.indexOf(n) === i).sort()"""
    with open_page((held_out_study / "report.html").as_uri()) as (page, log):
        wait_for(page, "document.getElementById('viewer').dataset.loaded === 'true'", timeout_s=60)
        wait_for(page, f"document.getElementById('viewer').dataset.shownLayout === '{best}'", timeout_s=10)
        assert page.evaluate(visible) == sorted([f"clamps-{best}", f"layout-{best}", f"normals-{best}", f"plate-{best}"])
        page.click(f'#ranked tr[data-layout="{other}"] td:nth-child(3)')
        wait_for(page, f"document.getElementById('viewer').dataset.shownLayout === '{other}'", timeout_s=10)
        assert set(page.evaluate(visible)) <= {f"clamps-{other}", f"layout-{other}", f"normals-{other}"}
        assert f"layout-{other}" in page.evaluate(visible)
    assert not log.page_errors and not log.console_errors


@pytest.mark.slow
def test_a_study_tasks_fixture_figures_are_its_summary_jsons(tmp_path):
    """What a batch row shows of a real scheme study (the held-out part and catalogue, one clamp)
    is what its summary.json says: locates, built, elements, total clamp force, position error."""
    from fixturekit.runs.tasks import study_task

    # no clamp refinement, 2 fixtures snapped and 3 built: what is checked is the record against the files
    config = _config("study", INCH_BLOCK, "--out", tmp_path, "--catalog", HELD_OUT, "--clamps", "1",
                     "--set", "search.refine_rounds=0", "--set", "hardware.snap_top=2", "--set", "hardware.build_top=3")
    record = study_task(str(INCH_BLOCK), config.to_dict(), str(tmp_path))
    assert record["status"] == "ok", record["error"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    best, layout = summary["best"], summary["fixture"]["layout"]
    assert record["locates"] == "locates" and best["locating_rank"] == 6 and layout["locating"]["deterministic"]
    assert record["buildable"] is True and summary["hardware"]["rank_1"] == {"buildable": True, "reason": ""}
    assert record["elements"] == summary["hardware"]["elements"] == len(pd.read_csv(tmp_path / "fixture.csv"))
    assert record["clamp_force"] == best["min_clamp_force"] == pytest.approx(layout["clamping"]["total_clamp_force"])
    assert record["position_error"] == best["position_error"] == pytest.approx(layout["locating"]["worst_error"])
    assert record["length_unit"] == summary["report_units"] == "mm"
