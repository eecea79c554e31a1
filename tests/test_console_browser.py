"""The operator console in a real headless Chromium (Debian's package, driven by Playwright).

Skips only when there is no browser and ``CI`` is unset; in CI a missing
browser fails.  The simulation is stepped through ``/api/control`` so that
every test sees the same mission regardless of machine speed.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from collabtask.sim import parse_scenario

CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
DOCS_IMG = Path(__file__).resolve().parents[1] / "docs" / "img"


def screenshot(page: Any, tmp_path: Path, name: str) -> None:
    """Save into the test's directory; also refresh docs/img when COLLABTASK_SCREENSHOTS is set."""
    page.screenshot(path=str(tmp_path / name))
    if os.environ.get("COLLABTASK_SCREENSHOTS"):
        DOCS_IMG.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(DOCS_IMG / name))


def _chromium() -> str | None:
    for name in (os.environ.get("COLLABTASK_CHROMIUM", ""), "chromium", "chromium-browser"):
        if name and (path := shutil.which(name)):
            return path
    return None


def _unavailable(why: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"browser tests must run in CI: {why} (run scripts/install-system-deps.sh)")
    pytest.skip(why)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    path = _chromium()
    if path is None:
        _unavailable("chromium is not installed")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, headless=True, args=CHROMIUM_FLAGS)
        yield b
        b.close()


class Server:
    """A console on an ephemeral loopback port, served by uvicorn in a thread."""

    def __init__(self, scenario: dict[str, Any]) -> None:
        import uvicorn

        from collabtask.console import SimBinding, create_app

        self.binding = SimBinding(parse_scenario(scenario), paused=True)
        app = create_app(self.binding, push_interval=0.05)
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.server = uvicorn.Server(
            uvicorn.Config(app, log_level="warning", ws="websockets-sansio", lifespan="on")
        )
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]})
        self.thread.start()
        ready = threading.Event()
        for _ in range(200):
            if self.server.started:
                break
            ready.wait(0.025)
        assert self.server.started, "uvicorn did not start"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def close(self) -> None:
        self.server.should_exit = True
        self.thread.join(10)
        self.sock.close()


@pytest.fixture
def serve() -> Iterator[Any]:
    servers: list[Server] = []

    def start(scenario: dict[str, Any]) -> Server:
        s = Server(scenario)
        servers.append(s)
        return s

    yield start
    for s in servers:
        s.close()


def step(page: Any, seconds: float) -> None:
    """Advance the simulation through the page's own API (runs on the server's loop)."""
    r = page.request.post(page.url + "api/control", data={"step": seconds})
    assert r.ok, r.text()


def open_console(browser: Any, server: Server) -> Any:
    page = browser.new_page(viewport={"width": 1500, "height": 950})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.errors = errors
    page.goto(server.url)
    page.wait_for_selector("#conn.up")
    return page


def inject_by_click(page: Any, template: str, x: float, y: float) -> str:
    """Click the map where world point (x, y) is drawn, choose the template, inject."""
    sx, sy = page.evaluate("([x, y]) => toScreen(x, y)", [x, y])
    page.click("#map", position={"x": sx, "y": sy})
    page.wait_for_selector("#pending-target")
    page.select_option("#template-select", template)
    assert not page.is_disabled("#inject-btn")
    page.click("#inject-btn")
    card = page.wait_for_selector(".task-card")
    group = card.get_attribute("data-group")
    assert group is not None
    return group


def test_click_to_inject_three_phase_task_assigned_and_completed(
    browser: Any, serve: Any, tmp_path: Path
) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    page.wait_for_selector('.vehicle[data-id="doug2"]')
    assert page.locator(".vehicle").count() == 3
    group = inject_by_click(page, "three-phase", 3180.0, 2790.0)
    (rec,) = server.binding.groups()
    assert rec.group == group
    # The click landed where the target was drawn (to within a pixel's worth of metres).
    assert abs(rec.request.x - 3180.0) < 25 and abs(rec.request.y - 2790.0) < 25
    step(page, 3.0)
    card = page.locator(f'.task-card[data-group="{group}"]')
    for role in ("verify", "act", "assess"):
        assert card.locator(".part", has_text=role).get_attribute("data-state") is not None
    page.wait_for_function(
        "g => [...document.querySelectorAll(`.task-card[data-group='${g}'] .part`)]"
        ".every(p => p.dataset.state === 'assigned')",
        arg=group,
    )
    assert page.locator(f'.corridor[data-task^="{group}/"]').count() == 3
    step(page, 19.0)  # between the first crossing (t=20) and the last (t=30): mid-mission
    page.wait_for_function(
        "g => document.querySelector(`.task-card[data-group='${g}'] .part[data-state='done']`)",
        arg=group,
    )
    page.click(f'.part[data-task="{group}/1"]')
    page.wait_for_selector(".heatmap.winner")
    page.wait_for_timeout(300)
    screenshot(page, tmp_path, "console.png")
    step(page, 20.0)
    page.wait_for_selector(f'.task-card[data-group="{group}"][data-state="done"]')
    assert page.locator(".msg[data-type='Complete']").count() >= 3
    # Each vehicle shows what its node accepted and refused: a clean run refuses nothing.
    net = page.locator('.vehicle[data-id="doug2"] .vehicle-net')
    page.wait_for_function(
        "() => +document.querySelector('.vehicle[data-id=\"doug2\"] .vehicle-net')"
        ".dataset.accepted > 0"
    )
    assert net.get_attribute("data-refused") == "0"
    assert (net.text_content() or "").startswith("rx ")
    assert page.errors == []


