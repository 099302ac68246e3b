"""Configurations the tests share.

``GRASP`` is the paper's grasp problem (``fixture.scheme = "free"``: layouts searched by p, each
contact a locator or a clamp); the tests of the search, the refinement and the closure pipeline use
it, since the default study (a 3-2-1 fixture on a baseplate, ranked by clamp force) is tested on its
own in test_default_fixture.py.
"""

from __future__ import annotations

from fixturekit.config import FixtureConfig, StudyConfig

GRASP = StudyConfig(fixture=FixtureConfig(scheme="free"))

#: the default study (the 3-2-1 scheme, ranked by clamp force) without what the tests that use it
#: are not about: one set-up pose instead of 3, no clamp-force refinement rounds, no hardware build.
#: The scheme, its clamping LPs, the fixture analysis and the ranking all run as by default.
FIXTURE_QUICK = StudyConfig().replace(**{"setup.poses": 1, "search.refine_rounds": 0, "hardware.build_top": 0})
#: the same as ``--set`` options of the command line
FIXTURE_QUICK_SETS = ("--set", "setup.poses=1", "--set", "search.refine_rounds=0", "--set", "hardware.build_top=0")
