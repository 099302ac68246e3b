"""Generate the STEP/IGES example part and the CAD test files (B-rep models written by OpenCASCADE).

Run from the repository root, with OpenCASCADE's Python bindings installed (a development tool
only; fixturekit itself reads these files through cascadio)::

    pip install cadquery-ocp-novtk
    python parts/make_cad_parts.py            # writes the files listed below
    python parts/make_cad_parts.py --check    # rebuilds in a temporary folder, fails if a file differs

Files (every face of each model is known by construction; ``tests/test_cad.py`` checks them):

``parts/block_pocket_holes.step``
    the example part ``block_pocket_holes.stl`` as a B-rep (AP214, millimetres): an 80 x 60 x 30
    block, a 40 x 30 x 15 pocket in the top, four through holes of diameter 8. 15 faces:
    11 planes, 4 cylinders.
``tests/data/cad/block_ap203.step``, ``block.igs``, ``block_inch.step``
    the same block written as AP203 (mm), IGES (B-rep solid, mm) and AP214 in inches.
``tests/data/cad/kinds.step``, ``kinds.igs``
    three bodies: a cylinder of radius 20 and height 40 with a 4 mm fillet round its top edge
    (a torus) and a 2 mm chamfer round its bottom edge (a cone); a sphere of radius 10 centred at
    (60, 0, 20); a loft from a circle of radius 10 (z = 0) to an ellipse of radii 12 and 6 (z = 30)
    centred at (110, 0, 0), whose side is a B-spline. 9 faces, in the writer's order: the
    cylinder's side, chamfer cone, fillet torus, bottom and top planes; the sphere; the loft's
    B-spline side and its two planar ends (4 planar, 1 cylindrical, 1 conical, 1 toroidal,
    1 spherical, 1 other).
``tests/data/cad/assembly.step``
    an assembly of two placed instances of one plate (40 x 30 x 10, a hole of radius 5 at
    (20, 15)): one moved by (100, 0, 0), one turned 90 degrees about x and lifted by 50.
``tests/data/cad/bad/``
    the malformed corpus: empty, garbage, text, truncated, header-only, broken references, an
    STL under a STEP name, a well-formed file the kernel cannot read, empty, truncated, garbage
    and text IGES.

The writers' time stamps are replaced by a fixed one, so a rebuild gives byte-identical files.
"""

from __future__ import annotations

import argparse
import filecmp
import re
import struct
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CAD_DATA = ROOT / "tests" / "data" / "cad"

#: what replaces the writers' time stamps (STEP ISO 8601; IGES 15-character yyyymmdd.hhnnss)
STAMP_STEP = "2026-01-01T00:00:00"
STAMP_IGES = "20260101.000000"


def _occ():
    try:
        from OCP import BRepAlgoAPI, BRepFilletAPI, BRepOffsetAPI, BRepPrimAPI, gp  # noqa: F401
    except ImportError:
        sys.exit("make_cad_parts.py needs OpenCASCADE's Python bindings: pip install cadquery-ocp-novtk")
    import OCP

    return OCP


