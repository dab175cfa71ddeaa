"""The camera preview panel in a real headless Chromium: the HMI and the pilot app show the rendered view
of the selected waypoint, chosen from the list or by a click on the map view.

The definition web app runs in-process on uvicorn (127.0.0.1, a free port) with the real repository, the
notifications core on an in-memory bus and the fake calculator of the unit tests.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from services.definition.access import create_actor
from services.definition.notifier import BusNotifier
from services.definition.repository import SqliteRepository
from services.definition.usecases import Missions
from services.definition.web.service import WebServer, create_app
from services.notifications.service import Notifications
from services.notifications.store import NotificationStore
from shared.bus.memory import InMemoryBus
from shared.config import DefinitionSettings

pytestmark = pytest.mark.slow

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]
TIMEOUT_MS = 15_000


@pytest.fixture
def site(tmp_path: Path) -> Iterator[dict[str, Any]]:
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is missing (tests/e2e/test_browser.py installs it)")
    pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    spec = importlib.util.spec_from_file_location(
        "fake_calc", Path(__file__).parents[2] / "unit" / "definition" / "fake_calc.py"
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


def loaded_image(page: Any) -> int:
    """The natural width of the preview image once it is decoded (0 while none is shown)."""
    return int(page.evaluate("() => { const i = document.getElementById('preview-img'); "
                             "return i.complete && !i.hidden ? i.naturalWidth : 0; }"))


def test_the_preview_follows_the_selected_waypoint(site: dict[str, Any], tmp_path: Path) -> None:
    from playwright.sync_api import expect, sync_playwright

    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        try:
            author = browser.new_page(viewport={"width": 1400, "height": 1000})
            author.set_default_timeout(TIMEOUT_MS)
            author.on("pageerror", lambda exc: errors.append(str(exc)))
            author.goto(site["url"] + "/")
            author.fill("#token", site["tokens"]["alice"])
            author.click("#signin")
            expect(author.locator("#whoami")).to_contain_text("Alice")
            author.click("#new")
            expect(author.locator("#state")).to_have_text("DRAFT")
            expect(author.locator("#preview-caption")).to_contain_text("generate the mission")
            author.click("#generate")
            expect(author.locator("#state")).to_have_text("CALCULATED")
            # the first inspection waypoint is shown by itself, with the sensor measuring there
            expect(author.locator("#preview-caption")).to_contain_text("waypoint #1 (inspection)")
            expect(author.locator("#preview-caption")).to_contain_text("cam (optical)")
            author.wait_for_function("() => document.getElementById('preview-img').naturalWidth === 480")
            first = author.locator("#preview-img").get_attribute("src")
            author.select_option("#preview-waypoint", "2")
            expect(author.locator("#preview-caption")).to_contain_text("waypoint #2 (landing)")
            assert author.locator("#preview-img").get_attribute("src") != first

            # a click on waypoint #1 of the map view selects it again
            point = author.evaluate(
                "() => { const c = document.getElementById('view2d'), r = c.getBoundingClientRect();"
                " const [u, v] = c.toPixel([30, 40, 15]);"
                " return [r.left + u * r.width / c.width, r.top + v * r.height / c.height]; }"
            )
            author.mouse.click(point[0], point[1])
            expect(author.locator("#preview-caption")).to_contain_text("waypoint #1 (inspection)")
            expect(author.locator("#preview-waypoint")).to_have_value("1")
            author.wait_for_function("() => document.getElementById('preview-img').naturalWidth === 480")
            author.screenshot(path=str(tmp_path / "author-preview.png"))

            author.select_option("#pilot-select", "p1")
            author.click("#approve")
            expect(author.locator("#state")).to_have_text("APPROVED")

            pilot = browser.new_page(viewport={"width": 1300, "height": 1000})
            pilot.set_default_timeout(TIMEOUT_MS)
            pilot.on("pageerror", lambda exc: errors.append(str(exc)))
            pilot.goto(site["url"] + "/pilot")
            pilot.fill("#token", site["tokens"]["p1"])
            pilot.click("#signin")
            pilot.locator("#missions li a").first.click()
            expect(pilot.locator("#state")).to_have_text("APPROVED")
            expect(pilot.locator("#preview-caption")).to_contain_text("waypoint #1 (inspection)")
            pilot.wait_for_function("() => document.getElementById('preview-img').naturalWidth === 480")
            assert loaded_image(pilot) == 480
            pilot.screenshot(path=str(tmp_path / "pilot-preview.png"))
        finally:
            browser.close()
    assert not errors, errors
