"""Batch runner, results store and local engine.

The machinery tests inject the small task functions of ``batch_tasks.py`` (same signature and
record as ``study_task``) so they run in seconds; the tests marked slow run real studies on
real parts, through the command line, including a ``kill -9`` in the middle of a batch.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import batch_tasks
import numpy as np
import pandas as pd
import pytest

from fixturekit import cli
from fixturekit.cli.common import exit_status
from fixturekit.cli.progress import cli_progress
from fixturekit.config import StudyConfig
from fixturekit.errors import ConfigError
from fixturekit.runs.batch import BATCH_COLUMNS, LogProgress, run_batch
from fixturekit.runs.engines import Engine, LocalEngine, make_engine
from fixturekit.runs.store import ResultStore, TaskKey, canonical_json, config_sha256, file_sha256

ROOT = Path(__file__).resolve().parents[1]


def _parts(folder: Path, contents: dict[str, bytes]) -> list[str]:
    paths = []
    for name, data in contents.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        paths.append(str(p))
    return paths


def _store_rows(out: Path) -> pd.DataFrame:
    with contextlib.closing(sqlite3.connect(out / ".fixturekit" / "store.sqlite")) as db:
        return pd.read_sql_query("SELECT * FROM results", db)


def _file_modes(folder: Path) -> dict[str, int]:
    """The permission bits of every file under ``folder`` but the store's own state (``.fixturekit/``)."""
    return {str(p.relative_to(folder)): p.stat().st_mode & 0o777 for p in sorted(folder.rglob("*"))
            if p.is_file() and ".fixturekit" not in p.relative_to(folder).parts}


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _leftovers(out: Path) -> list[str]:
    """Temporary files or folders anywhere under the output folder."""
    staged = list(out.glob(".staging-*")) + list((out / ".fixturekit").glob("trash-*"))
    temps = [p for p in out.rglob("*") if p.name.endswith(".tmp")] + list((out / ".fixturekit" / "tmp").iterdir())
    return [str(p) for p in staged + temps]


# -- store --------------------------------------------------------------------------------------


def test_config_hash_is_canonical():
    a = StudyConfig(mu=0.5, contacts=5)
    b = StudyConfig().replace(contacts=5).replace(mu=0.5)
    assert config_sha256(a.to_dict()) == config_sha256(b.to_dict())
    assert config_sha256(a.to_dict()) != config_sha256(a.replace(mu=0.50000001).to_dict())
    # key order of the dict does not matter, values do
    d = a.to_dict()
    assert canonical_json(dict(reversed(list(d.items())))) == canonical_json(d)


def test_rerun_serves_everything_from_the_store(tmp_path):
    # "slow" parts take 0.5 s each, so that both workers get some
    paths = _parts(tmp_path / "in", {f"p{i}.stl": f"slow part {i}".encode() for i in range(4)})
    out = tmp_path / "out"
    first = run_batch(paths, out, workers=2, task=batch_tasks.digest_task)
    assert list(first.columns) == BATCH_COLUMNS
    assert (first["status"] == "ok").all() and not first["cached"].any()
    pids = {json.loads(((out / r).parent / "summary.json").read_text())["pid"] for r in first["report"]}
    assert len(pids) == 2  # both workers took tasks
    second = run_batch(paths, out, workers=2, task=batch_tasks.digest_task)
    assert second["cached"].all()
    cols = [c for c in BATCH_COLUMNS if c != "cached"]
    pd.testing.assert_frame_equal(first[cols], second[cols])
    rows = _store_rows(out)
    assert len(rows) == 4
    assert set(rows["part_sha256"]) == {file_sha256(p) for p in paths}
    assert set(rows["config_sha256"]) == {config_sha256(StudyConfig().to_dict())}
    assert rows["staging"].isna().all()
    assert _leftovers(out) == []
    on_disk = pd.read_csv(out / "batch.csv")
    assert list(on_disk["part"]) == [Path(p).name for p in paths]


