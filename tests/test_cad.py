"""STEP and IGES parts (cascadio): B-rep faces, units, tessellation, bad files, meshes with face ids.

The CAD files are written by ``parts/make_cad_parts.py`` (OpenCASCADE), so every face's kind,
axis and radius is known by construction; see that script's notes for what each file holds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from configs import FIXTURE_QUICK, FIXTURE_QUICK_SETS

import fixturekit as fk
from fixturekit import cli
from fixturekit.config import CadConfig
from fixturekit.geometry.faces import faces_from_ids
from fixturekit.io.cad import file_length_unit
from fixturekit.report import read_contacts, read_faces

CAD = Path(__file__).resolve().parent / "data" / "cad"
BAD = sorted((CAD / "bad").iterdir())

#: the block (parts/block_pocket_holes.*): B-rep face id -> kind, as OpenCASCADE wrote it
BLOCK_KINDS = {"planar": 11, "cylindrical": 4}
#: kinds.step / kinds.igs: kind of each B-rep face, in id order (see make_cad_parts.py)
KINDS_ORDER = ["cylindrical", "conical", "toroidal", "planar", "planar", "spherical", "other", "planar",
               "planar"]


@pytest.fixture(scope="module")
def block_step(parts_dir):
    return fk.load_part(parts_dir / "block_pocket_holes.step")


def _faces(path, **kw):
    part = fk.load_part(path, **kw)
    return part, fk.segment_faces(part)


# -- faces and kinds ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["kinds.step", "kinds.igs"])
def test_every_surface_kind_comes_from_the_brep(name):
    part, faces = _faces(CAD / name)
    assert faces.from_cad
    assert list(faces.kind) == KINDS_ORDER
    assert part.n_bodies == 3 and part.watertight
    assert part.file_units == "mm"
    # exact parameters from the primitives, not a fit
    cyl, cone, torus, sphere = 0, 1, 2, 5
    assert faces.radius[cyl] == pytest.approx(20.0, abs=1e-6)
    np.testing.assert_allclose(np.abs(faces.axis[cyl]), [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(faces.axis_point[cyl][:2], [0, 0], atol=1e-6)
    assert faces.half_angle_deg[cone] == pytest.approx(45.0, abs=1e-6)
    np.testing.assert_allclose(faces.axis_point[cone], [0, 0, -18], atol=1e-6)   # the apex
    np.testing.assert_allclose(faces.axis[cone], [0, 0, 1], atol=1e-9)          # apex -> face
    assert faces.radius[torus] == pytest.approx(16.0, abs=1e-6)
    assert faces.minor_radius[torus] == pytest.approx(4.0, abs=1e-6)
    np.testing.assert_allclose(faces.axis_point[torus], [0, 0, 36], atol=1e-6)
    assert faces.radius[sphere] == pytest.approx(10.0, abs=1e-6)
    np.testing.assert_allclose(faces.axis_point[sphere], [60, 0, 20], atol=1e-6)
    # planar normals are OUTWARD: the cylinder's bottom (face 3) down, its top (4) up
    np.testing.assert_allclose(faces.normal[3], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(faces.normal[4], [0, 0, 1], atol=1e-9)
    assert np.isnan(faces.fit_rms[6])  # the B-spline face has no analytic surface


@pytest.mark.parametrize("name", ["kinds.step", "kinds.igs"])
def test_face_ids_survive_welding_and_repair(name):
    """Every triangle still lies on its own B-rep face's surface after welding, the dropping of
    degenerate triangles and the winding repair: fit_rms is the tessellation's deviation."""
    part, faces = _faces(CAD / name)
    assert any("degenerate" in r for r in part.repairs)  # the sphere's poles: triangles were dropped
    assert len(part.face_ids) == part.n_triangles
    analytic = faces.kind != "other"
    tol = CadConfig().linear_rtol * part.diagonal
    assert (faces.fit_rms[analytic] <= tol).all(), faces.fit_rms
    assert faces.area.sum() == pytest.approx(part.area)


def test_assembly_instances_are_placed_bodies_with_their_own_face_ids():
    part, faces = _faces(CAD / "assembly.step")
    assert part.n_bodies == 2 and len(faces) == 14 and part.watertight
    assert list(faces.kind[:7]) == list(faces.kind[7:])  # one part, twice: ids 0-6 then 7-13
    holes = np.flatnonzero(faces.kind == "cylindrical")
    assert list(holes) == [6, 13]
    np.testing.assert_allclose(faces.axis_point[6], [120, 15, 5], atol=1e-6)     # moved by (100, 0, 0)
    np.testing.assert_allclose(faces.axis_point[13], [20, -5, 65], atol=1e-6)    # turned about x, lifted
    np.testing.assert_allclose(np.abs(faces.axis[13]), [0, 1, 0], atol=1e-9)
    # the surfaces moved with the triangles
    assert (faces.fit_rms <= CadConfig().linear_rtol * part.diagonal).all()


