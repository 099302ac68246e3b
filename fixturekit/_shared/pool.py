"""The one process pool: spawned workers with one BLAS thread each, which die with their parent.

Both the study's workers (:class:`fixturekit.study.workers.StudyWorkers`) and the batch runner's
local engine (:class:`fixturekit.runs.engines.LocalEngine`) run on :class:`WorkerPool`:

- processes start with ``spawn`` (or ``forkserver``), never ``fork``: forking a parent that has
  imported cvxpy, FCL or a BLAS thread pool is not safe. A ``forkserver`` pool may name
  ``preload`` modules: the server process (started with one BLAS thread, and forking nothing but
  itself, single-threaded) imports them once, and every worker forked from it starts with them
  imported, instead of each worker importing them again (seconds of CPU each, on the same cores
  the work needs);
- each worker limits BLAS to one thread before any numerical import (W workers use W cores, not
  W times the BLAS pool) and ends itself when the process that started it dies (a thread waiting
  on the parent's sentinel; on Linux also SIGKILL from the kernel for a spawned worker), so a
  killed run leaves no worker writing behind it;
- before the first process starts, :func:`check_spawn_safe` makes sure the workers will not
  re-run the caller's script: a spawned worker imports the main module again, so a script that
  starts workers from its top level without an ``if __name__ == "__main__":`` guard, or one read
  from stdin, would fail in every worker with an obscure "worker died". Those callers get
  :class:`fixturekit.errors.SpawnUnsafe` at once, with one line saying what to do. Interactive
  sessions, notebooks and ``python -c`` have no main file to re-run and work.
"""

from __future__ import annotations

import ast
import concurrent.futures as cf
import functools
import logging
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

from ..errors import ConfigError, SpawnUnsafe

__all__ = ["START_METHODS", "THREAD_LIMITS", "WorkerPool", "check_spawn_safe", "init_worker"]

log = logging.getLogger(__name__)

#: start methods a pool may use ("fork" is refused, see the module notes)
START_METHODS = ("spawn", "forkserver")

#: environment a worker sets before any numerical import: one thread per worker
THREAD_LIMITS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")

#: prctl option: the signal a process gets when its parent dies
_PR_SET_PDEATHSIG = 1


def init_worker() -> None:
    """Runs first in every worker: one BLAS thread, and die with the parent."""
    for name in THREAD_LIMITS:
        os.environ.setdefault(name, "1")
    parent = multiprocessing.parent_process()
    if parent is not None:
        # a forked worker's parent process is the forkserver, which outlives a killed client (the
        # workers hold it open): watch the process that started the pool instead
        threading.Thread(target=_die_with, args=(parent,), name="die-with-parent", daemon=True).start()
    if sys.platform.startswith("linux"):
        # a parent killed with SIGKILL cannot stop its workers; without this they would finish
        # their task and write into a staging folder that the next run has already cleared
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: only the clean-up differs
            pass


def _start_forkserver(preload: tuple[str, ...]) -> None:
    """Start this process's forkserver (once) with one BLAS thread and ``preload`` imported."""
    from multiprocessing import forkserver

    if preload:
        forkserver.set_forkserver_preload(list(preload))
    # the server inherits this process's environment when it starts: one BLAS thread from its
    # first import on (the workers it forks keep it); this process's own setting is put back
    saved = {name: os.environ.get(name) for name in THREAD_LIMITS}
    for name in THREAD_LIMITS:
        os.environ.setdefault(name, "1")
    try:
        forkserver.ensure_running()
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _die_with(parent) -> None:
    parent.join()                   # returns when the parent has exited, however it ended
    os.kill(os.getpid(), signal.SIGKILL)


def _is_main_guard(node: ast.AST) -> bool:
    """``if __name__ == "__main__":`` (either operand order)."""
    if not (isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and len(node.test.ops) == 1
            and isinstance(node.test.ops[0], ast.Eq)):
        return False
    sides = [node.test.left, *node.test.comparators]
    return (any(isinstance(s, ast.Name) and s.id == "__name__" for s in sides)
            and any(isinstance(s, ast.Constant) and s.value == "__main__" for s in sides))


@functools.cache
def _guarded_lines(path: str, mtime: float) -> tuple[tuple[int, int], ...] | None:
    """Line ranges of the ``if __name__ == "__main__":`` blocks of a script (None: unreadable)."""
    try:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, UnicodeDecodeError, ValueError):
        return None
    return tuple((n.lineno, n.end_lineno or n.lineno) for n in ast.walk(tree) if _is_main_guard(n))