def test_a_changed_setting_or_file_is_new_work(tmp_path):
    paths = _parts(tmp_path / "in", {"a.stl": b"part a", "b.stl": b"part b"})
    out = tmp_path / "out"
    run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    Path(paths[1]).write_bytes(b"part b, edited")
    again = run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    assert list(again["cached"]) == [True, False]
    other = run_batch(paths, out, StudyConfig(mu=0.7), workers=1, task=batch_tasks.digest_task)
    assert not other["cached"].any()
    # p of the fake study falls with mu: the rows are the new setting's, the folders were taken over
    assert (other["best_p"].to_numpy() < again["best_p"].to_numpy()).all()
    summary = json.loads((out / "a" / "summary.json").read_text())
    assert summary["mu"] == 0.7
    with ResultStore(out) as store:
        old = TaskKey(file_sha256(paths[0]), config_sha256(StudyConfig().to_dict()), "0.1.0")
        assert store.get(old) is not None and store.finished(old) is None  # its folder is gone


def test_same_stem_gets_distinct_stable_folders(tmp_path):
    paths = _parts(tmp_path / "in", {"a/bracket.stl": b"one", "b/bracket.stl": b"two",
                                     "c/bracket.stl": b"one"})
    out = tmp_path / "out"
    table = run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    folders = [r.split("/")[0] for r in table["report"]]
    assert folders[0] == "bracket"
    assert folders[1] == f"bracket-{file_sha256(paths[1])[:8]}"
    assert folders[2] == folders[0]  # identical bytes: one task, one folder
    assert len(_store_rows(out)) == 2
    # given in the other order, every part keeps its folder
    again = run_batch(paths[::-1], out, workers=1, task=batch_tasks.digest_task)
    assert [r.split("/")[0] for r in again["report"]] == folders[::-1]
    assert again["cached"].all()


def test_folders_the_store_does_not_own_are_left_alone(tmp_path):
    paths = _parts(tmp_path / "in", {"notes.stl": b"part"})
    out = tmp_path / "out"
    (out / "notes").mkdir(parents=True)
    (out / "notes" / "mine.txt").write_text("keep me")
    table = run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    assert (out / "notes" / "mine.txt").read_text() == "keep me"
    assert table["report"][0] == f"notes-{file_sha256(paths[0])[:8]}/report.html"


def test_bad_parts_fail_alone(tmp_path):
    paths = _parts(tmp_path / "in", {"good.stl": b"part", "bad.stl": b"bad bytes", "ok2.stl": b"other"})
    paths.insert(1, str(tmp_path / "missing.stl"))
    paths.append(str(tmp_path / "in"))  # a folder
    out = tmp_path / "out"
    table = run_batch(paths, out, workers=2, task=batch_tasks.digest_task)
    assert list(table["status"]) == ["ok", "failed", "failed", "ok", "failed"]
    errors = list(table["error"])
    assert "no such file" in errors[1] and "malformed" in errors[2] and "is a folder" in errors[4]
    assert all("\n" not in e for e in errors)
    assert exit_status(table) == 1
    assert exit_status(table[table["status"] == "ok"]) == 0
    # a malformed part is a final answer: the rerun does not try it again
    again = run_batch(paths, out, workers=2, task=batch_tasks.digest_task)
    assert list(again["cached"]) == [True, False, True, True, False]


def test_internal_errors_fail_the_part_and_are_retried(tmp_path):
    paths = _parts(tmp_path / "in", {"a.stl": b"part a"})
    out = tmp_path / "out"
    table = run_batch(paths, out, workers=1, task=batch_tasks.raising_task)
    assert table["error"][0] == "internal error: RuntimeError: boom on a.stl"
    fixed = run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    assert fixed["status"][0] == "ok" and not fixed["cached"][0]


def test_a_crashing_worker_fails_only_its_part(tmp_path):
    contents = {f"p{i}.stl": f"slow part {i}".encode() for i in range(3)}
    contents["boom.stl"] = b"crash now"
    paths = _parts(tmp_path / "in", contents)
    table = run_batch(paths, tmp_path / "out", workers=2, task=batch_tasks.digest_task)
    status = dict(zip(table["part"], table["status"], strict=True))
    assert status.pop("boom.stl") == "failed"
    assert set(status.values()) == {"ok"}
    assert "worker process died" in table.set_index("part").loc["boom.stl", "error"]


