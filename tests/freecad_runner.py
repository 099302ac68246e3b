"""Run scripts in Debian's FreeCAD 0.20 (``freecadcmd``, and the GUI under ``xvfb-run``).

FreeCAD runs Debian's Python with Debian's numpy, so the scripts run there import only the
installed workbench (``fixturekit_freecad``), which calls the ``fixturekit`` command. Each test
session installs the workbench into a private ``$HOME`` with ``fixturekit freecad install``.

``freecadcmd script.py`` exits 0 even when the script raises, so scripts run through
``-c "exec(open(...).read())"`` and write a results file the tests assert on.

Without FreeCAD (or xvfb-run, for the GUI test) the tests skip, or fail when
``FIXTUREKIT_REQUIRE_FREECAD=1`` (``.ci/run`` sets it; ``tests/run.sh`` installs Debian's
``freecad`` and ``xvfb`` when it runs as root).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

FREECADCMD = "freecadcmd"
FREECAD_GUI = "freecad"
XVFB_RUN = "xvfb-run"
SCRIPTS = Path(__file__).resolve().parent / "freecad_scripts"


def require(*programs: str) -> None:
    """Skip (or fail under FIXTUREKIT_REQUIRE_FREECAD=1) unless every program is on PATH."""
    missing = [p for p in programs if shutil.which(p) is None]
    if missing:
        problem = f"{', '.join(missing)} not installed (apt-get install freecad xvfb)"
        if os.environ.get("FIXTUREKIT_REQUIRE_FREECAD") == "1":
            pytest.fail(f"FreeCAD tests required but {problem}")
        pytest.skip(problem)


def environment(home: Path, out: Path) -> dict:
    """FreeCAD's environment: a private HOME (its user Mod folder), the script's output folder."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(HOME=str(home), FK_TEST_OUT=str(out), QT_QPA_PLATFORM=env.get("QT_QPA_PLATFORM", ""),
               # FreeCAD's start page is a Qt WebEngine page, which refuses to run as root without it
               QTWEBENGINE_CHROMIUM_FLAGS="--no-sandbox")
    if not env["QT_QPA_PLATFORM"]:
        del env["QT_QPA_PLATFORM"]
    return env


def run_headless(script: str, home: Path, out: Path, *, timeout: float = 300) -> dict:
    """Run ``freecad_scripts/SCRIPT`` in freecadcmd; returns the results.json it wrote."""
    out.mkdir(parents=True, exist_ok=True)
    code = f"exec(open({str(SCRIPTS / script)!r}).read())"
    proc = subprocess.run([FREECADCMD, "-c", code], env=environment(home, out), capture_output=True,
                          text=True, timeout=timeout, cwd=out, check=False)
    return _results(out, proc)


def run_gui(script: str, home: Path, out: Path, *, timeout: float = 300) -> dict:
    """Run ``freecad_scripts/SCRIPT`` in FreeCAD's GUI on a virtual screen; returns its results.json."""
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([XVFB_RUN, "-a", "-s", "-screen 0 1280x900x24", FREECAD_GUI, str(SCRIPTS / script)],
                          env=environment(home, out), capture_output=True, text=True, timeout=timeout,
                          cwd=out, check=False)
    return _results(out, proc)


def _results(out: Path, proc: subprocess.CompletedProcess) -> dict:
    path = out / "results.json"
    if not path.is_file():
        raise AssertionError(f"the FreeCAD script wrote no results (exit {proc.returncode}):\n"
                             f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return json.loads(path.read_text(encoding="utf-8"))
