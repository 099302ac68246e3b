"""The command line: the files a study writes, exit codes, and one-line errors without tracebacks.

Most cases call :func:`fixturekit.cli.main` in-process (no interpreter start-up per case); a few
run ``python -m fixturekit`` as a subprocess, so that what a user's shell sees is covered too.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh

import fixturekit
from fixturekit.cli import EXIT_BAD_INPUT, EXIT_OK, build_parser, main
from fixturekit.cli.common import config_from_args
from fixturekit.report import FACE_COLUMNS, REPORT_FILES, read_contacts, read_faces, read_layouts
from fixturekit.status import OK

#: a small search budget keeps each study to a second or two; the pipeline is the same (the grasp
#: problem; the refinement still runs, on the 2 best layouts instead of 8)
SMALL_TOML = "[search]\nmax_layouts = 1500\nrefine_top = 2\n\n[fixture]\nscheme = \"free\"\n"
#: an example part (mm) with known faces: 8 planar, 2 cylindrical (parts/README.md)
PART = "l_bracket.stl"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """``python -m fixturekit ARGS`` in a subprocess."""
    return subprocess.run([sys.executable, "-m", "fixturekit", *map(str, args)], capture_output=True,
                          text=True, timeout=300, check=False)


def call(capsys, *args) -> tuple[int, str, str]:
    """``fixturekit.cli.main(ARGS)`` in-process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's own errors and --version
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def small_toml(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("config") / "small.toml"
    path.write_text(SMALL_TOML)
    return path


@pytest.fixture(scope="module")
def study_run(parts_dir, small_toml, tmp_path_factory):
    """One `fixturekit study` of the L-bracket as a subprocess: (process, output folder)."""
    out = tmp_path_factory.mktemp("study") / "report"
    proc = run_cli("study", parts_dir / PART, "--out", out, "--config", small_toml)
    return proc, out


# -- study ----------------------------------------------------------------------------------------


def test_study_writes_every_report_file(study_run):
    proc, out = study_run
    assert proc.returncode == EXIT_OK, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    for name in REPORT_FILES.values():
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    html = (out / "report.html").read_text(encoding="utf-8")
    assert PART in html and "Best layout" in html


def test_summary_best_is_the_least_p_of_the_ranked_layouts(study_run):
    _, out = study_run
    summary = json.loads((out / "summary.json").read_text())
    layouts = read_layouts(out / "layouts.csv")
    ranked = layouts[layouts["rank"].notna()]
    # layouts.csv keeps the ranked layouts the report lists (fixturekit.tables)
    top = summary["config"]["ranking"]["report_top"]
    assert len(ranked) == min(summary["counts"]["ranked"], top) > 0
    assert (ranked["status"] == OK).all() and ranked["force_closure"].all() and ranked["accessible"].all()
    # rank 1 has the least p, or ties with it below ranking.p_tie (then the largest margin)
    tie = summary["config"]["ranking"]["p_tie"]
    rank1 = ranked[ranked["rank"] == 1].iloc[0]
    assert int(rank1["layout_id"]) == summary["best"]["layout_id"]
    assert summary["best"]["p"] == pytest.approx(rank1["p"], rel=5e-6)  # 6 significant digits in the CSV
    assert max(rank1["p"], tie) == max(ranked["p"].min(), tie)
    if rank1["p"] <= tie:
        assert rank1["epsilon"] == ranked.loc[ranked["p"] <= tie, "epsilon"].max()
    # the budget in the TOML file was honoured and recorded (refined layouts come on top of it)
    assert summary["config"]["search"]["max_layouts"] == 1500
    assert summary["counts"]["layouts_evaluated"] == summary["written"]["layouts_evaluated"] >= len(layouts)
    assert summary["written"]["layouts"] == len(layouts)
    assert (layouts["origin"] == "search").sum() <= 1500
    assert summary["version"] == fixturekit.__version__
    assert {"load", "segment", "search", "total"} <= set(summary["timings"])


def test_contacts_csv_reproduces_the_best_p(study_run):
    # the rank-1 layout's contacts, read back from contacts.csv, score the same p in the core
    _, out = study_run
    summary = json.loads((out / "summary.json").read_text())
    contacts = read_contacts(out / "contacts.csv")
    best = contacts[contacts["layout_id"] == summary["best"]["layout_id"]].sort_values("contact")
    layouts = read_layouts(out / "layouts.csv")
    row = layouts[layouts["rank"] == 1].iloc[0]
    assert len(best) == int(row["n_contacts"])
    normals = best[["nx", "ny", "nz"]].to_numpy()
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    cfg = summary["config"]
    core = fixturekit.ray_shooting_test(best[["x", "y", "z"]].to_numpy(), normals, mu=cfg["mu"],
                                        cone_sides=cfg["cone_sides"])
    # contacts.csv holds 6 significant digits: p moves by about as much
    assert core.category == "d" and core.p == pytest.approx(summary["best"]["p"], rel=1e-4, abs=1e-6)


def test_study_tells_the_result_on_stderr(study_run):
    proc, out = study_run
    summary = json.loads((out / "summary.json").read_text())
    line = [s for s in proc.stderr.splitlines() if "best p" in s]
    assert len(line) == 1 and PART in line[0]
    assert f"{summary['best']['p']:.4g}" in line[0]
    assert proc.stdout == ""


def test_study_without_force_closure_exits_0_and_says_so(small_toml, tmp_path, capsys):
    # frictionless point contacts give one wrench each: 3 of them never span the 6-D wrench space
    part = tmp_path / "box.stl"
    trimesh.creation.box(extents=(40.0, 30.0, 20.0)).export(part)
    out = tmp_path / "report"
    code, _, err = call(capsys, "study", part, "--out", out, "--config", small_toml,
                        "--contacts", "3", "--mu", "0")
    assert code == EXIT_OK, err
    assert "no accessible force-closure layout" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["best"] is None and summary["counts"]["ranked"] == 0
    assert summary["counts"]["layouts_evaluated"] > 0
    layouts = read_layouts(out / "layouts.csv")
    assert layouts["rank"].isna().all() and not layouts["force_closure"].any()
    assert (layouts["reason"].str.len() > 0).all()
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "No accessible force-closure layout found" in html


def test_quiet_suppresses_info_lines(parts_dir, small_toml, tmp_path, capsys):
    code, _, err = call(capsys, "faces", parts_dir / PART, "--out", tmp_path / "loud")
    assert code == EXIT_OK and "faces written" in err
    for args in (["-q", "faces", parts_dir / PART, "--out", tmp_path / "q1"],
                 ["faces", parts_dir / PART, "--out", tmp_path / "q2", "--quiet"],
                 ["-q", "study", parts_dir / PART, "--out", tmp_path / "q3", "--config", small_toml]):
        code, _, err = call(capsys, *args)
        assert code == EXIT_OK
        assert err == "", args
    assert (tmp_path / "q1" / "faces.csv").is_file() and (tmp_path / "q3" / "report.html").is_file()


# -- faces ----------------------------------------------------------------------------------------


def test_faces_prints_and_writes_faces_csv(parts_dir, study_run, tmp_path, capsys):
    code, out, _ = call(capsys, "faces", parts_dir / PART)
    assert code == EXIT_OK
    rows = [line.split() for line in out.strip().splitlines()]
    assert rows[0][:2] == ["face_id", "kind"]
    kinds = [r[1] for r in rows[1:]]
    assert kinds.count("planar") == 8 and kinds.count("cylindrical") == 2 and len(kinds) == 10
    assert [int(r[0]) for r in rows[1:]] == list(range(10))

    code, _, _ = call(capsys, "faces", parts_dir / PART, "--out", tmp_path)
    assert code == EXIT_OK
    faces = read_faces(tmp_path / "faces.csv")
    assert list(faces.columns[: len(FACE_COLUMNS)]) == list(FACE_COLUMNS)
    assert faces["kind"].tolist() == kinds
    # the same table a study writes for the same part
    study_faces = read_faces(study_run[1] / "faces.csv")
    pd.testing.assert_frame_equal(faces[list(FACE_COLUMNS)], study_faces[list(FACE_COLUMNS)])


# -- version --------------------------------------------------------------------------------------


def test_version_as_a_module():
    proc = run_cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"fixturekit {fixturekit.__version__}"


def test_console_script():
    # the installed script next to this interpreter (tests/run.sh installs the package), else on PATH
    beside = Path(sysconfig.get_path("scripts")) / "fixturekit"
    script = str(beside) if beside.is_file() else shutil.which("fixturekit")
    assert script is not None, "the fixturekit console script is not installed (pip install -e .)"
    proc = subprocess.run([script, "--version"], capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0 and proc.stdout.strip() == f"fixturekit {fixturekit.__version__}"


# -- bad input: exit 2, one line, no traceback ----------------------------------------------------


def _bad_cases(parts: Path, tmp: Path, rng: np.random.Generator) -> dict[str, tuple[list, str]]:
    """name -> (arguments, text the one error line must contain)."""
    part = parts / PART
    data = part.read_bytes()
    (tmp / "truncated.stl").write_bytes(data[:300])
    (tmp / "noise.stl").write_bytes(rng.integers(0, 256, 4000, dtype=np.uint8).tobytes())
    (tmp / "unknown.toml").write_text("[search]\nmax_layouts = 10\nbogus_key = 1\n")
    (tmp / "badvalue.toml").write_text("[search]\nmax_layouts = -5\n")
    (tmp / "a_file").write_text("not a folder\n")
    (tmp / "few_columns.csv").write_text("layout_id,x,y,z\n1,0,0,0\n1,1,0,0\n1,0,1,0\n")
    (tmp / "text.csv").write_text("layout_id,x,y,z,nx,ny,nz\n1,0,0,zero,0,0,1\n")
    header = "layout_id,x,y,z,nx,ny,nz\n"
    (tmp / "uneven.csv").write_text(header + "1,0,0,0,0,0,1\n" * 3 + "2,0,0,0,0,0,1\n" * 4)
    (tmp / "two.csv").write_text(header + "1,0,0,0,0,0,1\n" * 2)
    out = ["--out", tmp / "out"]
    return {
        "missing part": (["study", tmp / "nowhere.stl", *out], "nowhere.stl"),
        "truncated STL": (["study", tmp / "truncated.stl", *out], "truncated.stl"),
        "random bytes": (["study", tmp / "noise.stl", *out], "noise.stl"),
        "unknown TOML key": (["study", part, *out, "--config", tmp / "unknown.toml"], "bogus_key"),
        "bad TOML value": (["study", part, *out, "--config", tmp / "badvalue.toml"], "max_layouts"),
        "missing TOML": (["study", part, *out, "--config", tmp / "nowhere.toml"], "nowhere.toml"),
        "negative mu": (["study", part, *out, "--mu", "-1"], "--mu"),
        "mu not a number": (["study", part, *out, "--mu", "lots"], "--mu"),
        "nine contacts": (["study", part, *out, "--contacts", "9"], "--contacts"),
        "two cone sides": (["study", part, *out, "--cone-sides", "2"], "--cone-sides"),
        "unknown keep-free selector": (["study", part, *out, "--keep-free", "+w"], "+w"),
        "keep-free face that does not exist": (["study", part, *out, "--keep-free", "999"], "999"),
        "unknown units": (["study", part, *out, "--units", "furlong"], "--units"),
        "unwritable out": (["study", part, "--out", tmp / "a_file" / "report"], "a_file"),
        "out is a file": (["faces", part, "--out", tmp / "a_file"], "a_file"),
        "no --out": (["study", part], "--out"),
        "unknown command": (["design", part], "design"),
        "check: CSV lacks columns": (["check", part, "--contacts", tmp / "few_columns.csv"],
                                     "few_columns.csv"),
        "check: text in a number column": (["check", part, "--contacts", tmp / "text.csv"], "text.csv"),
        "check: missing CSV": (["check", part, "--contacts", tmp / "nowhere.csv"], "nowhere.csv"),
        "check: layouts of different sizes": (["check", part, "--contacts", tmp / "uneven.csv"],
                                              "same number of contacts"),
        "check: two contacts": (["check", part, "--contacts", tmp / "two.csv"], "3 to 15 contacts"),
    }


CASES = ["missing part", "truncated STL", "random bytes", "unknown TOML key", "bad TOML value",
         "missing TOML", "negative mu", "mu not a number", "nine contacts", "two cone sides",
         "unknown keep-free selector", "keep-free face that does not exist", "unknown units",
         "unwritable out", "out is a file", "no --out", "unknown command", "check: CSV lacks columns",
         "check: text in a number column", "check: missing CSV", "check: layouts of different sizes",
         "check: two contacts"]


def _assert_one_line_error(code, out: str, err: str, needle: str) -> None:
    assert code == EXIT_BAD_INPUT, err
    assert "Traceback" not in out + err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("fixturekit: error: ")
    assert needle in lines[0]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_one_line_and_exit_2(case, parts_dir, tmp_path, rng, capsys):
    args, needle = _bad_cases(parts_dir, tmp_path, rng)[case]
    code, out, err = call(capsys, *args)
    _assert_one_line_error(code, out, err, needle)
    assert not (tmp_path / "out").exists()  # bad input leaves no output folder behind


def test_open_surface_is_refused(realparts_dir, tmp_path, capsys):
    code, out, err = call(capsys, "study", realparts_dir / "soup.stl", "--out", tmp_path, "--units", "in")
    _assert_one_line_error(code, out, err, "soup.stl")
    assert re.search(r"watertight|closed", err)


@pytest.mark.parametrize("case", ["random bytes", "unknown TOML key", "unwritable out"])
def test_bad_input_in_a_subprocess(case, parts_dir, tmp_path, rng):
    args, needle = _bad_cases(parts_dir, tmp_path, rng)[case]
    proc = run_cli(*args)
    _assert_one_line_error(proc.returncode, proc.stdout, proc.stderr, needle)


def test_study_flags_reach_the_configuration(parts_dir, small_toml, tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = call(capsys, "study", parts_dir / "l_bracket.stl", "--out", out, "--config", small_toml,
                        "--baseplate", "--set", "access.plate_gap=0", "--min-contacts", "3", "--rank-by", "fixels",
                        "-q")
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["access"]["baseplate"] is True
    assert summary["config"]["search"]["min_contacts"] == 3
    assert summary["config"]["ranking"]["rank_by"] == "fixels"
    layouts = read_layouts(out / "layouts.csv")
    assert set(layouts["n_contacts"]) == {3, 4}
    ranked = layouts[layouts["rank"].notna()].sort_values("rank")
    assert (ranked["n_contacts"].diff().dropna() >= 0).all()
    assert "CROSSES_BASEPLATE" in summary["counts"]["candidates_by_status"]


# -- the options: help, defaults, --no-baseplate, --set ----------------------------------------------


def test_help_describes_the_tool_for_its_users(capsys):
    code, out, _ = call(capsys, "--help")
    assert code == 0
    description = out.split("\n\n")[1]  # the paragraph after the usage line
    assert "fixture" in description.lower() and "force-closure" in description
    for developer_words in ("thin layer", "Python API", "subcommand", "argparse"):
        assert developer_words not in out


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


@pytest.mark.parametrize("command", [None, "study", "check", "faces", "batch", "sweep"])
def test_every_option_help_shows_its_default(command):
    parser = build_parser()
    if command is not None:
        parser = _subparsers(parser)[command]
    missing = []
    for action in parser._actions:
        if not action.option_strings or action.help == argparse.SUPPRESS:
            continue  # arguments, and the hidden deprecated spelling of check --layouts
        if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            continue
        if "(default: " not in action.help and "(required)" not in action.help:
            missing.append(action.option_strings[-1])
    assert not missing, f"{command}: no default in the help of {', '.join(missing)}"


def _config(*argv):
    return config_from_args(build_parser().parse_args([str(a) for a in argv]))


def test_baseplate_and_no_baseplate(tmp_path):
    toml = tmp_path / "plate.toml"
    toml.write_text("[access]\nbaseplate = true\n")
    for command in (["study", "p.stl", "--out", tmp_path], ["batch", "p.stl", "--out", tmp_path],
                    ["sweep", "p.stl", "--out", tmp_path], ["check", "p.stl", "--layouts", "l.csv"]):
        assert _config(*command).access.baseplate is None          # on for the schemes, off for free
        assert _config(*command).on_baseplate() and not _config(*command, "--scheme", "free").on_baseplate()
        assert _config(*command, "--baseplate").access.baseplate is True
        assert _config(*command, "--config", toml).access.baseplate is True
        assert _config(*command, "--config", toml, "--no-baseplate").access.baseplate is False


@pytest.mark.parametrize("command", [["study", "p.stl", "--out", "o"], ["check", "p.stl", "--layouts", "l.csv"],
                                     ["batch", "p.stl", "q.stl", "--out", "o"]])
def test_set_reaches_the_configuration_with_the_fields_type(command):
    config = _config(*command, "--set", "mu=0.2", "--set", "fixel.tip_radius=none",
                     "--set", "access.baseplate=true", "--set", "keep_free=+z;3", "--set", "max_layouts=500")
    assert config.mu == 0.2 and isinstance(config.mu, float) and config.fixel.tip_radius is None
    assert config.access.baseplate is True and config.candidates.keep_free == ("+z", "3")
    assert config.search.max_layouts == 500
    assert _config(*command, "--set", "mu=0.2", "--mu", "0.4").mu == 0.4  # a flag wins over --set


@pytest.mark.parametrize("setting, needle", [
    ("friction=0.1", "unknown configuration field 'friction'"),
    ("mu=lots", "mu='lots' is not a number"),
    ("contacts=4.5", "contacts='4.5' is not an integer"),
    ("mu=0.2,0.3", "one value"),
    ("mu", "expected NAME=VALUE"),
    ("mu=-1", "mu"),
])
def test_bad_set_is_one_line_naming_the_option(setting, needle, parts_dir, tmp_path, capsys):
    for command in (["study", parts_dir / PART, "--out", tmp_path / "out"],
                    ["batch", parts_dir / PART, "--out", tmp_path / "out"]):
        code, out, err = call(capsys, *command, "--set", setting)
        _assert_one_line_error(code, out, err, needle)
        assert "--set" in err
        assert not (tmp_path / "out").exists()


# -- fast failures: bad paths and options before the numerical stack loads -------------------------

#: what a mistyped path or option must not wait for
HEAVY_MODULES = ("numpy", "pandas", "scipy", "trimesh", "cvxpy", "fcl", "manifold3d")

_IMPORTS_PROBE = """\
import json, sys
from fixturekit.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "heavy": sorted(m for m in %r if m in sys.modules)}))
"""


@pytest.mark.parametrize("case", ["study: missing part", "study: missing config", "study: missing seeds",
                                  "check: missing part", "check: missing layouts", "faces: missing part",
                                  "sweep: missing part", "batch: missing config", "study: bad option value",
                                  "study: part is a folder"])
def test_bad_paths_and_options_fail_before_the_heavy_imports(case, parts_dir, tmp_path):
    part, nowhere = parts_dir / PART, tmp_path / "nowhere"
    out = ["--out", tmp_path / "out"]
    args = {
        "study: missing part": (["study", f"{nowhere}.stl", *out], "nowhere.stl"),
        "study: missing config": (["study", part, *out, "--config", f"{nowhere}.toml"], "nowhere.toml"),
        "study: missing seeds": (["study", part, *out, "--seed-layouts", f"{nowhere}.csv"], "nowhere.csv"),
        "check: missing part": (["check", f"{nowhere}.stl", "--layouts", f"{nowhere}.csv"], "nowhere.stl"),
        "check: missing layouts": (["check", part, "--layouts", f"{nowhere}.csv"], "nowhere.csv"),
        "faces: missing part": (["faces", f"{nowhere}.stl"], "nowhere.stl"),
        "sweep: missing part": (["sweep", f"{nowhere}.stl", *out, "--set", "mu=0.2,0.3"], "nowhere.stl"),
        "batch: missing config": (["batch", part, *out, "--config", f"{nowhere}.toml"], "nowhere.toml"),
        "study: bad option value": (["study", part, *out, "--mu", "-1"], "--mu"),
        "study: part is a folder": (["study", tmp_path, *out], "folder"),
    }[case]
    proc = subprocess.run([sys.executable, "-c", _IMPORTS_PROBE % (HEAVY_MODULES,), *map(str, args[0])],
                          capture_output=True, text=True, timeout=120, check=False)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["code"] == EXIT_BAD_INPUT, proc.stderr
    _assert_one_line_error(result["code"], "", proc.stderr, args[1])
    assert result["heavy"] == [], f"{case}: imported {result['heavy']} before refusing"
