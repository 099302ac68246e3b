"""A broken LP solver is an error (SolverFailed, exit 2), a few failed LPs are counted data."""

from __future__ import annotations

import json

import pytest
import trimesh
from lp_doubles import BrokenSolver, FlakySolver, replaced

from fixturekit import status
from fixturekit.cli import EXIT_BAD_INPUT, main
from fixturekit.closure import lp
from fixturekit.config import StudyConfig
from fixturekit.errors import SolverFailed
from fixturekit.report import write_report
from fixturekit.study.pipeline import run_study

# the grasp problem: its search scores hundreds of layouts through the LP adapter, quickly
CONFIG = StudyConfig().replace(contacts=4, max_layouts=400, max_seconds=20.0, scheme="free", refine_top=2, analysis_top=5)


def _block(folder):
    path = folder / "block.stl"
    trimesh.creation.box((40.0, 30.0, 20.0)).export(path)
    return path


@pytest.fixture
def block(tmp_path):
    return _block(tmp_path)


@pytest.fixture
def broken_solvers():
    """Every solver fails on every LP (through the LP adapter's seam)."""
    with replaced(BrokenSolver("DAQP"), BrokenSolver("HIGHS")):
        yield


@pytest.fixture
def flaky_solvers():
    """About one LP in four fails with every solver; the others are solved as usual."""
    with replaced(FlakySolver(lp.solver("DAQP")), FlakySolver(lp.solver("HIGHS"))):
        yield


@pytest.fixture(scope="module")
def flaky_study(tmp_path_factory):
    """One study of the block with flaky solvers (the default max_failed_share, 0.5): a result."""
    block = _block(tmp_path_factory.mktemp("flaky"))
    with replaced(FlakySolver(lp.solver("DAQP")), FlakySolver(lp.solver("HIGHS"))):
        return block, run_study(block, CONFIG)


def test_a_broken_solver_raises_solver_failed_naming_it(block, broken_solvers):
    with pytest.raises(SolverFailed) as info:
        run_study(block, CONFIG)
    message = str(info.value)
    assert "\n" not in message
    assert "LP solver DAQP (fallback HIGHS)" in message and "(every one)" in message


def test_a_broken_solver_exits_2_with_one_line(block, broken_solvers, tmp_path, capsys):
    code = main(["study", str(block), "--out", str(tmp_path / "out"), "--contacts", "4", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("fixturekit: error: LP solver DAQP (fallback HIGHS) failed on ")


def test_the_check_command_raises_too(block, broken_solvers):
    import pandas as pd

    from fixturekit.study.check import check_layouts_given

    rows = [{"layout_id": 1, "x": x, "y": y, "z": z, "nx": nx, "ny": ny, "nz": nz}
            for x, y, z, nx, ny, nz in [(20, 0, 0, -1, 0, 0), (-20, 5, 0, 1, 0, 0), (0, 15, 3, 0, -1, 0),
                                        (3, -15, 0, 0, 1, 0), (0, 0, 10, 0, 0, -1), (5, 5, -10, 0, 0, 1)]]
    with pytest.raises(SolverFailed, match="LP solver DAQP"):
        check_layouts_given(block, pd.DataFrame(rows), CONFIG)


def test_a_few_failed_lps_are_counted_and_reported(flaky_study, tmp_path):
    _, result = flaky_study
    t, counts, cats = result.layouts, result.summary["counts"], result.summary["categories"]
    failed_rows = t["closure_reason"].str.contains("failed with every solver")
    assert 0 < failed_rows.sum() < 0.5 * counts["layouts_scored"]
    assert counts["layouts_solver_failed"] == failed_rows.sum()
    # layouts.csv: those not rejected by access are SOLVER_FAILED
    assert (t.loc[failed_rows & t["accessible"], "status"] == status.SOLVER_FAILED).all()
    # categories: '' covers pruned layouts and failed rank-6 LPs; they are counted apart
    pruned = (t["category"] == "") & (t["wrench_rank"] == -1)
    assert cats.get("pruned", 0) == pruned.sum() == counts["layouts_pruned"]
    assert cats["solver_failed"] == ((t["category"] == "") & (t["wrench_rank"] == 6)).sum() > 0
    paths = write_report(result, tmp_path / "out")
    summary = json.loads(paths["summary"].read_text())
    assert summary["counts"]["layouts_solver_failed"] == failed_rows.sum()
    html = paths["report"].read_text()
    assert 'id="solver-failures"' in html and f"{int(failed_rows.sum())} of" in html


def test_a_batch_records_the_solver_failure_as_the_part_error(block, broken_solvers, tmp_path):
    from fixturekit.runs.batch import run_batch

    table = run_batch([block], tmp_path / "batch", CONFIG, workers=1)
    row = table.iloc[0]
    assert row["status"] == "failed" and str(row["error"]).startswith("LP solver DAQP (fallback HIGHS) failed")


def test_the_failure_share_that_means_a_broken_solver_is_configurable(flaky_study, flaky_solvers):
    """A quarter of the LPs fail: data by default (share 0.5: the module's study is a result, with
    failed LPs), SolverFailed at share 0.1."""
    block, result = flaky_study
    assert result.config.closure.max_failed_share == 0.5 and result.summary["counts"]["layouts_solver_failed"] > 0
    with pytest.raises(SolverFailed):
        run_study(block, CONFIG.replace(**{"closure.max_failed_share": 0.1}))
