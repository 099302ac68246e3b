"""The Dask engine on a real cluster: a scheduler and worker processes started on loopback.

The cluster is the one a user would start by hand (``dask scheduler`` and ``dask worker`` as
subprocesses, talking TCP on 127.0.0.1); the same tasks through it must give the same records as
the local process pool.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import batch_tasks
import pandas as pd
import pytest

from fixturekit.errors import ConfigError
from fixturekit.runs.batch import BATCH_COLUMNS, run_batch
from fixturekit.runs.engines import DaskEngine, LocalEngine

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent

pytestmark = pytest.mark.slow


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS)])
    return env


@pytest.fixture(scope="module")
def scheduler_file(tmp_path_factory):
    """``dask scheduler`` plus ``dask worker --nworkers 2 --nthreads 1``, as separate processes."""
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    worker = [sys.executable, "-m", "distributed.cli.dask_worker"]
    log = (folder / "cluster.log").open("w")
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], env=_env(), stdout=log, stderr=log)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), "the scheduler did not start"
        procs.append(subprocess.Popen([*worker, "--scheduler-file", str(sched_file), "--nworkers", "2",
                                       "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                                       "--local-directory", str(folder / "work")],
                                      env=_env(), stdout=log, stderr=log))
        import distributed

        with distributed.Client(scheduler_file=str(sched_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield str(sched_file)
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()


def _address(scheduler_file: str) -> str:
    return json.loads(Path(scheduler_file).read_text())["address"]


def _parts(folder: Path, n: int) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        p = folder / f"p{i}.stl"
        p.write_bytes(b"bad part" if i == 2 else f"part number {i}".encode())
        paths.append(str(p))
    return paths


def test_tasks_run_on_the_cluster_workers(scheduler_file):
    tasks = [(i, (f"p{i}.stl", {}, "")) for i in range(6)]
    with DaskEngine(_address(scheduler_file)) as engine:
        assert engine.workers == 2
        got = dict(engine.map_unordered(batch_tasks.pid_task, tasks))
    assert sorted(got) == list(range(6))
    pids = {r["pid"] for r in got.values()}
    assert len(pids) == 2 and os.getpid() not in pids


def test_a_raising_task_is_a_failed_record(scheduler_file):
    with DaskEngine(scheduler_file) as engine:  # the scheduler file works as the address too
        (key, record), = engine.map_unordered(batch_tasks.raising_task, [("k", ("a.stl", {}, ""))])
    assert key == "k" and record["status"] == "failed"
    assert record["error"] == "internal error: RuntimeError: boom on a.stl"


def test_same_batch_same_rows_as_the_local_engine(scheduler_file, tmp_path):
    paths = _parts(tmp_path / "in", 5)
    local = run_batch(paths, tmp_path / "local", workers=2, task=batch_tasks.digest_task)
    dask = run_batch(paths, tmp_path / "dask", engine="dask", scheduler=_address(scheduler_file),
                     task=batch_tasks.digest_task)
    cols = [c for c in BATCH_COLUMNS if c != "seconds"]
    pd.testing.assert_frame_equal(local[cols], dask[cols])
    assert list(local["status"]) == ["ok", "ok", "failed", "ok", "ok"]


def test_unreachable_scheduler_is_a_config_error():
    with pytest.raises(ConfigError, match="cannot connect"):
        DaskEngine("tcp://127.0.0.1:9", timeout=1.0)


def test_local_cluster_when_no_scheduler_is_given():
    tasks = [(i, (f"p{i}.stl", {}, "")) for i in range(4)]
    with DaskEngine(None, workers=2) as engine:
        got = dict(engine.map_unordered(batch_tasks.pid_task, tasks))
    with LocalEngine(2) as local:
        ref = dict(local.map_unordered(batch_tasks.pid_task, tasks))
    assert sorted(got) == sorted(ref)
    assert {r["part"] for r in got.values()} == {r["part"] for r in ref.values()}
    assert len({r["pid"] for r in got.values()}) == 2


def test_real_studies_identical_through_dask_and_local(scheduler_file, realparts_dir, tmp_path):
    """Real studies on two small real parts and a truncated one: same batch.csv, same layouts."""
    toml = tmp_path / "small.toml"
    toml.write_text('[candidates]\nmax_per_face = 2\n[search]\nstrategy = "exhaustive"\n'
                    'refine_rounds = 0\nmax_seconds = 120.0\n')
    bad = tmp_path / "truncated.stl"
    data = (realparts_dir / "20mm-xyz-cube.stl").read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    parts = [str(realparts_dir / "7_8ths_cube.stl"), str(bad), str(realparts_dir / "20mm-xyz-cube.stl")]
    tables = {}
    for name, extra in (("local", ["--workers", "2"]), ("dask", ["--engine", "dask", "--scheduler",
                                                                _address(scheduler_file)])):
        out = tmp_path / name
        proc = subprocess.run([sys.executable, "-m", "fixturekit", "--quiet", "batch", *parts, "--out", str(out),
                               "--config", str(toml), *extra], capture_output=True, text=True, env=_env(),
                              timeout=600)
        assert proc.returncode == 1, proc.stderr  # the truncated part failed, the others finished
        tables[name] = pd.read_csv(out / "batch.csv", keep_default_na=False)
    cols = [c for c in BATCH_COLUMNS if c != "seconds"]
    # counts, statuses, errors, layout ids exactly; p to 1e-12 (the last bits of an LP solution
    # may depend on what the worker process solved before)
    pd.testing.assert_frame_equal(tables["local"][cols], tables["dask"][cols], check_exact=False, rtol=1e-12)
    assert list(tables["local"]["status"]) == ["ok", "failed", "ok"]
    for report in tables["local"]["report"][[0, 2]]:
        a = pd.read_csv(tmp_path / "local" / report.replace("report.html", "layouts.csv"))
        b = pd.read_csv(tmp_path / "dask" / report.replace("report.html", "layouts.csv"))
        pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12)
        assert a["rank"].notna().any()
