"""The Dask engine on a real cluster: a scheduler and worker processes started on loopback.

The cluster is the one a user would start by hand (``dask scheduler`` and two ``dask worker``
processes, talking TCP on 127.0.0.1), each started in its own empty working directory and told
nothing of the client's folders: batch tasks carry the part's bytes and bring their report files
back. The same tasks through it must give the same records as the local process pool.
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
    """``dask scheduler`` plus two ``dask worker --nthreads 1``, separate processes in empty folders."""
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    worker = [sys.executable, "-m", "distributed.cli.dask_worker"]
    log = (folder / "cluster.log").open("w")
    homes = [tmp_path_factory.mktemp(name) for name in ("scheduler-home", "worker-a", "worker-b")]
    procs = [subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched_file)], env=_env(), stdout=log, stderr=log,
                              cwd=homes[0])]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), "the scheduler did not start"
        for home in homes[1:]:
            procs.append(subprocess.Popen([*worker, "--scheduler-file", str(sched_file), "--nworkers", "1",
                                           "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                                           "--local-directory", str(home / "dask-scratch")],
                                          env=_env(), stdout=log, stderr=log, cwd=home))
        import distributed

        with distributed.Client(scheduler_file=str(sched_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield str(sched_file)
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                # a dask worker's graceful close can take several seconds; nothing here needs it
                proc.wait(timeout=3)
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


def test_real_studies_identical_through_dask_and_local_after_a_worker_is_killed(
        scheduler_file, realparts_dir, tmp_path, monkeypatch):
    """3 small real studies: the same batch.csv and layouts.csv as the local engine, with one worker
    killed mid-batch; a rerun is served from the client's store.

    The client works in its own folder with relative paths; the workers run elsewhere, so a task
    that needed the client's paths would fail.
    """
    import signal
    import threading

    import distributed
    import trimesh

    from fixturekit.config import StudyConfig

    client_home = tmp_path / "client"
    (client_home / "in").mkdir(parents=True)
    monkeypatch.chdir(client_home)
    for name in ("7_8ths_cube.stl", "20mm-xyz-cube.stl"):
        (client_home / "in" / name).write_bytes((realparts_dir / name).read_bytes())
    trimesh.creation.box((40.0, 30.0, 20.0)).export(client_home / "in" / "block.stl")
    parts = ["in/7_8ths_cube.stl", "in/20mm-xyz-cube.stl", "in/block.stl"]
    config = StudyConfig().replace(**{"candidates.max_per_face": 2, "search.strategy": "exhaustive",
                                      "search.refine_rounds": 0, "search.max_seconds": 120.0,
                                      "fixture.scheme": "free", "fixture.analysis_top": 3})
    local = run_batch(parts, "local", config, workers=1)  # the local engine in this process: no pool to start

    killed = []
    with distributed.Client(scheduler_file=scheduler_file, timeout=60) as control:
        pids = control.run(os.getpid)

        def kill_a_busy_worker():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                busy = [addr for addr, keys in control.processing().items()
                        if any(str(k).startswith("fixturekit-") for k in keys)]
                if busy:
                    time.sleep(0.5)                              # mid-study, not at its start
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(busy[0])
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        dask = run_batch(parts, "dask", config, engine="dask", scheduler=_address(scheduler_file))
        killer.join()
        assert killed, "no worker was busy after the first part finished"
        again = run_batch(parts, "dask", config, engine="dask", scheduler=_address(scheduler_file))
    assert list(dask["status"]) == ["ok", "ok", "ok"], dask["error"].tolist()
    assert again["cached"].all()
    cols = [c for c in BATCH_COLUMNS if c != "seconds"]
    # counts, statuses, errors, layout ids exactly; p to 1e-12 (the last bits of an LP solution
    # may depend on what the worker process solved before)
    pd.testing.assert_frame_equal(local[cols], dask[cols], check_exact=False, rtol=1e-12)
    assert list(local["status"]) == ["ok", "ok", "ok"]
    a_csv = pd.read_csv(client_home / "local" / "batch.csv", keep_default_na=False)
    b_csv = pd.read_csv(client_home / "dask" / "batch.csv", keep_default_na=False)   # the rerun's: cached
    same = [c for c in cols if c != "cached"]
    pd.testing.assert_frame_equal(a_csv[same], b_csv[same], check_exact=False, rtol=1e-12)
    for report in local["report"]:
        a = pd.read_csv(client_home / "local" / report.replace("report.html", "layouts.csv"))
        b = pd.read_csv(client_home / "dask" / report.replace("report.html", "layouts.csv"))
        pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12)
        assert a["rank"].notna().any()
        assert (client_home / "dask" / report).is_file()
    assert (client_home / "dask" / "assets").is_dir()