class _LostCluster(Engine):
    """Runs one task, then loses its cluster."""

    def map_unordered(self, fn, tasks):
        tasks = list(tasks)
        key, args = tasks[0]
        yield key, fn(*args)
        raise OSError("connection to scheduler lost")


def test_a_broken_engine_fails_the_rest_and_keeps_what_finished(tmp_path):
    paths = _parts(tmp_path / "in", {f"p{i}.stl": f"part {i}".encode() for i in range(3)})
    out = tmp_path / "out"
    table = run_batch(paths, out, engine=_LostCluster(), task=batch_tasks.digest_task)
    assert list(table["status"]) == ["ok", "failed", "failed"]
    assert table["error"][1] == "internal error: engine failed: OSError: connection to scheduler lost"
    again = run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    assert list(again["cached"]) == [True, False, False] and (again["status"] == "ok").all()


def test_interrupted_commit_is_finished_on_open(tmp_path):
    out = tmp_path / "out"
    key = TaskKey("a" * 64, "b" * 64, "0.1.0")
    with ResultStore(out) as store:
        staged = store.new_staging()
        (staged / "report.html").write_text("done")
        orphan = store.new_staging()  # a task killed before its commit
        (orphan / "report.html").write_text("half")
        store.commit(key, part="x.stl", path="x.stl", folder="x", config_json="{}",
                     record={"status": "ok", "best_p": 0.5}, staging=staged)
        assert store.finished(key) is None  # committed but not in place: not finished yet
    with ResultStore(out) as store:  # the process died here; reopening finishes the move
        assert (out / "x" / "report.html").read_text() == "done"
        assert store.finished(key)["record"]["best_p"] == 0.5
        assert _leftovers(out) == []


def test_one_run_per_folder(tmp_path):
    with ResultStore(tmp_path) as _, pytest.raises(ConfigError, match="another batch"):
        ResultStore(tmp_path)
    with ResultStore(tmp_path):  # released on close
        pass


def test_index_escapes_names_and_links_reports(tmp_path):
    paths = _parts(tmp_path / "in", {'<em>x<em> & "y".stl': b"part", "bad.stl": b"bad"})
    out = tmp_path / "out"
    table = run_batch(paths, out, workers=1, task=batch_tasks.digest_task)
    page = (out / "index.html").read_text()
    assert "<em>" not in page and "&lt;em&gt;x&lt;em&gt; &amp; &quot;y&quot;.stl" in page
    folder = table["report"][0].split("/")[0]
    assert (out / folder).is_dir() and not set('<>&"') & set(folder)
    assert f'href="{folder}/report.html"' in page
    assert "malformed part" in page
    assert "http://" not in page and "https://" not in page


def test_progress_lines_count_and_estimate(tmp_path, caplog):
    paths = _parts(tmp_path / "in", {f"p{i}.stl": f"part {i}".encode() for i in range(3)})
    with caplog.at_level(logging.INFO, logger="fixturekit"):
        run_batch(paths, tmp_path / "out", workers=1, task=batch_tasks.digest_task)
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("[")]
    assert [line.split("]")[0] for line in lines] == ["[1/3", "[2/3", "[3/3"]
    assert "ETA" in lines[0] and "ETA" not in lines[-1] and "best p" in lines[0]


def _index_cells(page: str) -> dict[str, dict[str, str]]:
    """index.html's keyed cells per part: {part: {data-key: data-v}} (and the text of each, as "key:text")."""
    rows = {}
    for part, body in re.findall(r'<tr class="ok" data-part="([^"]+)">(.*?)</tr>', page, flags=re.S):
        cells = dict(re.findall(r'<td data-key="([a-z_]+)" data-v="([^"]*)"', body))
        cells |= {f"{k}:text": t for k, t in re.findall(r'<td data-key="([a-z_]+)"[^>]*>([^<]*)</td>', body)}
        rows[part] = cells
    return rows


