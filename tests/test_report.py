"""Report files: CSV round trips, atomic writes, strict JSON, escaping, the embedded 3-D scene."""

from __future__ import annotations

import base64
import csv
import dataclasses
import hashlib
import json
import os
import re
import struct
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import trimesh
from configs import FIXTURE_QUICK

from fixturekit import status
from fixturekit._shared import files as shared_files
from fixturekit.config import StudyConfig, resolve_lengths
from fixturekit.geometry.faces import segment_faces
from fixturekit.io.part import load_part, part_from_mesh
from fixturekit.report import (
    CONTACT_COLUMNS,
    FACE_COLUMNS,
    LAYOUT_COLUMNS,
    plots,
    read_contacts,
    read_faces,
    read_layouts,
    write_report,
    writers,
)
from fixturekit.report import html as report_html
from fixturekit.report import scene as scene_module
from fixturekit.report.scene import face_palette, scene_glb
from fixturekit.report.writers import written_layouts
from fixturekit.study.pipeline import run_study
from fixturekit.study.results import StudyResult
from fixturekit.tables import EXACT_COLUMNS, EXACT_DIGITS, FLOAT_DIGITS

ASSETS = Path(__file__).resolve().parents[1] / "fixturekit" / "report" / "assets"

#: a file name with markup in it (a file name cannot hold '/', so no closing tag here)
#: glTF's y-up display frame back to the part's z-up frame
_Y_UP_TO_Z_UP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)

HTML_FILE_NAME = '<img src=x onerror="alert(1)"><b>x.stl'


# -- a study result built from real pieces ---------------------------------------------------------


def bracket_mesh() -> trimesh.Trimesh:
    """An L-shaped bracket (two boxes), z up: planar faces of several sizes."""
    base = trimesh.creation.box([60.0, 40.0, 10.0])
    upright = trimesh.creation.box([10.0, 40.0, 30.0])
    upright.apply_translation([25.0, 0.0, 20.0])
    from fixturekit.access import solids

    return solids.to_trimesh(solids.union(solids.from_trimesh(base), solids.from_trimesh(upright)))


def make_study(part, rng: np.random.Generator, *, n_layouts: int = 40, m: int = 4,
               closure: bool = True, report_top: int = 50) -> StudyResult:
    """A StudyResult whose tables have the documented columns and plausible, varied values.

    Faces are segmented for real; candidates are the triangle centres with inward normals; the
    layouts' scores are drawn at random (the report only has to show them faithfully).
    ``closure=False`` rejects every layout.
    """
    config = resolve_lengths(StudyConfig(contacts=m).replace(report_top=report_top), part.diagonal)
    faces = segment_faces(part, config)
    mesh = part.mesh
    candidates = SimpleNamespace(points=mesh.triangles_center, normals=-mesh.face_normals,
                                 face_id=np.asarray(faces.triangle_face))
    layouts = np.stack([rng.choice(len(mesh.faces), size=m, replace=False) for _ in range(n_layouts)])
    K = n_layouts
    kind = rng.choice(["ok", "collides", "no_access", "a", "b", "c", "boundary"], size=K,
                      p=[0.45, 0.1, 0.1, 0.1, 0.1, 0.1, 0.05])
    if not closure:
        kind[kind == "ok"] = "c"
    category = np.select([kind == "ok", kind == "a", kind == "b", kind == "c", kind == "boundary"],
                         ["d", "a", "b", "c", "c"], "")
    p = np.where(kind == "ok", rng.uniform(0.05, 0.95, K),
                 np.where(kind == "c", rng.uniform(1.05, 4.0, K),
                          np.where(kind == "b", rng.uniform(0.1, 0.9, K),
                                   np.where(kind == "boundary", 1.0, np.nan))))
    st = np.select([kind == "ok", kind == "collides", kind == "no_access", kind == "boundary"],
                   [status.OK, status.COLLIDES, status.NO_ACCESS, status.ON_BOUNDARY], status.NOT_CLOSED)
    reason = np.select(
        [kind == "ok", kind == "collides", kind == "no_access", kind == "a", kind == "b", kind == "c"],
        ["", "fixel 2 body hits face 3 <edge & corner>", "fixel 1 cannot be inserted: overhang",
         "rank(T) = 5 and -w_c is outside range(T)", "rank(T) = 5: partial closure only",
         "p >= 1: some load cannot be resisted"], "p = 1 within tolerance")
    fc = kind == "ok"
    table = pd.DataFrame({
        "layout_id": np.arange(1, K + 1, dtype=np.int64),
        "status": pd.array(st, dtype="str"),
        "category": pd.array(category, dtype="str"),
        "force_closure": fc,
        "on_boundary": kind == "boundary",
        "accessible": ~np.isin(kind, ["collides", "no_access"]),
        "p": p,
        "safety_factor": 1.0 / p,
        "sigma": np.where(fc, p / (1.0 - np.where(fc, p, 0.5)), np.nan),
        "residual": np.where(kind == "a", 1.0, 0.0),
        "wrench_rank": np.where(np.isin(kind, ["a", "b"]), 5, np.where(category == "", -1, 6)).astype(np.int64),
        "min_clearance": rng.uniform(0.1, 5.0, K),
        "accessibility": rng.uniform(0.2, 1.0, K),
        "n_contacts": np.full(K, m, dtype=np.int64),
        "faces": [";".join(str(f) for f in row) for row in candidates.face_id[layouts]],
        "reason": pd.array(reason, dtype="str"),
    })
    rank = pd.Series(pd.NA, index=table.index, dtype="Int64")
    ok = table.index[table["status"] == status.OK]
    order = table.loc[ok].sort_values(["p", "layout_id"]).index
    rank.loc[order] = np.arange(1, len(order) + 1)
    table.insert(0, "rank", rank)
    table = table.assign(_r=rank.fillna(K + 1)).sort_values(["_r", "layout_id"]).drop(columns="_r")
    table = table.reset_index(drop=True)

    pts = candidates.points[layouts].reshape(-1, 3)
    nrm = candidates.normals[layouts].reshape(-1, 3)
    forces = np.where(np.repeat(fc, m), rng.uniform(0.1, 2.0, K * m), np.nan)
    contacts = pd.DataFrame({
        "layout_id": np.repeat(np.arange(1, K + 1, dtype=np.int64), m),
        "contact": np.tile(np.arange(m, dtype=np.int64), K),
        "face_id": candidates.face_id[layouts].reshape(-1).astype(np.int64),
        "x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2],
        "nx": nrm[:, 0], "ny": nrm[:, 1], "nz": nrm[:, 2],
        "role": pd.array(np.where(nrm[:, 2] > 0.7, "support", np.where(nrm[:, 2] < -0.7, "clamp", "locator")),
                         dtype="str"),
        "normal_force": forces,
        "xi_bound": np.where(np.isfinite(forces), rng.uniform(0.0, 0.5, K * m), np.nan),
    })
    faces_table = faces.table().copy()
    faces_table["candidates"] = np.bincount(candidates.face_id, minlength=len(faces_table)).astype(np.int64)
    ranked = table[table["rank"].notna()]
    best = None if ranked.empty else {
        "layout_id": int(ranked["layout_id"].iloc[0]), "p": float(ranked["p"].iloc[0]),
        "safety_factor": float(ranked["safety_factor"].iloc[0])}
    summary = {
        "part": {"name": part.name, "units": part.units, "extents": part.mesh.extents,
                 "volume": np.float64("nan")},
        "warnings": [*part.warnings, "a warning with <script>alert(1)</script> in it"],
        "counts": {"triangles": len(mesh.faces), "faces": len(faces.area), "candidates": len(mesh.faces),
                   "candidates_by_status": {"OK": np.int64(len(mesh.faces))}, "layouts_evaluated": K,
                   "ranked": len(ranked)},
        "categories": {c: int((table["category"] == c).sum()) for c in "abcd"},
        "statuses": {str(s): int(n) for s, n in table["status"].value_counts().items()},
        "best": best,
        "timings": {"segment": np.float64(0.01), "search": 0.2},
        "config": config.to_dict(),
        "version": "test",
    }
    return StudyResult(part, faces, candidates, None, config, table, contacts, faces_table, summary)