def test_block_step_has_the_faces_of_the_file(block_step):
    faces = fk.segment_faces(block_step)
    assert {k: v for k, v in faces.counts().items() if v} == BLOCK_KINDS
    assert len(faces) == 15
    radii = faces.radius[faces.kind == "cylindrical"]
    np.testing.assert_allclose(radii, 4.0, atol=1e-9)
    axes = faces.axis[faces.kind == "cylindrical"]
    np.testing.assert_allclose(np.abs(axes), np.tile([0, 0, 1], (4, 1)), atol=1e-9)
    hole_xy = np.sort(np.round(faces.axis_point[faces.kind == "cylindrical"][:, :2], 6), axis=0)
    np.testing.assert_allclose(hole_xy, [[10, 10], [10, 10], [70, 50], [70, 50]])
    assert block_step.watertight and block_step.n_bodies == 1
    assert block_step.volume == pytest.approx(80 * 60 * 30 - 40 * 30 * 15 - 4 * np.pi * 16 * 30, rel=2e-3)
    table = faces.table()
    assert (table["cad_face_id"] == table["face_id"]).all()


def test_ap203_ap214_and_iges_give_the_same_faces(parts_dir):
    reference = fk.segment_faces(fk.load_part(parts_dir / "block_pocket_holes.step"))  # AP214
    for name in ("block_ap203.step", "block.igs", "block_inch.step"):
        faces = fk.segment_faces(fk.load_part(CAD / name))
        assert list(faces.kind) == list(reference.kind), name
        np.testing.assert_allclose(faces.area, reference.area, rtol=1e-6, err_msg=name)
        np.testing.assert_allclose(faces.centroid, reference.centroid, atol=1e-4, err_msg=name)
        np.testing.assert_allclose(faces.radius, reference.radius, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(faces.normal, reference.normal, atol=1e-9, err_msg=name)


def test_schemas_are_what_the_files_say(parts_dir):
    assert b"CONFIG_CONTROL_DESIGN" in (CAD / "block_ap203.step").read_bytes()     # AP203
    assert b"AUTOMOTIVE_DESIGN" in (parts_dir / "block_pocket_holes.step").read_bytes()  # AP214


# -- units and tessellation ----------------------------------------------------------------------

def test_units_come_from_the_file_and_output_is_in_the_units_asked_for():
    assert file_length_unit((CAD / "block_inch.step").read_bytes(), "step") == "in"
    assert file_length_unit((CAD / "block_ap203.step").read_bytes(), "step") == "mm"
    assert file_length_unit((CAD / "block.igs").read_bytes(), "iges") == "mm"
    in_mm = fk.load_part(CAD / "block_inch.step")
    assert in_mm.file_units == "in" and in_mm.units == "mm"
    np.testing.assert_allclose(in_mm.extents, [80, 60, 30], atol=1e-5)
    in_inches = fk.load_part(CAD / "block_ap203.step", units="in")
    np.testing.assert_allclose(in_inches.extents, np.array([80, 60, 30]) / 25.4, atol=1e-6)
    faces = fk.segment_faces(in_inches)
    np.testing.assert_allclose(faces.radius[faces.kind == "cylindrical"], 4 / 25.4, atol=1e-8)
    in_metres = fk.load_part(CAD / "block.igs", units="m")
    np.testing.assert_allclose(in_metres.extents, [0.08, 0.06, 0.03], atol=1e-9)
    summary = in_mm.summary()
    assert summary["units"] == "mm" and summary["file_units"] == "in" and summary["faces_from"] == "brep"


def test_tessellation_is_relative_to_the_part_and_configurable(parts_dir):
    coarse = fk.load_part(parts_dir / "block_pocket_holes.step", cad=CadConfig(linear_rtol=1e-2, angular_deg=60))
    fine = fk.load_part(parts_dir / "block_pocket_holes.step", cad=CadConfig(linear_rtol=1e-4, angular_deg=5))
    assert fine.n_triangles > 3 * coarse.n_triangles
    for part in (coarse, fine):
        faces = fk.segment_faces(part)
        assert {k: v for k, v in faces.counts().items() if v} == BLOCK_KINDS
        assert part.watertight
    # the same relative setting gives the same triangles at any scale: inch and mm files alike
    inch = fk.load_part(CAD / "block_inch.step")
    assert inch.n_triangles == fk.load_part(parts_dir / "block_pocket_holes.step").n_triangles
    with pytest.raises(fk.ConfigError, match=r"cad\.linear_rtol"):
        CadConfig(linear_rtol=0.5)
    config = fk.StudyConfig().replace(**{"cad.linear_rtol": 1e-3})
    assert config.cad.linear_rtol == 1e-3


def test_loading_is_deterministic(parts_dir):
    a = fk.load_part(parts_dir / "block_pocket_holes.step")
    b = fk.load_part(parts_dir / "block_pocket_holes.step")
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.face_ids, b.face_ids)


