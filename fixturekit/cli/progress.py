"""Progress on the terminal: tqdm bars on a terminal, log lines otherwise, nothing when quiet.

The library reports progress through one protocol, ``progress(done, total, info)`` with
``info["stage"]`` naming the work (:mod:`fixturekit.progress`); the callbacks here draw it.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from ..runs.batch import LogProgress

__all__ = ["cli_progress", "progress_logging", "stage_progress"]

log = logging.getLogger("fixturekit")

Close = Callable[[], None]


def _none(done: int, total: int, info: Mapping[str, Any]) -> None:
    return None


def stage_progress(quiet: bool) -> tuple[Callable | None, Close]:
    """A study's progress: a bar per stage on a terminal, a log line every 5 s otherwise.

    Returns ``(progress, close)``; ``progress`` is None when quiet.
    """
    if quiet or not log.isEnabledFor(logging.INFO):
        return None, lambda: None
    if sys.stderr.isatty():
        bars: dict[str, tqdm] = {}

        def show(done: int, total: int, info: Mapping[str, Any]) -> None:
            stage = str(info.get("stage", ""))
            bar = bars.get(stage)
            if bar is None:
                bar = bars[stage] = tqdm(total=total, desc=stage, unit="layout", leave=False)
            bar.total = total
            bar.n = done
            bar.refresh()

        def close() -> None:
            for bar in bars.values():
                bar.close()

        return show, close

    last: dict[str, float] = {}

    def line(done: int, total: int, info: Mapping[str, Any]) -> None:
        stage = str(info.get("stage", ""))
        now = time.monotonic()
        if now - last.get(stage, 0.0) >= 5.0 or done >= total:
            last[stage] = now
            log.info("%s: %d/%d layouts", stage, done, total)

    return line, lambda: None


class _BarProgress:
    """A tqdm bar for a batch or sweep: counts, failures and an ETA."""

    def __init__(self, total: int) -> None:
        self.bar = tqdm(total=total, unit="part", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
        self.failed = self.cached = 0

    def __call__(self, done: int, total: int, row: Mapping[str, Any]) -> None:
        self.failed += row["status"] != "ok"
        self.cached += bool(row["cached"])
        self.bar.set_postfix_str(f"{self.failed} failed, {self.cached} cached, last {row.get('variant') or row['part']}",
                                 refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def cli_progress(total: int) -> tuple[Callable, Close]:
    """A batch's or sweep's progress: a bar on a terminal, log lines otherwise, none when quiet.

    Returns ``(progress, close)``.
    """
    if not log.isEnabledFor(logging.INFO):
        return _none, lambda: None
    if sys.stderr.isatty():
        bar = _BarProgress(total)
        return bar, bar.close
    return LogProgress(), lambda: None


def progress_logging(progress) -> contextlib.AbstractContextManager:
    """A context in which log lines go through the bar (so they do not break it), if one is shown."""
    if isinstance(progress, _BarProgress):
        return logging_redirect_tqdm(loggers=[log])
    return contextlib.nullcontext()