@pytest.fixture
def bracket(tmp_path):
    path = tmp_path / "bracket.stl"
    bracket_mesh().export(path)
    return load_part(path)


@pytest.fixture
def study(bracket, rng) -> StudyResult:
    return make_study(bracket, rng)


# -- CSV and JSON ---------------------------------------------------------------------------------


def test_files_are_written_with_documented_columns_and_round_trip(study, tmp_path):
    paths = write_report(study, tmp_path / "out")
    assert {k: p.name for k, p in paths.items()} == {
        "layouts": "layouts.csv", "contacts": "contacts.csv", "faces": "faces.csv",
        "summary": "summary.json", "report": "report.html", "thumbnail": "thumbnail.png",
        # this study has ranked layouts, so the best one's assembly is there too
        "fixture_glb": "fixture-best.glb", "fixture_stl": "fixture-best.stl"}
    # the files keep the layouts the report lists (tables.py), and their contacts
    kept = study.layouts[written_layouts(study.layouts, study.config.ranking.report_top)].reset_index(drop=True)
    kept_contacts = study.contacts[study.contacts["layout_id"].isin(kept["layout_id"])].reset_index(drop=True)
    for table, reader, cols in ((kept, read_layouts, LAYOUT_COLUMNS),
                                (kept_contacts, read_contacts, CONTACT_COLUMNS),
                                (study.faces_table, read_faces, FACE_COLUMNS)):
        key = {read_layouts: "layouts", read_contacts: "contacts", read_faces: "faces"}[reader]
        back = reader(paths[key])
        assert list(back.columns[: len(cols)]) == list(cols)
        assert {c: str(back[c].dtype) for c in cols} == cols
        # values survive to the files' 6 significant digits, NaN and <NA> included; text exactly
        if key == "faces":
            vectors = [c for c, t in cols.items() if t == "str" and c in ("centroid", "normal")]
            cols = {c: t for c, t in cols.items() if c not in vectors}
            def vec(cell):
                values = cell.split() if isinstance(cell, str) else np.ravel(cell)
                return [float(v) for v in values] if len(values) else [np.nan] * 3

            for c in vectors:
                read = np.array([vec(cell) for cell in back[c]])
                mine = np.array([vec(cell) for cell in table[c]])
                assert np.allclose(read, mine, rtol=5e-6, atol=1e-9, equal_nan=True)
        pd.testing.assert_frame_equal(back[list(cols)], table[list(cols)].astype(cols), check_exact=False,
                                      rtol=5e-6, atol=1e-12)
    # '' stays '' (not NaN) in text columns, <NA> rank stays missing
    layouts = read_layouts(paths["layouts"])
    assert (layouts.loc[layouts["status"] != status.OK, "rank"].isna()).all()
    assert (layouts.loc[layouts["category"] == "", "status"].isin([status.COLLIDES, status.NO_ACCESS])).all()
    assert layouts["category"].eq("").sum() == study.layouts["category"].eq("").sum() > 0


def test_extra_columns_follow_the_documented_ones(study, tmp_path):
    extra = study.layouts.copy()
    extra.insert(0, "zz_note", "first")  # a study may add columns anywhere
    result = StudyResult(study.part, study.faces, study.candidates, None, study.config, extra,
                         study.contacts, study.faces_table, study.summary)
    paths = write_report(result, tmp_path)
    header = paths["layouts"].read_text().splitlines()[0].split(",")
    assert header == [*LAYOUT_COLUMNS, "zz_note"]


def test_missing_documented_column_is_refused_naming_it(study, tmp_path):
    broken = StudyResult(study.part, study.faces, study.candidates, None, study.config,
                         study.layouts.drop(columns=["p"]), study.contacts, study.faces_table, study.summary)
    with pytest.raises(ValueError, match=r"layouts lacks the documented column.*\bp\b"):
        write_report(broken, tmp_path)
    assert not (tmp_path / "layouts.csv").exists()