# -- bad files -----------------------------------------------------------------------------------

@pytest.mark.parametrize("path", BAD, ids=[p.name for p in BAD])
def test_malformed_files_are_one_line_part_errors(path):
    with pytest.raises(fk.PartError) as info:
        fk.load_part(path)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message


@pytest.mark.parametrize("path", BAD, ids=[p.name for p in BAD])
def test_malformed_files_exit_2_with_one_line(path, tmp_path, capfd):
    code = cli.main(["study", str(path), "--out", str(tmp_path / "out"), "-q"])
    out, err = capfd.readouterr()
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], err
    assert not (tmp_path / "out").exists()


def test_the_kernel_prints_nothing(capfd):
    fk.load_part(CAD / "kinds.igs")  # OpenCASCADE's IGES reader talks on the process's stdout
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# -- meshes with face ids ------------------------------------------------------------------------

def _mesh_with_ids(part, tmp_path, *, flip_every=0, ascii=False):
    """The part's mesh as STL (optionally with every k-th triangle's winding reversed) and its
    face ids, one per line."""
    faces = np.array(part.mesh.faces)
    if flip_every:
        faces[::flip_every] = faces[::flip_every, ::-1]
    mesh = trimesh.Trimesh(part.mesh.vertices, faces, process=False)
    stl = tmp_path / "part.stl"
    if ascii:
        stl.write_text(trimesh.exchange.stl.export_stl_ascii(mesh))
    else:
        stl.write_bytes(trimesh.exchange.stl.export_stl(mesh))
    ids = tmp_path / "part.ids"
    ids.write_text("\n".join(str(i) for i in part.face_ids) + "\n")
    return stl, ids


@pytest.mark.parametrize("ascii", [False, True], ids=["binary", "ascii"])
def test_mesh_with_face_ids_gets_those_faces(block_step, tmp_path, ascii):
    stl, ids = _mesh_with_ids(block_step, tmp_path, flip_every=7, ascii=ascii)
    mesh_part = fk.load_part(stl, face_ids=ids)
    assert any("winding" in w for w in mesh_part.warnings)  # the flipped triangles were repaired
    faces = fk.segment_faces(mesh_part)
    reference = fk.segment_faces(block_step)
    assert faces.from_cad and mesh_part.summary()["faces_from"] == "face_ids"
    np.testing.assert_array_equal(faces.triangle_face, reference.triangle_face)
    assert list(faces.kind) == list(reference.kind)  # classified by fitting, face by face
    np.testing.assert_allclose(faces.area, reference.area, rtol=1e-5)
    cyl = faces.kind == "cylindrical"
    np.testing.assert_allclose(faces.radius[cyl], 4.0, rtol=2e-3)
    # without the ids the same mesh is segmented: the ids are what made the faces
    assert not fk.segment_faces(fk.load_part(stl)).from_cad


def test_face_ids_need_not_be_contiguous(block_step, tmp_path):
    stl, _ = _mesh_with_ids(block_step, tmp_path)
    ids = np.asarray(block_step.face_ids) * 2 + 1  # FreeCAD numbers faces from 1, here sparse too
    faces = faces_from_ids(fk.load_part(stl, face_ids=ids))
    assert len(faces) == 2 * 15
    assert (faces.n_triangles[::2] == 0).all() and (faces.area[::2] == 0).all()
    assert (faces.n_triangles[1::2] > 0).all()
    # the empty faces get no candidates and the study runs on the others
    result = fk.run_study(fk.load_part(stl, face_ids=ids), FIXTURE_QUICK.replace(**{"fixture.analysis_top": 5}))
    assert (result.candidates.per_face()[::2] == 0).all() and result.best is not None
    assert set(np.unique(result.contacts["face_id"])) <= set(range(1, 30, 2))


@pytest.mark.parametrize(("text", "match"), [("1 2 x", "must be integers"), ("1 2 3", "face ids for the"),
                                             ("0 " * 619 + "-1", "must be >= 0")])