def test_a_scheme_batch_index_leads_with_each_parts_fixture_from_its_summary_json(tmp_path, caplog):
    """For a 3-2-1 batch the index's first figures are rank 1's, and each equals its part's
    summary.json: locates (best.locating_rank 6), buildable (hardware.rank_1, with the reason),
    elements, total clamp force N (best.min_clamp_force), position error; p comes after them. batch.csv holds the same, and the
    progress lines give clamp force and buildable, not p."""
    paths = _parts(tmp_path / "in", {f"p{i}.stl": f"part {i}".encode() for i in range(4)})
    out = tmp_path / "out"
    with caplog.at_level(logging.INFO, logger="fixturekit"):
        table = run_batch(paths, out, workers=1, task=batch_tasks.fixture_digest_task)
    page = (out / "index.html").read_text()
    header = re.findall(r"<th>([^<]+)</th>", page)
    assert header[:8] == ["fixture", "part", "status", "locates", "buildable", "elements", "clamp force",
                          "position error"]
    assert header.index("best p") > header.index("position error")
    cells = _index_cells(page)
    csv = pd.read_csv(out / "batch.csv", keep_default_na=False).set_index("part")
    built = set()
    for row in table.itertuples():
        summary = json.loads((out / row.report).parent.joinpath("summary.json").read_text())
        best, hardware = summary["best"], summary["hardware"]
        mine = cells[row.part]
        assert mine["locates"] == ("locates" if best["locating_rank"] == 6 else "does not locate")
        assert float(mine["clamp_force"]) == best["min_clamp_force"]
        assert mine["clamp_force:text"] == f"{best['min_clamp_force']:.0f} N"
        assert float(mine["position_error"]) == best["position_error"]
        assert mine["position_error:text"] == f"{best['position_error']:.3g} mm"
        assert mine["buildable"] == str(hardware["rank_1"]["buildable"]).lower()
        if hardware["rank_1"]["buildable"]:
            built.add(row.part)
            assert mine["buildable:text"] == "yes" and int(mine["elements"]) == hardware["elements"]
        else:
            assert mine["buildable:text"] == f"no: {hardware['rank_1']['reason']}" and mine["elements"] == ""
        assert csv.loc[row.part, "clamp_force"] == best["min_clamp_force"]
        assert csv.loc[row.part, "build_reason"] == hardware["rank_1"]["reason"]
    assert 0 < len(built) < len(table), "the parts cover both outcomes"
    assert {c["locates"] for c in cells.values()} == {"locates", "does not locate"}
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("[")]
    assert len(lines) == 4 and not any("best p" in line for line in lines)
    for line in lines:
        part = line.split("] ", 1)[1].split(":", 1)[0]
        force = json.loads((out / table.set_index("part").loc[part, "report"]).parent.joinpath("summary.json")
                           .read_text())["best"]["min_clamp_force"]
        assert f"clamps {force:.0f} N" in line
        assert ("buildable (" in line) if part in built else ("not buildable (contact 2: no free grid hole" in line)


def test_a_progress_line_without_a_fixture_gives_the_verdicts_first_words(caplog):
    row = {"part": "jar.stl", "status": "ok", "cached": False, "seconds": 1.5, "best_p": None,
           "verdict": "No fixture found: no 3-2-1 layout: the part has 3 flat datum(s) ...",
           "locates": "", "buildable": None}
    with caplog.at_level(logging.INFO, logger="fixturekit"):
        LogProgress()(1, 2, row)
    (line,) = [r.getMessage() for r in caplog.records]
    assert line.startswith("[1/2] jar.stl: ok, No fixture found: no 3-2-1 layout, 1.5 s") and "flat datum" not in line


