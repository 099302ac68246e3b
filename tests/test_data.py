"""The test data travels with the project: every real part is here, listed, and licensed."""

from __future__ import annotations

import re
from pathlib import Path

from conftest import REALPARTS, ROOT

LICENCES = {"MIT": "LICENSE-trimesh-models.md", "BSD-3-Clause": "LICENSE-numpy-stl.txt"}


def _table() -> dict[str, str]:
    rows = {}
    for line in (REALPARTS / "README.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 5 and re.search(r"\.(stl|STL)$", cells[0]):
            rows[cells[0]] = cells[4]
    return rows


def test_every_real_part_is_in_the_project_with_its_provenance_and_licence():
    assert REALPARTS.is_relative_to(ROOT)
    meshes = sorted(p.name for p in REALPARTS.iterdir() if p.suffix.lower() == ".stl")
    table = _table()
    assert meshes and sorted(table) == meshes
    for name, licence in table.items():
        kind = next(k for k in LICENCES if licence.startswith(k))
        assert LICENCES[kind] in licence and (REALPARTS / LICENCES[kind]).is_file(), name


def test_no_test_or_benchmark_reads_data_from_outside_the_project():
    outside = "../shared"
    for path in [*Path(ROOT, "tests").glob("*.py"), *Path(ROOT, "benchmarks").glob("*.py")]:
        if path.name == Path(__file__).name:
            continue
        text = path.read_text()
        assert outside not in text and '"shared", "realparts"' not in text.replace(" / ", ", "), path.name
