"""The library's one progress protocol: ``progress(done, total, info)``.

Long work (a study's search, a batch, a sweep) takes an optional ``progress`` callable and calls
it as the work advances:

- ``done`` and ``total`` are counts of the stage's items (layouts scored, parts finished);
  ``total`` may grow while a budgeted search learns how much there is to do.
- ``info`` is a mapping with at least ``"stage"`` (what is being counted: ``"search (4 fixels)"``,
  ``"batch"``, ``"sweep"``). A batch or sweep adds the finished item's row (the fields of
  ``batch.csv``: ``part``, ``status``, ``error``, ``best_p``, ``seconds``, ``cached``, and a
  sweep's ``variant``).

The library only calls the callback; drawing bars or printing lines is the command line's job
(:mod:`fixturekit.cli.progress`). A callback must not raise.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["Progress"]

#: ``progress(done, total, info)``; ``info["stage"]`` names the work (see the module notes)
Progress = Callable[[int, int, Mapping[str, Any]], None]