def test_cli_progress_bar_on_a_terminal_lines_otherwise_none_when_quiet(monkeypatch, capsys):
    logger = logging.getLogger("fixturekit")
    level = logger.level
    try:
        logger.setLevel(logging.WARNING)  # what --quiet sets
        progress, close = cli_progress(5)
        assert not isinstance(progress, LogProgress)
        close()
        logger.setLevel(logging.INFO)
        progress, close = cli_progress(5)  # stderr is not a terminal under pytest
        assert isinstance(progress, LogProgress)
        close()
        monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
        progress, close = cli_progress(2)
        row = {"part": "a.stl", "status": "failed", "cached": False, "best_p": None, "error": "x", "seconds": 1.0}
        progress(1, 2, row)
        close()
    finally:
        logger.setLevel(level)
    err = capsys.readouterr().err
    assert "1/2" in err and "1 failed" in err and "a.stl" in err


def test_engine_arguments_are_validated():
    with pytest.raises(ConfigError, match="workers"):
        LocalEngine(0)
    with pytest.raises(ConfigError, match="scheduler"):
        make_engine("local", scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ConfigError, match="engine"):
        make_engine("spark")


def test_a_task_that_does_not_pickle_is_a_failed_record():
    with LocalEngine(2) as engine:
        got = dict(engine.map_unordered(lambda *a: {}, [("k", ("a.stl", {}, ""))]))
    assert got["k"]["status"] == "failed" and "internal error: " in got["k"]["error"]
    assert "pickle" in got["k"]["error"].lower()


def test_local_engine_uses_worker_processes():
    tasks = [(i, (f"p{i}.stl", {}, "")) for i in range(4)]
    with LocalEngine(2) as engine:
        got = dict(engine.map_unordered(batch_tasks.pid_task, tasks))
    assert sorted(got) == [0, 1, 2, 3]
    pids = {r["pid"] for r in got.values()}
    assert len(pids) == 2 and os.getpid() not in pids
    with LocalEngine(1) as engine:  # one worker: in this process
        assert {r["pid"] for _, r in engine.map_unordered(batch_tasks.pid_task, tasks[:2])} == {os.getpid()}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux only")
def test_workers_die_with_a_killed_parent(tmp_path):
    script = (f"import sys; sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / 'tests')!r}]\n"
              "import batch_tasks\nfrom fixturekit.runs.engines import LocalEngine\n"
              "if __name__ == '__main__':\n"
              "    with LocalEngine(2) as e:\n"
              f"        list(e.map_unordered(batch_tasks.sleep_task, [(i, (str(i), {{}}, {str(tmp_path)!r})) "
              "for i in range(2)]))\n")
    (tmp_path / "parent.py").write_text(script)
    parent = subprocess.Popen([sys.executable, str(tmp_path / "parent.py")])
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = [int(p.stem) for p in tmp_path.glob("*.pid")]
    assert len(workers) == 2 and all(_alive(pid) for pid in workers)
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers)


# -- command line -------------------------------------------------------------------------------


@pytest.mark.parametrize("argv, message", [
    (["--workers", "0"], "--workers must be at least 1"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --engine dask"),
    (["--mu", "7"], "mu must be"),
    (["--engine", "spark"], "invalid choice"),
])
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, argv, message):
    part = _parts(tmp_path, {"a.stl": b"x"})[0]
    try:
        status = cli.main(["batch", part, "--out", str(tmp_path / "out"), *argv])
    except SystemExit as exc:  # argparse's own refusals
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


