"""The web HMI and the pilot app in a real headless Chromium: define, generate, approve, accept.

The definition web app runs in-process on uvicorn (a free 127.0.0.1 port) with the real repository, the
real notifications core on an in-memory bus and a fake calculator (the calculation adapter is not part
of this test). Screenshots are saved under the test's tmp dir.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from services.definition.access import create_actor
from services.definition.notifier import BusNotifier
from services.definition.repository import SqliteRepository
from services.definition.settings import DefinitionSettings
from services.definition.usecases import Missions
from services.definition.web.service import WebServer, create_app
from services.notifications.service import Notifications
from services.notifications.store import NotificationStore
from shared.bus.memory import InMemoryBus

pytestmark = pytest.mark.slow

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="session")
def chromium() -> Path:
    """Debian's chromium; installed with apt-get when missing and we are root, else the test is skipped."""
    if not CHROMIUM.exists():
        if os.geteuid() != 0 or shutil.which("apt-get") is None:
            pytest.skip("/usr/bin/chromium is missing and we cannot install it (not root or no apt-get)")
        try:
            subprocess.run(
                [
                    "sh",
                    "-c",
                    "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium",
                ],
                check=True,
                timeout=900,
                capture_output=True,
            )
        except (subprocess.SubprocessError, OSError) as exc:
            pytest.skip(f"installing chromium with apt-get failed: {exc}")
    if not CHROMIUM.exists():
        pytest.skip("apt-get ran but /usr/bin/chromium is still missing")
    return CHROMIUM


@pytest.fixture
def site(tmp_path: Path) -> Iterator[dict[str, Any]]:
    spec = importlib.util.spec_from_file_location(
        "fake_calc", Path(__file__).parents[1] / "unit" / "definition" / "fake_calc.py"
    )
    assert spec and spec.loader
    fake_calc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fake_calc)
    bus = InMemoryBus()
    repo = SqliteRepository(tmp_path / "missions.sqlite3")
    store = NotificationStore(tmp_path / "notifications.sqlite3")
    handles = Notifications(bus, store).declare()
    missions = Missions(repo, fake_calc.FakeCalculator(), BusNotifier(bus))
    tokens = {
        "alice": create_actor(repo, "alice", "user", "Alice"),
        "p1": create_actor(repo, "p1", "pilot", "Pat"),
    }
    server = WebServer(create_app(missions, DefinitionSettings()), "127.0.0.1", 0).start()
    try:
        yield {"url": server.url, "tokens": tokens}
    finally:
        server.close()
        for handle in handles:
            handle.close()
        bus.close()
        store.close()
        repo.close()


def test_define_generate_approve_accept_in_a_browser(
    chromium: Path, site: dict[str, Any], tmp_path: Path
) -> None:
    from playwright.sync_api import expect, sync_playwright

    shots = tmp_path / "screenshots"
    shots.mkdir()
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(chromium), args=ARGS, headless=True)
        try:
            author = browser.new_page(viewport={"width": 1400, "height": 900})
            author.on("pageerror", lambda exc: errors.append(str(exc)))
            author.goto(site["url"] + "/")
            author.fill("#token", site["tokens"]["alice"])
            author.click("#signin")
            expect(author.locator("#whoami")).to_contain_text("Alice")
            author.click("#new")
            expect(author.locator("#state")).to_have_text("DRAFT")
            # the inspection form is rendered from the schema: change the shape kind and back
            expect(
                author.locator(
                    "#inspection-form select[data-field='inspection.kind'], "
                    "#inspection-form select[data-field='shape.kind']"
                ).first
            ).to_be_visible()
            author.screenshot(path=str(shots / "1-draft.png"))
            author.click("#generate")
            expect(author.locator("#state")).to_have_text("CALCULATED")
            expect(author.locator("#duration")).to_have_text("1 min 2 s")
            author.screenshot(path=str(shots / "2-calculated.png"))
            author.select_option("#pilot-select", "p1")
            author.click("#approve")
            expect(author.locator("#state")).to_have_text("APPROVED")
            author.screenshot(path=str(shots / "3-approved.png"))

            pilot = browser.new_page(viewport={"width": 1300, "height": 900})
            pilot.on("pageerror", lambda exc: errors.append(str(exc)))
            pilot.goto(site["url"] + "/pilot")
            pilot.fill("#token", site["tokens"]["p1"])
            pilot.click("#signin")
            expect(pilot.locator("#inbox li")).to_have_count(1)
            expect(pilot.locator("#inbox li")).to_contain_text("vehicle sim-1")
            pilot.locator("#missions li a").first.click()
            expect(pilot.locator("#state")).to_have_text("APPROVED")
            pilot.screenshot(path=str(shots / "4-pilot-preview.png"))
            pilot.click("#accept")
            expect(pilot.locator("#state")).to_have_text("ACCEPTED")
            pilot.screenshot(path=str(shots / "5-pilot-accepted.png"))

            author.locator("#mission-list li a").first.click()
            expect(author.locator("#state")).to_have_text("ACCEPTED")
            author.screenshot(path=str(shots / "6-author-sees-accepted.png"))
        finally:
            browser.close()
    assert not errors, errors
    assert sorted(p.name for p in shots.iterdir()) == [
        "1-draft.png",
        "2-calculated.png",
        "3-approved.png",
        "4-pilot-preview.png",
        "5-pilot-accepted.png",
        "6-author-sees-accepted.png",
    ]