def test_retract_from_the_page(browser: Any, serve: Any) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    group = inject_by_click(page, "three-phase", 3000.0, 2800.0)
    step(page, 3.0)
    page.wait_for_selector(f'.task-card[data-group="{group}"][data-state="assigned"]')
    page.click(f'.task-card[data-group="{group}"] .retract-btn')
    page.wait_for_selector(f'.task-card[data-group="{group}"][data-state="retracted"]')
    step(page, 40.0)
    page.wait_for_selector(".msg[data-type='Retract']")
    assert server.binding.sim.executions == []
    assert page.locator(f'.task-card[data-group="{group}"] .retract-btn').count() == 0
    assert page.errors == []


def test_cost_heatmap_per_bidder_with_the_chosen_point(browser: Any, serve: Any) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    group = inject_by_click(page, "three-phase", 3180.0, 2790.0)
    step(page, 3.0)
    page.wait_for_selector(f'.part[data-task="{group}/0"][data-state="assigned"]')
    page.click(f'.part[data-task="{group}/0"]')
    page.wait_for_selector(".heatmap.winner")
    bidders = sorted(page.eval_on_selector_all(".heatmap", "els => els.map(e => e.dataset.bidder)"))
    assert bidders == ["doug2", "doug3", "doug4"]
    slot = next(s for s in server.binding.groups()[0].slots if s.index == 0)
    winner = page.get_attribute(".heatmap.winner", "data-bidder")
    assert winner == slot.assignee
    # One cell per (time, heading) sample and exactly one marked chosen point on the winner.
    axes = page.evaluate(
        "async (id) => (await (await fetch(`/api/costs?task=${encodeURIComponent(id)}`)).json()).axes",
        f"{group}/0",
    )
    samples = math.prod(int(a["count"]) for a in axes)
    assert samples > 8  # a time axis and a heading axis
    assert page.locator(".heatmap.winner rect:not(.chosen)").count() == samples
    assert page.locator(".heatmap.winner rect.chosen").count() == 1
    assert page.locator(".heatmap:not(.winner) rect.chosen").count() == 0
    assert page.errors == []


def test_lossy_team_lost_assignee_page_shows_challenge_and_reoffer(
    browser: Any, serve: Any, tmp_path: Path
) -> None:
    from test_console import lost_assignee_scenario

    data, victim = lost_assignee_scenario()
    server = serve(data)
    page = open_console(browser, server)
    step(page, 4.0)
    page.wait_for_selector(".task-card")
    step(page, 8.0)
    page.wait_for_selector(f'.vehicle[data-id="{victim}"][data-alive="false"]')
    for _ in range(10):
        step(page, 3.0)
        if page.locator(".alert[data-kind='reoffer']").count():
            break
    page.wait_for_selector(".alert[data-kind='challenge']")
    page.wait_for_selector(".alert[data-kind='reoffer']")
    # Lossy links may also get live assignees challenged; the lost one must be among them.
    page.locator(".alert[data-kind='challenge']", has_text=f"assignee {victim}").first.wait_for()
    assert page.locator(".msg[data-type='Challenge']").count() >= 1
    page.wait_for_function(
        "v => { const p = document.querySelector('.part[data-task$=\"/1\"] .who');"
        " return p && p.textContent && !p.textContent.startsWith(v) && p.textContent !== 'unassigned'; }",
        arg=victim,
    )
    screenshot(page, tmp_path, "console-reoffer.png")
    assert page.errors == []