def _main_line() -> int | None:
    """The line of the main module's top level that is running now, or None (not called from it)."""
    main = sys.modules.get("__main__")
    if main is None:
        return None
    frame = sys._getframe(1)
    line = None
    while frame is not None:
        if frame.f_globals is vars(main) and frame.f_code.co_name == "<module>":
            line = frame.f_lineno
        frame = frame.f_back
    return line


def check_spawn_safe(what: str = "worker processes") -> None:
    """Raise SpawnUnsafe when spawned workers would re-run the caller's script.

    Parameters
    ----------
    what : str
        What is starting the workers, for the message (``"workers=2"``).

    Raises
    ------
    SpawnUnsafe
        The main module was read from stdin, or the call comes from a script's top level outside
        an ``if __name__ == "__main__":`` block.
    """
    if multiprocessing.parent_process() is not None:
        return                      # a worker's own pool (never from a re-run script: the parent checked)
    main = sys.modules.get("__main__")
    spec_name = getattr(getattr(main, "__spec__", None), "name", None)
    if spec_name is not None and (spec_name == "__main__" or spec_name.endswith(".__main__")):
        return                      # python -m package: multiprocessing does not re-run a __main__ module
    path = getattr(main, "__file__", None)
    if main is None or path is None:
        return                      # interactive, a notebook, python -c: nothing to re-run
    if not Path(path).is_file():
        raise SpawnUnsafe(f"{what} cannot start from a script read from {path}: each worker process "
                          "would have to re-run it; save it to a file with the call under "
                          "'if __name__ == \"__main__\":', or use workers=1")
    line = _main_line()
    if line is None:
        return                      # called from a function the script's guarded code called
    try:
        guards = _guarded_lines(str(Path(path).resolve()), os.path.getmtime(path))
    except OSError:
        return
    if guards is None or any(a <= line <= b for a, b in guards):
        return
    raise SpawnUnsafe(f"{what} starts worker processes, which re-run {Path(path).name} from the top: put "
                      f"the call on line {line} under 'if __name__ == \"__main__\":', or use workers=1")


class WorkerPool:
    """A :class:`concurrent.futures.ProcessPoolExecutor` of spawned, single-threaded workers.

    Parameters
    ----------
    workers : int
        Worker processes (>= 1; a pool of one is a real process too).
    start_method : str
        ``"spawn"`` (default) or ``"forkserver"``.
    what : str
        What starts the workers, for :func:`check_spawn_safe`'s message.
    preload : sequence of str
        With ``"forkserver"``: modules the server imports once, before it forks any worker (they
        take effect when this process starts its server, with the first such pool). Where the
        platform has no forkserver, the pool spawns its workers instead.

    Raises
    ------
    ConfigError
        A bad worker count or start method.
    SpawnUnsafe
        From :func:`check_spawn_safe`, before any process starts.

    Notes
    -----
    The executor is created on first use and again by :meth:`restart` (after a worker died and
    broke it). Use as a context manager; :meth:`close` ends the processes.
    """

    def __init__(self, workers: int, *, start_method: str = "spawn", what: str | None = None,
                 preload: Sequence[str] = ()) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
        if start_method not in START_METHODS:
            raise ConfigError(f"start_method must be 'spawn' or 'forkserver', got {start_method!r}")
        check_spawn_safe(what or f"workers={workers}")
        if start_method == "forkserver" and "forkserver" not in multiprocessing.get_all_start_methods():
            start_method = "spawn"
        self.workers = workers
        self.start_method = start_method
        self._preload = tuple(preload)
        self._context = multiprocessing.get_context(start_method)
        self._executor: cf.ProcessPoolExecutor | None = None

    def _pool(self) -> cf.ProcessPoolExecutor:
        if self._executor is None:
            if self.start_method == "forkserver":
                _start_forkserver(self._preload)
            self._executor = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._context,
                                                    initializer=init_worker)
        return self._executor

    def submit(self, fn: Callable, /, *args, **kwargs) -> cf.Future:
        """``fn(*args, **kwargs)`` in a worker (fn and its arguments must pickle)."""
        return self._pool().submit(fn, *args, **kwargs)

    def restart(self) -> None:
        """Drop the current processes (a broken pool) without waiting; the next submit starts new ones."""
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None

    def close(self, wait: bool = True) -> None:
        """End the processes (idempotent); tasks not started are cancelled."""
        if self._executor is not None:
            self._executor.shutdown(wait=wait, cancel_futures=True)
            self._executor = None

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