def test_summary_json_is_strict_with_nan_as_null(study, tmp_path):
    paths = write_report(study, tmp_path)
    text = paths["summary"].read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert data["part"]["volume"] is None
    assert data["part"]["extents"] == pytest.approx(list(study.part.mesh.extents))
    assert data["counts"]["candidates_by_status"]["OK"] == len(study.part.mesh.faces)
    assert data["config"] == study.config.to_dict()
    assert data["best"]["layout_id"] == int(study.layouts["layout_id"].iloc[0])


def test_jsonable_converts_numpy_and_rejects_unknown_objects():
    value = {"a": np.arange(3), "b": np.float32(np.inf), 3: (np.bool_(True), pd.NA)}
    assert writers.jsonable(value) == {"a": [0, 1, 2], "b": None, "3": [True, None]}
    with pytest.raises(TypeError, match="cannot write a object"):
        writers.jsonable(object())


# -- atomic writes --------------------------------------------------------------------------------


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(study, tmp_path, monkeypatch):
    out = tmp_path / "out"
    paths = write_report(study, out)
    before = {k: p.read_bytes() for k, p in paths.items()}
    changed = StudyResult(study.part, study.faces, study.candidates, None, study.config,
                          study.layouts.assign(reason="changed"), study.contacts, study.faces_table,
                          study.summary)

    def broken_fsync(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(shared_files.os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="No space left"):
        write_report(changed, out)
    monkeypatch.undo()
    assert {k: p.read_bytes() for k, p in paths.items()} == before
    assert sorted(os.listdir(out)) == sorted(p.name for p in paths.values())


def test_atomic_write_replaces_whole_file(tmp_path):
    target = tmp_path / "x.csv"
    writers.atomic_write_text(target, "old\n" * 1000)
    writers.atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"
    assert os.listdir(tmp_path) == ["x.csv"]


# -- the page -------------------------------------------------------------------------------------


def _embedded_glb(page: str) -> bytes:
    match = re.search(r'src="data:model/gltf-binary;base64,([A-Za-z0-9+/=]+)"', page)
    assert match, "no GLB data URI in the page"
    return base64.b64decode(match.group(1))


def _glb_json(glb: bytes) -> dict:
    magic, version, _length = struct.unpack("<4sII", glb[:12])
    assert (magic, version) == (b"glTF", 2)
    n, kind = struct.unpack("<I4s", glb[12:20])
    assert kind == b"JSON"
    return json.loads(glb[20:20 + n])


def test_page_is_self_contained(study, tmp_path):
    page = write_report(study, tmp_path)["report"].read_text()
    viewer = report_html.viewer_script()
    assert page.count(viewer) == 1
    # outside the viewer's own code, no URL that a browser would fetch: every src/href is inline
    own = page.replace(viewer, "")
    assert not re.search(r'(src|href)\s*=\s*"(?!data:)', own)
    assert "<script src" not in own and "<link" not in own and "@import" not in own
    assert 'http-equiv="Content-Security-Policy"' in page


def test_page_lists_the_ranked_layouts_in_rank_order(study, tmp_path):
    page = write_report(study, tmp_path)["report"].read_text()
    table = page[page.index('<table id="ranked"'): page.index("</table>", page.index('<table id="ranked"'))]
    ids = [int(i) for i in re.findall(r'<tr data-layout="(\d+)"', table)]
    ranked = study.layouts[study.layouts["rank"].notna()].sort_values("rank")
    assert ids == ranked["layout_id"].tolist()
    # every rejected status appears in the collapsed rejected section with its count
    rejected = page[page.index('<details id="rejected">'):]
    for st, n in study.layouts.loc[study.layouts["status"] != status.OK, "status"].value_counts().items():
        assert f'data-status="{st}"><h3>{st} <span class=muted>({n})' in rejected


def test_report_top_caps_the_table_and_the_scene(bracket, rng, tmp_path):
    result = make_study(bracket, rng, n_layouts=60, report_top=5)
    page = write_report(result, tmp_path)["report"].read_text()
    table = page[page.index('<table id="ranked"'): page.index("</table>", page.index('<table id="ranked"'))]
    assert len(re.findall(r"<tr data-layout=", table)) == 5
    names = {m["name"] for m in _glb_json(_embedded_glb(page))["materials"]}
    assert sum(n.startswith("layout-") for n in names) == 5
    n_ranked = int(result.layouts["rank"].notna().sum())
    assert f"the top 5 of {n_ranked}" in page


def test_no_force_closure_says_so_with_reasons(bracket, rng, tmp_path):
    result = make_study(bracket, rng, closure=False)
    page = write_report(result, tmp_path)["report"].read_text()
    assert "No accessible force-closure layout found." in page
    top_status = result.layouts["status"].value_counts().index[0]
    verdict = page[page.index('id="verdict"'):page.index("</div>", page.index('id="verdict"'))]
    assert f"<strong>{top_status}</strong>" in verdict
    assert '<table id="ranked"' not in page


def test_user_strings_are_escaped(rng, tmp_path):
    part = part_from_mesh(bracket_mesh(), name="<b>x</b>.stl")
    result = make_study(part, rng)
    page = write_report(result, tmp_path)["report"].read_text()
    assert "<b>x</b>" not in page
    assert "&lt;b&gt;x&lt;/b&gt;.stl" in page
    assert "<script>alert(1)</script>" not in page  # the warning
    assert "&lt;edge &amp; corner&gt;" in page  # a reason
    # the embedded JSON holds no raw '<' that could end its script element
    data = page[page.index('id="fk-data">') + len('id="fk-data">'):]
    data = data[: data.index("</script>")]
    assert "<" not in data and ">" not in data
    assert json.loads(data)["units"] == "mm"


def test_part_file_with_markup_in_its_name(tmp_path, rng):
    path = tmp_path / HTML_FILE_NAME
    bracket_mesh().export(path)
    part = load_part(path)
    assert part.name == HTML_FILE_NAME
    page = write_report(make_study(part, rng), tmp_path / "out")["report"].read_text()
    assert "<img" not in page and "<b>" not in page
    assert '<span id="part-name">&lt;img src=x onerror=&quot;alert(1)&quot;&gt;&lt;b&gt;x.stl</span>' in page


# -- the 3-D scene ---------------------------------------------------------------------------------


def test_scene_colours_faces_and_gives_each_layout_its_materials(study):
    ranked = study.layouts[study.layouts["rank"].notna()].sort_values("rank")
    ids = ranked["layout_id"].tolist()
    info = scene_glb(study, ids, selected=ids[0])
    gltf = _glb_json(info.glb)
    materials = [m["name"] for m in gltf["materials"]]
    roles = study.contacts.groupby("layout_id")["role"].agg(lambda r: set(r.astype(str)))
    clamped = [i for i in ids if "clamp" in roles[i]]
    located = [i for i in ids if roles[i] - {"clamp"}]
    assert sorted(materials) == sorted(["part", *(f"layout-{i}" for i in located), *(f"clamps-{i}" for i in clamped),
                                        *(f"normals-{i}" for i in ids)])
    # only the selected layout starts visible; hidden ones are masked out by alpha 0
    for m in gltf["materials"]:
        if m["name"] != "part":
            assert m["alphaMode"] == "MASK"
            visible = m["name"].endswith(f"-{ids[0]}")
            assert m["pbrMetallicRoughness"]["baseColorFactor"][3] == (1.0 if visible else 0.0)
    # one node per contact for each layout's fixels and arrows
    m = study.config.contacts
    node_names = [n.get("name", "") for n in gltf["nodes"]]
    for i in ids[:3]:
        assert sum(re.fullmatch(f"(layout|clamps)-{i}-\\d+", n) is not None for n in node_names) == m
        assert sum(re.fullmatch(f"normals-{i}-\\d+", n) is not None for n in node_names) == m

    # the part's vertex colours: triangles of one face share a colour, different faces differ
    scene = trimesh.load(trimesh.util.wrap_as_stream(info.glb), file_type="glb", process=False)
    part = scene.geometry["part"]
    colors = np.asarray(part.visual.vertex_attributes["color"])[part.faces]
    assert (colors == colors[:, :1]).all()  # per triangle, one colour
    n_faces = len(study.faces.kind)
    palette = face_palette(n_faces)
    assert len({tuple(c) for c in palette}) == n_faces
    tri_colour = colors[:, 0]
    # match triangles back by centroid (the part's own triangles, its node turned to y-up)
    matrix, _ = scene.graph["part"]
    centres = trimesh.transform_points(part.triangles_center, _Y_UP_TO_Z_UP @ matrix)
    order = np.lexsort(np.round(centres, 6).T)
    source = study.part.mesh.triangles_center
    source_order = np.lexsort(np.round(source, 6).T)
    np.testing.assert_allclose(centres[order], source[source_order], atol=1e-4)
    expected = palette[np.asarray(study.faces.triangle_face)[source_order]]
    np.testing.assert_array_equal(tri_colour[order], expected)


def test_fixels_stand_on_their_contacts_along_the_outward_normal(study):
    lid = int(study.layouts["layout_id"].iloc[0])
    info = scene_glb(study, [lid], selected=lid)
    scene = trimesh.load(trimesh.util.wrap_as_stream(info.glb), file_type="glb", process=False)
    rows = study.contacts[study.contacts["layout_id"] == lid].sort_values("contact")
    clamp = (rows["role"] == "clamp").to_numpy()
    # locators are the nodes layout-<id>-k, clamps clamps-<id>-k, each in contact order
    names = np.where(clamp, [f"clamps-{lid}-{k}" for k in np.cumsum(clamp) - 1],
                     [f"layout-{lid}-{k}" for k in np.cumsum(~clamp) - 1])
    for name, row in zip(names, rows.itertuples(), strict=True):
        matrix, geom = scene.graph[str(name)]
        body = scene.geometry[geom].copy()
        body.apply_transform(_Y_UP_TO_Z_UP @ matrix)
        point = np.array([row.x, row.y, row.z])
        outward = -np.array([row.nx, row.ny, row.nz])
        heights = (body.vertices - point) @ outward
        # the tip touches the contact and the body goes out of the material
        assert heights.min() == pytest.approx(0.0, abs=1e-6 * study.part.diagonal)
        assert heights.max() == pytest.approx(study.config.fixel.length, rel=1e-6)
        assert np.linalg.norm(body.vertices[np.argmin(heights)] - point) < 1e-6 * study.part.diagonal + \
            study.config.fixel.tip_radius


def test_normal_arrows_start_at_their_contacts_and_point_into_the_part(study):
    """The scene's arrows are the assembly's (one builder): tail at the contact, inward, force-scaled."""
    lid = int(study.layouts["layout_id"].iloc[0])
    info = scene_glb(study, [lid], selected=lid)
    scene = trimesh.load(trimesh.util.wrap_as_stream(info.glb), file_type="glb", process=False)
    rows = study.contacts[study.contacts["layout_id"] == lid].sort_values("contact")
    forces = rows["normal_force"].to_numpy(dtype=float)
    full = study.part.diagonal * scene_module.ARROW_FRACTION
    for i, row in enumerate(rows.itertuples()):
        matrix, geom = scene.graph[f"normals-{lid}-{i}"]
        arrow = scene.geometry[geom].copy()
        arrow.apply_transform(_Y_UP_TO_Z_UP @ matrix)
        point = np.array([row.x, row.y, row.z])
        inward = np.array([row.nx, row.ny, row.nz])
        along = (arrow.vertices - point) @ inward
        radial = np.linalg.norm(arrow.vertices - point - along[:, None] * inward, axis=1)
        # proportional to the force, never shorter than MIN_ARROW_SCALE of the longest
        low = scene_module.MIN_ARROW_SCALE
        expected = full * (max(forces[i] / np.nanmax(forces), low) if np.isfinite(forces[i]) else low)
        assert along.min() == pytest.approx(0.0, abs=1e-6 * study.part.diagonal)
        assert along.max() == pytest.approx(expected, rel=1e-6)
        assert radial[np.argmax(along)] == pytest.approx(0.0, abs=1e-6 * study.part.diagonal)
        assert along[np.argmax(radial)] > 0.75 * expected  # the head is at the inner end


def test_huge_part_is_simplified_for_display_and_the_page_says_so(rng, tmp_path, monkeypatch):
    from fixturekit.report import scene

    mesh = trimesh.creation.icosphere(subdivisions=5, radius=20.0)  # 20480 triangles
    part = part_from_mesh(mesh, name="ball.stl")
    result = make_study(part, rng, n_layouts=10)
    monkeypatch.setattr(scene, "MAX_PART_TRIANGLES", 4000)
    monkeypatch.setattr(report_html, "scene_glb",
                        lambda *a, **k: scene.scene_glb(*a, **k, max_triangles=4000))
    page = write_report(result, tmp_path)["report"].read_text()
    gltf = _glb_json(_embedded_glb(page))
    part_mesh = next(m for m in gltf["meshes"] if m["name"] == "part")
    n_indices = gltf["accessors"][part_mesh["primitives"][0]["indices"]]["count"]
    assert 1000 < n_indices // 3 <= 4000
    assert f"of {len(mesh.faces)} triangles" in page


# -- the vendored viewer -----------------------------------------------------------------------------


def test_vendored_viewer_matches_its_checksums():
    sums = {}
    for line in (ASSETS / "SHA256SUMS").read_text().splitlines():
        digest, name = line.split()
        sums[name] = digest
    assert set(sums) == {"model-viewer-umd.min.js", "LICENSE-model-viewer.txt"}
    for name, digest in sums.items():
        assert hashlib.sha256((ASSETS / name).read_bytes()).hexdigest() == digest, name
    assert "Apache License" in (ASSETS / "LICENSE-model-viewer.txt").read_text()


def test_viewer_with_a_changed_byte_is_refused(tmp_path, monkeypatch):
    fake = tmp_path / "assets"
    fake.mkdir()
    data = bytearray((ASSETS / "model-viewer-umd.min.js").read_bytes())
    data[-2] ^= 1
    (fake / "model-viewer-umd.min.js").write_bytes(bytes(data))
    (fake / "SHA256SUMS").write_text((ASSETS / "SHA256SUMS").read_text())
    monkeypatch.setattr(report_html.resources, "files", lambda package: tmp_path)
    with pytest.raises(RuntimeError, match="does not match its checksum"):
        report_html.viewer_script()


def test_shared_assets_folder(study, tmp_path):
    assets = tmp_path / "batch" / "assets"
    paths = write_report(study, tmp_path / "batch" / "part-1", assets=assets)
    page = paths["report"].read_text()
    assert '<script src="../assets/model-viewer-umd.min.js"></script>' in page
    assert (assets / "model-viewer-umd.min.js").read_bytes() == (ASSETS / "model-viewer-umd.min.js").read_bytes()
    assert len(page) < len(report_html.viewer_script())


def test_bad_arguments_are_named(study, tmp_path):
    with pytest.raises(ValueError, match="assets must be 'inline' or a folder path"):
        write_report(study, tmp_path, assets="")
    with pytest.raises(ValueError, match="result must be a StudyResult; it lacks"):
        write_report(SimpleNamespace(part=study.part), tmp_path)


# -- the real pipeline --------------------------------------------------------------------------------


def test_run_study_on_a_box_writes_a_report(tmp_path):
    from fixturekit.study import pipeline as study_module

    path = tmp_path / "block.stl"
    trimesh.creation.box([40.0, 30.0, 20.0]).export(path)
    config = StudyConfig().replace(max_layouts=300, max_seconds=20.0, refine_rounds=0, scheme="free")
    result = study_module.run_study(path, config)
    paths = write_report(result, tmp_path / "out")
    layouts = read_layouts(paths["layouts"])
    kept = result.layouts[written_layouts(result.layouts, result.config.ranking.report_top)].reset_index(drop=True)
    pd.testing.assert_frame_equal(layouts[list(LAYOUT_COLUMNS)], kept[list(LAYOUT_COLUMNS)].astype(LAYOUT_COLUMNS),
                                  check_exact=False, rtol=5e-6, atol=1e-12)
    contacts = read_contacts(paths["contacts"])
    assert len(contacts) == len(layouts) * result.config.contacts
    page = paths["report"].read_text()
    assert "block.stl" in page
    ranked = layouts[layouts["rank"].notna()].sort_values("rank").head(result.config.ranking.report_top)
    ids = [int(i) for i in re.findall(r'<tr data-layout="(\d+)" tabindex=0', page)]
    assert ids == ranked["layout_id"].tolist()
    # the page says why the search stopped, as summary.json does, and plots its progress
    search = json.loads(paths["summary"].read_text())["search"]
    stop = re.search(r'<p id="search-stop">(.*?)</p>', page, flags=re.S).group(1)
    assert f"<strong>{search['stop']}</strong>" in stop and search["stop_reason"] in stop
    assert 'id="search-history"' in page and "best p against layouts evaluated" in page


def test_best_p_history_is_a_falling_step_line():
    svg = plots.best_p_history([(10, None), (20, 0.5), (40, 0.05), (80, 0.0)])
    d = re.search(r'<path d="([^"]+)"', svg).group(1)
    ys = [float(v) for v in re.findall(r"V([0-9.]+)", d)]
    assert ys == sorted(ys)  # p only falls, so the line only goes down the page (y grows)
    assert "1e-6" in svg  # p = 0 is drawn at the floor of the log scale
    assert "no accessible" in plots.best_p_history([(5, None)])


# -- charts ------------------------------------------------------------------------------------------


def test_p_histogram_counts_every_layout_and_splits_at_one(rng):
    from fixturekit.report import plots

    p = np.concatenate([rng.uniform(0.0, 1.0, 37), rng.uniform(1.0, 30.0, 23), [np.nan, 1.0]])
    svg = plots.p_histogram(p)
    bars = re.findall(r'fill="(#[0-9a-f]{6})"><title>p (?:in )?([^<]*): (\d+)</title>', svg)
    assert sum(int(n) for _, _, n in bars) == np.isfinite(p).sum()
    green = sum(int(n) for colour, _, n in bars if colour == plots._GOOD)
    assert green == int((p < 1.0).sum())  # p = 1 itself is not force closure
    assert bars[-1][1] == "&gt; 3" and int(bars[-1][2]) == int((p > 3).sum())  # the overflow bar
    assert ">p = 1</text>" in svg


def test_p_histogram_keeps_its_resolution_below_one_when_p_has_a_long_tail():
    """With p up to 800 the range stops at 3: bars 1/8 wide, the tail in one '> 3' bar."""
    from fixturekit.report import plots

    closed = np.array([0.05, 0.1, 0.2, 0.3, 0.3, 0.45, 0.6, 0.61, 0.9, 0.99])
    p = np.concatenate([closed, [1.0, 1.2, 2.9, 3.0], np.linspace(10.0, 800.0, 30)])
    svg = plots.p_histogram(p)
    bars = re.findall(r'fill="(#[0-9a-f]{6})"><title>p (?:in )?([^<]*): (\d+)</title>', svg)
    got = {span: int(n) for _, span, n in bars}
    edges = np.arange(25) / 8
    counts, _ = np.histogram(p[p <= 3], bins=edges)
    expected = {f"{lo:.3g}–{up:.3g}": int(c) for lo, up, c in zip(edges[:-1], edges[1:], counts, strict=True) if c}
    expected["&gt; 3"] = 30
    assert got == expected
    assert max(n for span, n in got.items() if span != "&gt; 3") < len(closed)  # p < 1 spread over bars
    assert sum(int(n) for colour, _, n in bars if colour == plots._GOOD) == len(closed)
    assert 'class="tick overflow">&gt; 3</text>' in svg


def test_bar_chart_labels_are_escaped_and_counts_exact():
    from fixturekit.report import plots

    svg = plots.bar_chart(["<a>", "b&c"], [3, 12], title="t<")
    assert re.findall(r"<title>([^<]*): (\d+)</title>", svg) == [("&lt;a&gt;", "3"), ("b&amp;c", "12")]
    assert "<a>" not in svg
    assert plots._axis(25) == (25.0, 5.0) and plots._axis(28) == (30.0, 10.0) and plots._axis(3) == (3.0, 1.0)


def test_the_best_layout_is_exported_as_a_fixture_assembly(tmp_path, parts_dir):
    """fixture-best.glb/.stl: the part plus the rank-1 fixels, each tip on its contact."""
    import trimesh

    from fixturekit import StudyConfig, run_study
    from fixturekit.report import FIXTURE_FILES, write_report

    # what is checked is rank 1's assembly: 2 layouts refined and 5 analysed (8 and 50 by default)
    result = run_study(parts_dir / "ingot.stl", StudyConfig().replace(max_layouts=1500, scheme="free", refine_top=2,
                                                                      analysis_top=5))
    paths = write_report(result, tmp_path / "out")
    assert {paths["fixture_glb"].name, paths["fixture_stl"].name} == set(FIXTURE_FILES.values())
    scene = trimesh.load(paths["fixture_glb"])
    best = result.layout_contacts(int(result.best["layout_id"]))
    fixels = [scene.dump(concatenate=False)[i] for i, name in enumerate(scene.geometry) if name.startswith("fixel")]
    assert len(fixels) == len(best)
    tips = best[["x", "y", "z"]].to_numpy()
    # each contact touches one fixel (its tip) and the fixels stand outside the part
    for fixel in fixels:
        _, dist, _ = fixel.nearest.on_surface(tips)
        assert dist.min() <= 1e-3 * result.part.diagonal
        assert result.part.mesh.contains(fixel.vertices[::7]).mean() < 0.05
    stl = trimesh.load_mesh(paths["fixture_stl"])
    # one mesh for CAD: the part's triangles plus the fixels' (which reach out beyond the part)
    assert len(stl.faces) > len(result.part.mesh.faces) + 100 * len(fixels)
    assert np.all(stl.bounds[0] <= result.part.mesh.bounds[0] + 1e-6)
    assert np.all(stl.bounds[1] >= result.part.mesh.bounds[1] - 1e-6)
    assert np.any(np.abs(stl.bounds - result.part.mesh.bounds) > 0.1 * result.part.diagonal)
    # a study with no ranked layout writes no (stale) assembly
    none = run_study(parts_dir / "ingot.stl", StudyConfig().replace(max_layouts=200, mu=0.0, contacts=3, scheme="free"))
    out = write_report(none, tmp_path / "out")
    assert "fixture_glb" not in out and not (tmp_path / "out" / "fixture-best.glb").exists()


# -- lean CSVs and the report unit (issue 21) --------------------------------------------------------

_FLOAT = re.compile(r"^-?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$")


def _significant_digits(token: str) -> int:
    mantissa = token.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
    return len(mantissa.rstrip("0")) if "." in token.split("e")[0] else len(mantissa.rstrip("0") or "0")


def test_csvs_are_lean_with_fixed_precision_and_no_repeated_column(bracket, rng, tmp_path):
    study = make_study(bracket, rng, n_layouts=400, report_top=20)
    paths = write_report(study, tmp_path / "lean")
    layouts = read_layouts(paths["layouts"])
    ranked = study.layouts["rank"].notna()
    rejected = study.layouts.loc[~ranked, "status"].value_counts()
    expected = min(int(ranked.sum()), 20) + int(rejected.clip(upper=100).sum())
    assert len(layouts) == expected < len(study.layouts)
    summary = json.loads(paths["summary"].read_text())
    assert summary["written"] == {"layouts": expected, "layouts_evaluated": len(study.layouts), "all_layouts": False}
    assert set(read_contacts(paths["contacts"])["layout_id"]) == set(layouts["layout_id"])
    # one reason column; every float has at most 6 significant digits (17 in the columns a fixture is
    # rebuilt from: tables.EXACT_COLUMNS), and no -0
    header = paths["layouts"].read_text().splitlines()[0].split(",")
    assert "reason" in header and "closure_reason" not in header
    for name in ("layouts", "contacts", "faces"):
        floats = {FLOAT_DIGITS: [], EXACT_DIGITS: []}
        for row in csv.DictReader(paths[name].read_text().splitlines()):
            for col, cell in row.items():
                digits = EXACT_DIGITS if col in EXACT_COLUMNS[name] else FLOAT_DIGITS
                floats[digits] += [c for c in cell.split() if _FLOAT.match(c)]
        for digits, tokens in floats.items():
            assert not tokens or max(_significant_digits(c) for c in tokens) <= digits, name
            assert not [c for c in tokens if re.fullmatch(r"-0(\.0*)?(e[-+]?\d+)?", c)], name
        assert floats[FLOAT_DIGITS], name
    # everything on request
    every = write_report(study, tmp_path / "all", all_layouts=True)
    assert len(read_layouts(every["layouts"])) == len(study.layouts)


def test_a_long_table_reads_back_without_a_dtype_warning(tmp_path):
    """Nullable booleans (the fixture analysis of a few layouts) are written 1 / 0 / empty: pandas
    reads one dtype however many chunks a long file takes (pytest turns warnings into errors)."""
    from fixturekit.report.writers import write_table

    n = 300_000
    table = pd.DataFrame({"layout_id": np.arange(n),
                          "deterministic": pd.array([pd.NA] * (n - 10) + [True, False] * 5, dtype="boolean"),
                          "locating_rank": pd.array([pd.NA] * (n - 10) + [6] * 10, dtype="Int64"),
                          # -0.0, an LP bound's float noise, rounding noise beside a value of 2.5
                          "p": np.r_[np.full(n - 4, np.nan), -0.0, 1.0000000100000002e-08, -6.4e-15, 2.5]})
    path = write_table(table, tmp_path / "long.csv", {})
    back = pd.read_csv(path)
    assert back["deterministic"].dropna().tolist() == [1, 0] * 5
    assert path.read_text().splitlines()[-4:] == [f"{n - 4},1,6,0", f"{n - 3},0,6,1e-08", f"{n - 2},1,6,0",
                                                  f"{n - 1},0,6,2.5"]


def test_lengths_are_in_the_report_unit_and_contacts_read_back_onto_the_part(tmp_path):
    """A part in metres, reported in mm (the default): every length in the files and the page is
    mm, summary.json records both units, and contacts.csv read back (check, seeds) lands on the part."""
    from fixturekit.study.check import check_layouts_given, read_contacts_csv

    mesh = bracket_mesh()
    mesh.apply_scale(1e-3)
    path = tmp_path / "bracket_m.stl"
    mesh.export(path)
    # the default 3-2-1 study, cheaper: one set-up pose, no refinement, no hardware build
    config = FIXTURE_QUICK.replace(units="m", max_layouts=300, refine_top=0)
    result = run_study(path, config)
    paths = write_report(result, tmp_path / "out")
    summary = json.loads(paths["summary"].read_text())
    assert summary["units"] == "m" and summary["report_units"] == "mm"
    assert summary["part"]["extents"] == pytest.approx([60.0, 40.0, 40.0])
    assert summary["part"]["area"] == pytest.approx(result.part.area * 1e6)
    assert summary["best"]["min_clearance"] == pytest.approx(result.summary["best"]["min_clearance"] * 1e3)
    assert summary["config"]["units"] == "m"  # the configuration stays the study's, to run again
    layouts = read_layouts(paths["layouts"]).set_index("layout_id")
    mine = result.layouts.set_index("layout_id").loc[layouts.index]
    assert np.allclose(layouts["min_clearance"], mine["min_clearance"] * 1e3, rtol=5e-6, equal_nan=True)
    assert np.allclose(layouts["p"], mine["p"], rtol=5e-6, equal_nan=True)  # no unit
    faces = read_faces(paths["faces"])
    assert np.allclose(faces["area"], result.faces_table["area"] * 1e6, rtol=5e-6)
    page = paths["report"].read_text()
    assert "60 × 40 × 40 mm" in page
    # contacts.csv is in mm; read for the part in metres it is where the study put it
    back = read_contacts_csv(paths["contacts"], units="m")
    written = result.contacts[result.contacts["layout_id"].isin(back["layout_id"])]
    assert np.allclose(back[["x", "y", "z"]], written[["x", "y", "z"]], rtol=5e-6, atol=1e-9)
    best = back[back["layout_id"] == summary["best"]["layout_id"]]
    again = check_layouts_given(path, best, config)
    assert again.layouts["status"].iloc[0] == "OK"
    # in inches on request: the same contacts, divided by 25.4
    inch = result.config.replace(**{"report.units": "in"})
    paths_in = write_report(dataclasses.replace(result, config=inch), tmp_path / "in")
    in_contacts = read_contacts(paths_in["contacts"])
    assert json.loads(paths_in["summary"].read_text())["report_units"] == "in"
    assert np.allclose(in_contacts[["x", "y", "z"]], written[["x", "y", "z"]] * 1000 / 25.4, rtol=5e-6, atol=1e-9)
def test_page_code_lives_in_asset_files_and_every_page_starts_with_the_base_css(study, tmp_path):
    """CSS, JS and the page skeletons are files in report/assets/ (not Python strings), and
    style.BASE_CSS styles each page that claims it: report.html, index.html and sweep.html."""
    import pandas as pd

    from fixturekit.report import style
    from fixturekit.report.batch_page import index_html
    from fixturekit.report.sweep_page import sweep_html

    source = Path(style.__file__).parent
    for module in ("html.py", "style.py", "batch_page.py", "sweep_page.py"):
        text = (source / module).read_text(encoding="utf-8")
        assert "{font" not in text and "function (" not in text and "<!doctype" not in text.lower(), module
    for name in ("base.css", "report.css", "report.js", "sweep.css", "report.html", "batch.html", "sweep.html"):
        assert (source / "assets" / name).is_file(), name
    report = write_report(study, tmp_path / "r")["report"].read_text(encoding="utf-8")
    empty = pd.DataFrame(columns=["part", "status", "report", "best_p", "best_layout_id", "faces", "candidates",
                                  "layouts", "force_closure", "ranked", "seconds", "cached", "error", "variant"])
    pages = {"report": report, "index": index_html(empty, {}), "sweep": sweep_html(empty, [], part="p")}
    for name, text in pages.items():
        css = re.search(r"<style>(.*?)</style>", text, re.S).group(1)
        assert css.startswith(style.BASE_CSS), name


def test_fixels_are_coloured_by_role_as_freecad_colours_them(study):
    """Issue 21 point 11: locators and clamps get FreeCAD's colours; the force arrows a third one."""
    from fixturekit.freecad import installer

    text = (Path(installer.__file__).parent / "mod" / "fixturekit_freecad.py").read_text(encoding="utf-8")
    freecad = {name: tuple(round(255 * float(v)) for v in re.search(name + r" = \(([^)]*)\)", text).group(1).split(","))
               for name in ("LOCATOR_COLOUR", "CLAMP_COLOUR")}
    assert scene_module.LOCATOR_RGBA[:3] == freecad["LOCATOR_COLOUR"]
    assert scene_module.CLAMP_RGBA[:3] == freecad["CLAMP_COLOUR"]
    lid = next(int(i) for i, r in study.contacts.groupby("layout_id")["role"] if {"clamp", "locator"} <= set(r))
    gltf = _glb_json(scene_glb(study, [lid], selected=lid).glb)
    colour = {m["name"]: tuple(round(255 * c) for c in m["pbrMetallicRoughness"]["baseColorFactor"][:3])
              for m in gltf["materials"]}
    assert colour[f"layout-{lid}"] == freecad["LOCATOR_COLOUR"] and colour[f"clamps-{lid}"] == freecad["CLAMP_COLOUR"]
    assert colour[f"normals-{lid}"] == scene_module.ARROW_RGBA[:3]
    assert len({colour[f"layout-{lid}"], colour[f"clamps-{lid}"], colour[f"normals-{lid}"]}) == 3


def test_the_history_chart_keeps_its_last_label_inside():
    """Issue 21 point 11: "20000" at the end of the x axis ends at the axis, inside the picture."""
    svg = plots.best_p_history([(0, None), (5000, 0.5), (20000, 0.05)])
    last = re.findall(r'<text x="([0-9.]+)"[^>]*text-anchor="(\w+)"[^>]*class="tick">([^<]*)</text>', svg)[-1]
    assert last[2] == "20000" and last[1] == "end"


def test_a_built_fixture_writes_its_cad_solids_and_a_rerun_without_one_removes_them(study, tmp_path):
    """fixture-solids.json (what the FreeCAD workbench builds) is the shop's solids, and goes away
    when a rerun in the same folder built no fixture (the workbench must not show an old one)."""
    from test_hardware import NORMALS, PART_POINTS, PRELOAD, ROLES, SETUP

    from fixturekit.hardware.assembly import fixture_solids
    from fixturekit.hardware.catalog import load_catalog
    from fixturekit.hardware.realise import realise_contacts
    from fixturekit.hardware.shop import bom_table, fixture_table

    points = PART_POINTS @ SETUP[:3, :3].T + SETUP[:3, 3]
    r = realise_contacts(points, NORMALS, ROLES, PRELOAD, load_catalog())
    solids = fixture_solids(r, SETUP)
    shop = {"fixture": fixture_table(r), "bom": bom_table(r), "setup_html": "<html></html>", "solids": solids}
    paths = write_report(dataclasses.replace(study, shop=shop), tmp_path)
    assert paths["solids"] == tmp_path / "fixture-solids.json"
    assert json.loads(paths["solids"].read_text()) == solids
    assert paths["solids"].stat().st_mode & 0o777 == paths["layouts"].stat().st_mode & 0o777
    assert "solids" not in write_report(study, tmp_path) and not (tmp_path / "fixture-solids.json").exists()


def test_the_details_panel_reads_a_rounding_zero_as_zero():
    # a coordinate that is 0 but for the set-up's turn (5.6e-14) is shown as 0; real ones keep their digits
    ranked = pd.DataFrame([{"layout_id": 3, "rank": 1, "status": "OK", "category": "d", "reason": "", "p": 0.2,
                            "safety_factor": 5.0, "sigma": 0.1, "accessibility": 1.0, "min_clearance": 1.0,
                            "wrench_rank": 6, "residual": 0.0, "faces": "0;1"}])
    contacts = pd.DataFrame([{"layout_id": 3, "contact": k, "role": "locator", "face_id": 0, "x": x, "y": 12.5,
                              "z": -3e-15, "nx": 1e-17, "ny": 0.0, "nz": 1.0, "normal_force": 1.0, "xi_bound": 1.0}
                             for k, x in enumerate([5.6e-14, 40.0, 1e-6])])
    rows = report_html._layout_details(ranked, contacts)["3"]["contacts"]
    assert [r[3] for r in rows] == [0.0, 40.0, 1e-6] and {r[5] for r in rows} == {0.0} and rows[0][6] == 0.0


def test_the_verdict_box_is_amber_for_a_fixture_that_cannot_be_built_or_locates_poorly():
    """Green only for a part located, held and built; red where it is not located or not held."""
    from fixturekit.report.html import verdict_class

    built = ("Locates the part (3-2-1 on faces 2, 1, 0); holds the 13 load cases with 3 clamps, 284 N in total; "
             "position error 0.466 mm for +/-0.104 mm locators; force closure p = 0.259. Built from "
             "default_catalog.toml: 9 elements on the baseplate grid (setup.html, fixture.csv, bom.csv).")
    assert verdict_class(built) == "good"
    assert verdict_class(built.split(" Built from")[0]) == "good"          # no catalogue: no build asked
    unbuilt = built.split(" Built from")[0] + " Not buildable from default_catalog.toml: its contacts are off the grid."
    assert verdict_class(unbuilt) == "mixed"
    assert verdict_class(built.replace("Locates the part (", "Locates the part poorly (")) == "mixed"
    assert verdict_class("Does not locate the part (3-2-1 on faces 0, 2, 5: locator rank 5); ...") == "bad"
    assert verdict_class(built.replace("holds the 13 load cases", "does not hold the 13 load cases")) == "bad"
    assert verdict_class("No fixture found: no layout is accessible and force closure") == "bad"
