"""Drive Debian's Chromium headless through playwright, offline, recording every request.

Tests never download a browser: they use ``/usr/bin/chromium`` (``.ci/run`` installs Debian's
``chromium`` package). When it is missing the browser tests skip, or fail when
``FIXTUREKIT_REQUIRE_BROWSER=1`` (CI sets it) so a missing browser cannot pass unnoticed.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")

#: flags for a quiet, offline, reproducible headless run (no GPU: WebGL runs in software)
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--mute-audio",
)


def require_chromium() -> Path:
    """The Chromium binary; skips the test (or fails under FIXTUREKIT_REQUIRE_BROWSER=1) without it."""
    problem = None
    if not CHROMIUM.exists():
        problem = f"{CHROMIUM} is missing (apt-get install chromium)"
    else:
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            problem = "the python package playwright is missing"
    if problem:
        if os.environ.get("FIXTUREKIT_REQUIRE_BROWSER") == "1":
            pytest.fail(f"browser tests required but {problem}")
        pytest.skip(problem)
    return CHROMIUM


@dataclass
class PageLog:
    """What a page did: console messages, uncaught errors and every request URL."""

    console: list[tuple[str, str]] = field(default_factory=list)
    page_errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)

    @property
    def console_errors(self) -> list[str]:
        return [text for kind, text in self.console if kind == "error"]

    @property
    def network_requests(self) -> list[str]:
        """Requests to anything but the local file and inline data."""
        return [u for u in self.requests if not u.startswith(("file://", "data:", "about:", "blob:"))]


@contextlib.contextmanager
def open_page(url: str, *, viewport: tuple[int, int] = (1400, 1000)) -> Iterator[tuple[object, PageLog]]:
    """Open ``url`` in a fresh headless Chromium profile; yields (playwright page, PageLog).

    Every request is recorded, and any request that is not ``file:`` or ``data:`` is aborted,
    so a page that tries the network cannot succeed by reaching it.
    """
    from playwright.sync_api import sync_playwright

    require_chromium()
    profile = tempfile.mkdtemp(prefix="fixturekit-chromium-")
    log = PageLog()
    try:
        with sync_playwright() as pw:
            context = pw.chromium.launch_persistent_context(
                profile, executable_path=str(CHROMIUM), headless=True, args=list(CHROMIUM_ARGS),
                viewport={"width": viewport[0], "height": viewport[1]}, offline=True,
                service_workers="block")
            try:
                def route(r):
                    log.requests.append(r.request.url)
                    if r.request.url.startswith(("file://", "data:")):
                        r.continue_()
                    else:
                        r.abort()

                context.route("**/*", route)
                page = context.pages[0] if context.pages else context.new_page()
                page.on("console", lambda m: log.console.append((m.type, m.text)))
                page.on("pageerror", lambda e: log.page_errors.append(str(e)))
                page.goto(url, wait_until="load")
                yield page, log
            finally:
                context.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def wait_for(page, expression: str, *, timeout_s: float = 90.0, poll_s: float = 0.1) -> None:
    """Poll the JavaScript ``expression`` until it is truthy.

    Playwright's ``wait_for_function`` compiles its predicate with ``eval`` inside the page,
    which the report's Content-Security-Policy forbids; ``page.evaluate`` is not subject to it.
    """
    import time

    deadline = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s:g} s waiting for {expression}")
        page.wait_for_timeout(poll_s * 1000)
