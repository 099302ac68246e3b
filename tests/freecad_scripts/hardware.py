"""Run inside freecadcmd: the "Fixture hardware" group from a study folder's fixture-solids.json.

Reads FK_TEST_OUT/study/ (fixture-solids.json, written by the test with fixturekit) and
FK_TEST_OUT/case.json (the part's box in the document: ``lower``, ``size``, mm); writes
FK_TEST_OUT/results.json. Failures are recorded in the results, never raised (freecadcmd would
exit 0).
"""

import json
import os
import traceback

import FreeCAD as App
import Part

OUT = os.environ["FK_TEST_OUT"]
results = {}

try:
    import fixturekit_freecad as fk

    case = json.load(open(os.path.join(OUT, "case.json"), encoding="utf-8"))
    doc = App.newDocument("hardware")
    part = doc.addObject("Part::Feature", "Block")
    part.Shape = Part.makeBox(*case["size"], App.Vector(*case["lower"]))
    results["none_without_file"] = fk.add_hardware(doc, os.path.join(OUT, "nothing")) is None
    group = fk.add_hardware(doc, os.path.join(OUT, "study"))
    doc.recompute()
    results["group"] = {"label": group.Label, "type": group.TypeId, "members": len(group.Group)}
    plate, *elements = group.Group
    local = plate.Shape.copy()
    local.Placement = App.Placement()  # back in plate coordinates
    top = [f for f in local.Faces if isinstance(f.Surface, Part.Plane) and f.normalAt(0, 0).z > 0.999]
    results["plate"] = {"label": plate.Label, "catalog_id": plate.CatalogId, "valid": local.isValid(),
                        "bounds": [local.BoundBox.XMin, local.BoundBox.YMin, local.BoundBox.ZMin,
                                   local.BoundBox.XMax, local.BoundBox.YMax, local.BoundBox.ZMax],
                        "top_z": [f.BoundBox.ZMax for f in top], "top_area": sum(f.Area for f in top),
                        "placement": [list(plate.Placement.toMatrix().A[4 * i:4 * i + 4]) for i in range(4)]}
    results["elements"] = []
    for obj in elements:
        shape, bb = obj.Shape, obj.Shape.BoundBox
        results["elements"].append({
            "label": obj.Label, "catalog_id": obj.CatalogId, "hole": obj.Hole, "role": obj.Role,
            "contact": obj.Contact, "height": obj.Height, "solids": len(shape.Solids), "valid": shape.isValid(),
            "volume": shape.Volume, "bounds": [bb.XMin, bb.YMin, bb.ZMin, bb.XMax, bb.YMax, bb.ZMax],
            "distance": shape.distToShape(part.Shape)[0], "common_volume": shape.common(part.Shape).Volume,
        })
except Exception as exc:  # recorded for the test, which reports it
    results["error"] = {"exception": type(exc).__name__, "message": str(exc), "traceback": traceback.format_exc()}

with open(os.path.join(OUT, "results.json"), "w", encoding="utf-8") as f:
    json.dump(results, f)
