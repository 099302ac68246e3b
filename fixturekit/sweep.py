"""Deprecated: use :mod:`fixturekit.runs.sweep` (or ``fixturekit.run_sweep``).

Kept so that scripts written against ``fixturekit.sweep`` keep working; it re-exports the public
names of :mod:`fixturekit.runs.sweep`.
"""

from __future__ import annotations

import warnings

from .config import parse_sets  # noqa: F401
from .report.sweep_page import sweep_html  # noqa: F401
from .runs.sweep import *  # noqa: F403
from .runs.sweep import __all__  # noqa: F401

warnings.warn("fixturekit.sweep is deprecated; import from fixturekit.runs.sweep (or use fixturekit.run_sweep)",
              DeprecationWarning, stacklevel=2)