def block():
    """The B-rep of parts/block_pocket_holes.stl."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    shape = BRepPrimAPI_MakeBox(80.0, 60.0, 30.0).Shape()
    pocket = BRepPrimAPI_MakeBox(gp_Pnt(20.0, 15.0, 15.0), 40.0, 30.0, 16.0).Shape()
    shape = BRepAlgoAPI_Cut(shape, pocket).Shape()
    for x in (10.0, 70.0):
        for y in (10.0, 50.0):
            hole = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1.0), gp_Dir(0, 0, 1)), 4.0, 32.0).Shape()
            shape = BRepAlgoAPI_Cut(shape, hole).Shape()
    return shape


def kinds():
    """Three bodies whose faces are one of every surface kind (see the module notes)."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge, BRepBuilderAPI_MakeWire
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeChamfer, BRepFilletAPI_MakeFillet
    from OCP.BRepOffsetAPI import BRepOffsetAPI_ThruSections
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakeSphere
    from OCP.gp import gp_Ax2, gp_Circ, gp_Dir, gp_Elips, gp_Pnt
    from OCP.TopoDS import TopoDS_Compound

    cylinder = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 20.0, 40.0).Shape()
    fillet = BRepFilletAPI_MakeFillet(cylinder)
    fillet.Add(4.0, next(e for e in _edges(cylinder) if _edge_z(e) > 39.0 and _edge_radius(e) > 19.0))
    cylinder = fillet.Shape()
    chamfer = BRepFilletAPI_MakeChamfer(cylinder)
    chamfer.Add(2.0, next(e for e in _edges(cylinder) if _edge_z(e) < 1.0 and _edge_radius(e) > 19.0))
    cylinder = chamfer.Shape()

    sphere = BRepPrimAPI_MakeSphere(gp_Pnt(60.0, 0.0, 20.0), 10.0).Shape()

    loft = BRepOffsetAPI_ThruSections(True, False)
    circle = BRepBuilderAPI_MakeEdge(gp_Circ(gp_Ax2(gp_Pnt(110, 0, 0), gp_Dir(0, 0, 1)), 10.0)).Edge()
    ellipse = BRepBuilderAPI_MakeEdge(gp_Elips(gp_Ax2(gp_Pnt(110, 0, 30), gp_Dir(0, 0, 1)), 12.0, 6.0)).Edge()
    loft.AddWire(BRepBuilderAPI_MakeWire(circle).Wire())
    loft.AddWire(BRepBuilderAPI_MakeWire(ellipse).Wire())
    loft.Build()

    builder = BRep_Builder()
    compound = TopoDS_Compound()
    builder.MakeCompound(compound)
    for body in (cylinder, sphere, loft.Shape()):
        builder.Add(compound, body)
    return compound


def write_assembly(path: Path) -> None:
    """An assembly (AP214) of two placed instances of one part: a 40 x 30 x 10 plate with a hole
    of radius 5 at (20, 15), moved by (100, 0, 0), and turned 90 degrees about x then lifted by 50."""
    import math

    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax1, gp_Ax2, gp_Dir, gp_Pnt, gp_Trsf, gp_Vec
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_AsIs
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    plate = BRepPrimAPI_MakeBox(40.0, 30.0, 10.0).Shape()
    hole = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(20, 15, -1), gp_Dir(0, 0, 1)), 5.0, 12.0).Shape()
    plate = BRepAlgoAPI_Cut(plate, hole).Shape()
    doc = TDocStd_Document(TCollection_ExtendedString("XmlOcaf"))
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    assembly = tool.NewShape()
    label = tool.AddShape(plate, False)
    moved = gp_Trsf()
    moved.SetTranslation(gp_Vec(100, 0, 0))
    turned = gp_Trsf()
    turned.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)), math.pi / 2)
    lifted = gp_Trsf()
    lifted.SetTranslation(gp_Vec(0, 0, 50))
    tool.AddComponent(assembly, label, TopLoc_Location(moved))
    tool.AddComponent(assembly, label, TopLoc_Location(lifted * turned))
    tool.UpdateAssemblies()
    Interface_Static.SetCVal_s("write.step.schema", "AP214IS")
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    writer = STEPCAFControl_Writer()
    writer.Transfer(doc, STEPControl_AsIs)
    if writer.Write(str(path)) != IFSelect_RetDone:
        sys.exit(f"{path}: the STEP writer failed")
    text = path.read_text()
    path.write_text(_fixed_stamps(text))


def _edges(shape):
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    explorer = TopExp_Explorer(shape, TopAbs_EDGE)
    out = []
    while explorer.More():
        out.append(TopoDS.Edge(explorer.Current()))
        explorer.Next()
    return out


def _edge_z(edge) -> float:
    from OCP.BRepAdaptor import BRepAdaptor_Curve

    curve = BRepAdaptor_Curve(edge)
    return curve.Value(0.5 * (curve.FirstParameter() + curve.LastParameter())).Z()


def _edge_radius(edge) -> float:
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GeomAbs import GeomAbs_Circle

    curve = BRepAdaptor_Curve(edge)
    return curve.Circle().Radius() if curve.GetType() == GeomAbs_Circle else 0.0


def write_step(shape, path: Path, *, schema: str = "AP214IS", unit: str = "MM") -> None:
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    writer = STEPControl_Writer()
    Interface_Static.SetCVal_s("write.step.schema", schema)
    Interface_Static.SetCVal_s("write.step.unit", unit)
    writer.Transfer(shape, STEPControl_AsIs)
    if writer.Write(str(path)) != IFSelect_RetDone:
        sys.exit(f"{path}: the STEP writer failed")
    text = path.read_text()
    path.write_text(_fixed_stamps(text))


