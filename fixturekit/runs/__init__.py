"""Many studies at once: batches of parts and what-if sweeps, on local processes or Dask, resumable.

- :mod:`.batch`: the task a worker runs (:func:`~.batch.study_task`), jobs, the runner shared by
  batch and sweep, and :func:`~.batch.run_batch`.
- :mod:`.sweep`: the grid of configuration variants and :func:`~.sweep.run_sweep`.
- :mod:`.engines`: where tasks run (:class:`~.engines.LocalEngine`, :class:`~.engines.DaskEngine`).
- :mod:`.store`: the SQLite results store that makes a rerun skip finished work.

Nothing here parses arguments or prints; the commands around it are in :mod:`fixturekit.cli`.
The names below are imported on first use, so that a worker process that only needs
:mod:`.engines` does not load pandas and the report's stack.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "run_batch": "batch",
    "study_task": "batch",
    "BATCH_COLUMNS": "batch",
    "run_sweep": "sweep",
    "sweep_grid": "sweep",
    "read_sweep_table": "sweep",
    "make_engine": "engines",
    "LocalEngine": "engines",
    "DaskEngine": "engines",
    "ResultStore": "store",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'fixturekit.runs' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
