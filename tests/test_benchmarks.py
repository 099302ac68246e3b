"""The benchmarks measure what the README claims: fair baselines, agreeing answers."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import ROOT

pytestmark = pytest.mark.slow


def _run(script, *args):
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *map(str, args)],
                          capture_output=True, text=True, timeout=600, check=False, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_bench_access_compares_with_an_fcl_broad_phase_manager(tmp_path):
    out = tmp_path / "access.json"
    _run("bench_access.py", "--part", "featuretype.STL", "--candidates", 40, "--layouts", 2000,
         "--baseline-layouts", 100, "--out", out)
    run = json.loads(out.read_text())["runs"][0]
    assert "DynamicAABBTreeCollisionManager" in run["baseline"]
    assert run["max_abs_fixel_distance_diff"] < 1e-9
    assert run["speedup_vs_fcl_broad_phase"] > 1


def test_bench_closure_gives_every_method_the_same_warm_up(tmp_path):
    out = tmp_path / "closure.json"
    _run("bench_closure.py", "--layouts", 30, "--out", out)
    for row in json.loads(out.read_text())["rows"]:
        assert set(row["timing"]) == set(row["layouts_per_s"]) and len(row["timing"]) == 3
        assert len({tuple(t.values()) for t in row["timing"].values()}) == 1
        assert all(t["warm_up_layouts"] > 0 for t in row["timing"].values())
        assert max(row["max_rel_p_diff"].values()) < 1e-9


def test_bench_study_runs_every_quality_section_on_a_tiny_case(tmp_path):
    out = tmp_path / "study.json"
    # tiny: 100 layouts, one refined layout of 4 rounds, a short busy loop for the machine's ceiling
    # (what is checked is that every section runs and agrees, not what it measures)
    _run("bench_study.py", "--part", "ingot", "--max-layouts", 100, "--seeds", "0", "--scale", 2,
         "--workers-parts", 1, "--workers-scheme", "free", "--set", "search.refine_top=1",
         "--set", "search.refine_rounds=4", "--ceiling-loops", 200_000, "--out", out)
    doc = json.loads(out.read_text())
    run = doc["runs"][0]
    assert {"default", "random", "convergence", "invariance"} <= set(run)
    # the random baseline scores as many layouts as the default search evaluated, of usable candidates
    assert run["random"]["layouts"] == run["default"]["search_layouts"]
    assert run["convergence"]["p_ref"] is not None and run["invariance"]["p_moved"] is not None
    assert {"time", "convergence", "invariance", "random", "workers"} <= set(doc["summary"])
    assert doc["workers"]["rows"][0]["identical_tables"]