def _fixed_stamps(text: str) -> str:
    """A STEP file's time stamps (the header's, and AP203's date and time entities) made fixed."""
    text = re.sub(r"'\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d'", f"'{STAMP_STEP}'", text, count=1)
    text = re.sub(r"CALENDAR_DATE\(\d+,\d+,\d+\)", "CALENDAR_DATE(2026,1,1)", text)
    return re.sub(r"LOCAL_TIME\(\d+,\d+,", "LOCAL_TIME(0,0,", text)


def write_iges(shape, path: Path, *, unit: str = "MM") -> None:
    from OCP.IGESControl import IGESControl_Writer

    writer = IGESControl_Writer(unit, 1)  # mode 1: faces as B-rep entities (186/514/510)
    writer.AddShape(shape)
    writer.ComputeModel()
    if not writer.Write(str(path)):
        sys.exit(f"{path}: the IGES writer failed")
    text = path.read_text()
    path.write_text(re.sub(r"15H\d{8}\.\d{6}", f"15H{STAMP_IGES}", text))


def malformed(good_step: bytes, good_iges: bytes) -> dict[str, bytes]:
    """The malformed corpus: each file must be refused with one line naming it."""
    data_start = good_step.index(b"DATA;") + len(b"DATA;")
    triangle = struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0)
    stl = b"binary STL".ljust(80, b" ") + struct.pack("<I", 1) + triangle
    return {
        "empty.step": b"",
        "blank.stp": b"\n  \n",
        "garbage.step": bytes((i * 73 + 11) % 256 for i in range(4096)),
        "text.step": b"this is not a STEP file\n" * 20,
        "truncated.step": good_step[: len(good_step) // 2],
        "no_faces.step": good_step[:data_start] + b"\nENDSEC;\nEND-ISO-10303-21;\n",
        "broken_refs.step": re.sub(rb"(ADVANCED_FACE\('',\()#\d+", rb"\1#999999", good_step),
        "stl_inside.step": stl,
        "kernel_fails.step": (b"ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nENDSEC;\nDATA;\n"
                              b"#1=ADVANCED_FACE('',(#2),#3,.T.);\nENDSEC;\nEND-ISO-10303-21;\n"),
        "empty.igs": b"",
        "garbage.iges": bytes((i * 31 + 7) % 256 for i in range(4096)),
        "truncated.igs": good_iges[: (len(good_iges) // 2) // 81 * 81],
        "text.igs": b"not an IGES file at all\n" * 10,
    }


def build(out_parts: Path, out_data: Path) -> list[Path]:
    _occ()
    out_data.mkdir(parents=True, exist_ok=True)
    (out_data / "bad").mkdir(exist_ok=True)
    written = []
    shape = block()
    for path, kw in ((out_parts / "block_pocket_holes.step", {}),
                     (out_data / "block_ap203.step", {"schema": "AP203"}),
                     (out_data / "block_inch.step", {"unit": "INCH"})):
        write_step(shape, path, **kw)
        written.append(path)
    write_iges(shape, out_data / "block.igs")
    written.append(out_data / "block.igs")
    shape = kinds()
    write_step(shape, out_data / "kinds.step")
    write_iges(shape, out_data / "kinds.igs")
    written += [out_data / "kinds.step", out_data / "kinds.igs"]
    write_assembly(out_data / "assembly.step")
    written.append(out_data / "assembly.step")
    bad = malformed((out_parts / "block_pocket_holes.step").read_bytes(), (out_data / "block.igs").read_bytes())
    for name, data in bad.items():
        (out_data / "bad" / name).write_bytes(data)
        written.append(out_data / "bad" / name)
    return written


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="rebuild in a temporary folder and compare")
    args = parser.parse_args()
    if not args.check:
        for path in build(HERE, CAD_DATA):
            print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size} bytes)")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "parts").mkdir()
        fresh = build(tmp / "parts", tmp / "data")
        differ = []
        for path in fresh:
            committed = (HERE if path.parent == tmp / "parts" else CAD_DATA) / path.relative_to(
                tmp / "parts" if path.parent == tmp / "parts" else tmp / "data")
            if not committed.exists() or not filecmp.cmp(path, committed, shallow=False):
                differ.append(str(committed.relative_to(ROOT)))
    for name in differ:
        print(f"differs: {name}")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