def test_bad_config_file_and_output_folder_exit_2(tmp_path, capsys):
    part = _parts(tmp_path, {"a.stl": b"x"})[0]
    toml = tmp_path / "study.toml"
    toml.write_text("contacts = 4\nbogus = 1\n")
    assert cli.main(["batch", part, "--out", str(tmp_path / "out"), "--config", str(toml)]) == 2
    assert "unknown key 'bogus'" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cli.main(["batch", part, "--out", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot create output folder" in err


# -- real studies -------------------------------------------------------------------------------

def _small_toml(folder: Path, per_face: int = 2) -> Path:
    """A small, deterministic study: exhaustive search over few candidates, no refinement, the
    fixture analysis of the 3 best layouts (what the thumbnail and the verdict show)."""
    path = folder / "small.toml"
    path.write_text(f'contacts = 4\n[candidates]\nmax_per_face = {per_face}\n'
                    '[search]\nstrategy = "exhaustive"\nrefine_rounds = 0\nmax_seconds = 120.0\n'
                    '[fixture]\nscheme = "free"\nanalysis_top = 3\n')
    return path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def _real_parts(realparts_dir: Path, folder: Path, n: int) -> list[str]:
    """n small real parts: the two cubes, then copies of them moved by a few mm (new bytes)."""
    import trimesh

    sources = [realparts_dir / "7_8ths_cube.stl", realparts_dir / "20mm-xyz-cube.stl"]
    paths = [str(p) for p in sources][:n]
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n - len(paths)):
        mesh = trimesh.load_mesh(sources[i % 2])
        mesh.apply_translation([3.0 * (i + 1), 0.0, 0.0])
        path = folder / f"moved{i}_{sources[i % 2].name}"
        mesh.export(path)
        paths.append(str(path))
    return paths


@pytest.mark.slow
def test_malformed_part_fails_and_the_others_finish(realparts_dir, tmp_path):
    truncated = tmp_path / "truncated.stl"
    data = (realparts_dir / "7_8ths_cube.stl").read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    good = [str(realparts_dir / "7_8ths_cube.stl"), str(realparts_dir / "20mm-xyz-cube.stl")]
    out = tmp_path / "out"
    # --workers 1: the parts in the command's process (the kill -9 test below runs a batch on workers)
    proc = subprocess.run([sys.executable, "-m", "fixturekit", "batch", good[0], str(truncated), good[1],
                           "--out", str(out), "--workers", "1", "--config", str(_small_toml(tmp_path))],
                          capture_output=True, text=True, env=_env(), timeout=600)
    assert proc.returncode == 1, proc.stderr
    table = pd.read_csv(out / "batch.csv", keep_default_na=False)
    assert list(table["status"]) == ["ok", "failed", "ok"]
    assert "truncated.stl" in table["error"][1]
    for report in table["report"][[0, 2]]:
        summary = json.loads((out / report).parent.joinpath("summary.json").read_text())
        assert summary["counts"]["ranked"] > 0
        # the reports share one viewer script: every relative script reference resolves
        scripts = re.findall(r'<script[^>]*\bsrc="([^":]+)"', (out / report).read_text())
        assert scripts and all(((out / report).parent / src).resolve().is_file() for src in scripts)
        assert all(((out / report).parent / src).resolve().parent == out / "assets" for src in scripts)
    assert "[3/3]" in proc.stderr  # plain progress lines when stderr is not a terminal
    # issue 21 point 12: one thumbnail per part (its rank-1 fixture, a small PNG made in the worker)
    # and the first line of its verdict in the index
    from PIL import Image

    from fixturekit.report.style import THUMBNAIL_SIZE, esc

    index = (out / "index.html").read_text()
    assert index.count('<img class="thumb"') == 2
    for row in table[table["status"] == "ok"].itertuples():
        with Image.open(out / row.thumbnail) as image:
            assert image.format == "PNG" and image.size == THUMBNAIL_SIZE
            pixels = np.asarray(image.convert("RGBA"))
        assert (pixels[..., 3] > 0).mean() > 0.05  # the part is drawn, not an empty picture
        assert f'src="{row.thumbnail}"' in index
        summary = json.loads((out / row.report).parent.joinpath("summary.json").read_text())
        expected = (summary.get("verdict") or "").strip().splitlines()[:1] or ["best p = "]
        assert row.verdict.startswith(expected[0]) and row.verdict and esc(row.verdict) in index
    # one writer, one mode: the tables, the page, the fixture assemblies, the shared script, the index
    modes = _file_modes(out)
    assert {"batch.csv", "index.html"} <= set(modes)
    assert any(name.endswith("fixture-best.stl") for name in modes) and any(name.startswith("assets/") for name in modes)
    assert set(modes.values()) == {0o666 & ~_umask()}, modes


@pytest.mark.slow
def test_kill_9_mid_batch_then_rerun_finishes_each_part_once(realparts_dir, tmp_path):
    # 4 parts on 2 workers: when the first is committed, at least one has not started
    n = 4
    paths = _real_parts(realparts_dir, tmp_path / "in", n)
    out = tmp_path / "out"
    batch = [sys.executable, "-m", "fixturekit", "--quiet", "batch", *paths, "--out", str(out),
             "--config", str(_small_toml(tmp_path))]  # a second or two a part
    argv = [*batch, "--workers", "2"]
    with (tmp_path / "killed.log").open("w") as log:
        proc = subprocess.Popen(argv, env=_env(), stdout=subprocess.DEVNULL, stderr=log, start_new_session=True)
    db = out / ".fixturekit" / "store.sqlite"
    deadline = time.monotonic() + 300
    committed = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if db.exists():
            try:
                with contextlib.closing(sqlite3.connect(db, timeout=5)) as con:
                    committed = con.execute("SELECT count(*) FROM results").fetchone()[0]
            except sqlite3.OperationalError:
                committed = 0
            if committed:
                break
        time.sleep(0.05)
    assert proc.poll() is None, f"batch ended before it could be killed: {(tmp_path / 'killed.log').read_text()}"
    os.killpg(proc.pid, signal.SIGKILL)  # the parent and its workers, as a crash would
    proc.wait()
    before = len(_store_rows(out))
    assert 1 <= before < n
    assert not (out / "batch.csv").exists()

    # the rerun in the command's process (--workers 1): what is left of the batch, each part once
    rerun = subprocess.run([*batch, "--workers", "1"], env=_env(), capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    rows = _store_rows(out)
    assert len(rows) == n and rows["status"].eq("ok").all() and rows["staging"].isna().all()
    assert set(rows["part_sha256"]) == {file_sha256(p) for p in paths}
    table = pd.read_csv(out / "batch.csv", keep_default_na=False)
    assert len(table) == n and sorted(table["path"]) == sorted(paths)
    assert int(table["cached"].sum()) == before  # nothing finished before the kill was redone
    for folder in table["report"]:
        files = {p.name for p in (out / folder).parent.iterdir()}
        assert {"report.html", "layouts.csv", "contacts.csv", "faces.csv", "summary.json"} <= files
        summary = json.loads((out / folder).parent.joinpath("summary.json").read_text())
        assert summary["counts"]["ranked"] > 0
    report_dirs = {p.name for p in out.iterdir() if p.is_dir() and p.name not in (".fixturekit", "assets")}
    assert report_dirs == {r.split("/")[0] for r in table["report"]} and len(report_dirs) == n
    assert _leftovers(out) == []


def test_progress_follows_the_one_protocol(tmp_path):
    """``progress(done, total, info)``: the part's row plus ``info["stage"]``, as a study reports it."""
    paths = _parts(tmp_path / "in", {f"p{i}.stl": f"part {i}".encode() for i in range(2)} | {"bad.stl": b"bad"})
    calls = []
    table = run_batch(paths, tmp_path / "out", workers=1, task=batch_tasks.digest_task,
                      progress=lambda d, t, info: calls.append((d, t, dict(info))))
    assert [(d, t) for d, t, _ in calls] == [(1, 3), (2, 3), (3, 3)]
    assert {info["stage"] for _, _, info in calls} == {"batch"}
    assert sorted(info["part"] for _, _, info in calls) == sorted(table["part"])
    assert "stage" not in table.columns


def test_the_index_row_shows_the_first_line_of_the_verdict():
    from fixturekit.runs.tasks import verdict_line

    assert verdict_line({"verdict": "Holds with 2 clamps at 310 N.\nsecond line", "best": {"p": 0.5}}) == \
        "Holds with 2 clamps at 310 N."
    assert verdict_line({"best": {"p": 0.0772, "layout_id": 4}}) == "best p = 0.0772, safety factor 13 (layout 4)"
    assert verdict_line({"best": None, "counts": {"layouts_evaluated": 0}}) == \
        "no accessible force-closure layout among 0 evaluated"