def test_bad_face_id_files_are_part_errors(block_step, tmp_path, text, match):
    stl, _ = _mesh_with_ids(block_step, tmp_path)
    bad = tmp_path / "bad.ids"
    bad.write_text(text)
    with pytest.raises(fk.PartError, match=match):
        fk.load_part(stl, face_ids=bad)


def test_face_ids_are_refused_where_they_cannot_follow_the_triangles(parts_dir, block_step, tmp_path):
    with pytest.raises(fk.ConfigError, match="carries its own"):
        fk.load_part(parts_dir / "block_pocket_holes.step", face_ids=[0, 1])
    obj = tmp_path / "part.obj"
    obj.write_text(trimesh.exchange.obj.export_obj(block_step.mesh))
    with pytest.raises(fk.ConfigError, match="triangle order"):
        fk.load_part(obj, face_ids=block_step.face_ids)


# -- studies -------------------------------------------------------------------------------------

def test_stl_and_step_of_one_part_give_comparable_best_p(parts_dir):
    """The same block as a mesh (segmented, 32-gon holes) and as a B-rep (tessellated, its own
    faces). With 4 fixels the refined search centres both perfectly (p = 0), so 3 fixels, whose
    best p is not trivial, are compared too."""
    for contacts, p_max, rel in ((4, 0.05, None), (3, 0.5, 0.1)):
        # the grasp problem: p compared; the fixture analysis does not touch p: off; a quarter of
        # the default layout budget finds the same best p on both
        config = fk.StudyConfig(contacts=contacts).replace(scheme="free", analysis_top=0, max_layouts=5000)
        stl = fk.run_study(parts_dir / "block_pocket_holes.stl", config)
        step = fk.run_study(parts_dir / "block_pocket_holes.step", config)
        assert stl.best is not None and step.best is not None
        p_stl, p_step = float(stl.best["p"]), float(step.best["p"])
        assert p_stl < p_max and p_step < p_max, (contacts, p_stl, p_step)
        if rel is not None:
            assert p_step == pytest.approx(p_stl, rel=rel), (contacts, p_stl, p_step)
        assert stl.summary["counts"]["faces"] == step.summary["counts"]["faces"] == 15


def test_study_of_a_step_part_through_the_command_line(parts_dir, tmp_path):
    out = tmp_path / "out"
    code = cli.main(["study", str(parts_dir / "block_pocket_holes.step"), "--out", str(out), "-q",
                     "--keep-free", "2", *FIXTURE_QUICK_SETS])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["units"] == "mm" and summary["file_units"] == summary["part"]["file_units"] == "mm"
    assert summary["config"]["cad"]["linear_rtol"] == CadConfig().linear_rtol
    faces = read_faces(out / "faces.csv")
    assert (faces["cad_face_id"] == faces["face_id"]).all()
    assert faces.loc[faces["face_id"] == 2, "kept_free"].item()
    contacts = read_contacts(out / "contacts.csv")
    assert not (contacts["face_id"] == 2).any()


def test_study_of_a_part_with_every_surface_kind():
    result = fk.run_study(CAD / "kinds.step", FIXTURE_QUICK.replace(**{"fixture.analysis_top": 5}))
    per_face = result.candidates.per_face()
    assert per_face[[0, 2, 5, 6]].min() > 0  # cylinder, torus, sphere and B-spline faces are contacted
    assert result.best is not None and float(result.best["p"]) < 1
    assert result.summary["part"]["n_bodies"] == 3


def test_the_command_line_takes_face_ids(block_step, tmp_path, capsys):
    """`faces --face-ids` and `study --face-ids` use the CAD faces of the mesh; a bad file is one line."""
    stl, ids = _mesh_with_ids(block_step, tmp_path)
    reference = fk.segment_faces(block_step)
    assert cli.main(["faces", str(stl), "--face-ids", str(ids), "--out", str(tmp_path / "f"), "-q"]) == 0
    faces = read_faces(tmp_path / "f" / "faces.csv")
    assert list(faces["kind"]) == list(reference.kind)
    assert cli.main(["faces", str(stl), "--out", str(tmp_path / "g"), "-q"]) == 0
    segmented = read_faces(tmp_path / "g" / "faces.csv")
    assert (faces["cad_face_id"] >= 0).all() and (segmented["cad_face_id"] == -1).all()
    capsys.readouterr()
    bad = tmp_path / "bad.ids"
    bad.write_text("0 1 2\n")
    code = cli.main(["study", str(stl), "--face-ids", str(bad), "--out", str(tmp_path / "s"), "-q"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
