"""Deprecated: use :mod:`fixturekit.runs.batch` (or ``fixturekit.run_batch``).

Kept so that scripts written against ``fixturekit.batch`` keep working; it re-exports the public
names of :mod:`fixturekit.runs.batch`.
"""

from __future__ import annotations

import warnings

from .report.batch_page import index_html  # noqa: F401
from .runs.batch import *  # noqa: F403
from .runs.batch import __all__  # noqa: F401

warnings.warn("fixturekit.batch is deprecated; import from fixturekit.runs.batch (or use fixturekit.run_batch)",
              DeprecationWarning, stacklevel=2)
