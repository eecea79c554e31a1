"""The operator console in a real headless Chromium (Debian's package, driven by Playwright).

Skips only when there is no browser and ``CI`` is unset; in CI a missing
browser fails.  The simulation is stepped through ``/api/control`` so that
every test sees the same mission regardless of machine speed.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from collabtask.console import BackgroundServer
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
AXE = Path(__file__).resolve().parent / "data" / "axe-core" / "axe.min.js"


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


class Server(BackgroundServer):
    """A console over a paused simulation on an ephemeral loopback port."""

    def __init__(self, scenario: dict[str, Any], options: Any = None, paused: bool = True) -> None:
        from collabtask.console import SimBinding, create_app

        self.binding = SimBinding(parse_scenario(scenario), paused=paused)
        super().__init__(create_app(self.binding, push_interval=0.05, options=options))
        self.console = self.app.state.console

    def latlon(self, x: float, y: float) -> list[float]:
        (ll,) = self.console.map.latlon([(x, y)])
        return ll


@pytest.fixture
def serve() -> Iterator[Any]:
    servers: list[Server] = []

    def start(scenario: dict[str, Any], options: Any = None, paused: bool = True) -> Server:
        s = Server(scenario, options, paused)
        servers.append(s)
        return s

    yield start
    for s in servers:
        s.close()


def step(page: Any, seconds: float) -> None:
    """Advance the simulation through the page's own API (runs on the server's loop)."""
    r = page.request.post(page.url.split("#")[0] + "api/control", data={"step": seconds})
    assert r.ok, r.text()


VIEWPORT = {"width": 1280, "height": 720}


def open_console(browser: Any, server: Server, viewport: dict[str, int] | None = None) -> Any:
    page = browser.new_page(viewport=viewport or VIEWPORT)
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.errors = errors
    page.goto(server.url)
    page.wait_for_selector("#conn.up")
    return page


def screen_point(page: Any, server: Server, x: float, y: float) -> tuple[float, float]:
    """Where local (x, y) metres is drawn, in page pixels."""
    lat, lon = server.latlon(x, y)
    px, py = page.evaluate(
        "([lat, lon]) => { const p = CMap.map.latLngToContainerPoint([lat, lon]);"
        " const r = CMap.map.getContainer().getBoundingClientRect(); return [p.x + r.left, p.y + r.top]; }",
        [lat, lon],
    )
    return px, py


def inject_by_click(page: Any, server: Server, template: str, x: float, y: float) -> str:
    """Enter placement mode, click the map where (x, y) is drawn, choose the template, inject."""
    page.click("#place-btn")
    px, py = screen_point(page, server, x, y)
    page.mouse.click(px, py)
    page.wait_for_selector("#pending-target")
    page.select_option("#template-select", template)
    assert not page.is_disabled("#inject-btn")
    page.click("#inject-btn")
    card = page.wait_for_selector(".task-card")
    group = card.get_attribute("data-group")
    assert group is not None
    return group


def held_click(page: Any, locator: Any, hold_ms: int = 200) -> None:
    """Press on the element's centre, hold, release: how an operator clicks on a busy page."""
    locator.scroll_into_view_if_needed()
    box = locator.bounding_box()
    assert box is not None, "element not drawn"
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.wait_for_timeout(hold_ms)
    page.mouse.up()


def test_click_to_inject_three_phase_task_assigned_and_completed(
    browser: Any, serve: Any, tmp_path: Path
) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    page.wait_for_selector('.vehicle[data-id="doug2"]')
    assert page.locator(".vehicle").count() == 3
    group = inject_by_click(page, server, "three-phase", 3180.0, 2790.0)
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
    # True bearings on the card and the corridors, and one time format: mission clock + UTC.
    who = page.locator(f'.part[data-task="{group}/1"] .who').text_content() or ""
    assert re.search(r"T\+\d\d:\d\d:\d\d · \d{3}°T$", who), who
    assert re.fullmatch(r"\d\d:\d\d:\d\dZ", page.text_content("#utc") or "")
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
    group = inject_by_click(page, server, "three-phase", 3000.0, 2800.0)
    step(page, 3.0)
    page.wait_for_selector(f'.task-card[data-group="{group}"][data-state="assigned"]')
    page.click(f'.task-card[data-group="{group}"] .retract-btn')
    page.wait_for_selector(f'.task-card[data-group="{group}"][data-state="retracted"]')
    step(page, 40.0)
    page.wait_for_selector(".msg[data-type='Retract']")
    assert server.binding.sim.executions == []
    # Nothing left to retract: the card keeps its (keyed) buttons, hidden.
    assert not page.locator(f'.task-card[data-group="{group}"] .retract-btn').is_visible()
    assert page.errors == []


def test_cost_heatmap_per_bidder_with_the_chosen_point(browser: Any, serve: Any) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    group = inject_by_click(page, server, "three-phase", 3180.0, 2790.0)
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
    # Alerts name the mission and the role; the lost vehicle is a critical alert.
    reoffer = page.locator(".alert[data-kind='reoffer']").first.text_content() or ""
    assert re.search(r"three-phase #\d+ \(console\) · (verify|act|assess)", reoffer), reoffer
    page.wait_for_selector(f".alert[data-kind='lost'].critical >> text={victim} lost")
    assert "hot" in (page.get_attribute("#alert-badge", "class") or "")
    assert page.locator(".msg[data-type='Challenge']").count() >= 1
    page.wait_for_function(
        "v => { const p = document.querySelector('.part[data-task$=\"/1\"] .who');"
        " return p && p.textContent && !p.textContent.startsWith(v) && p.textContent !== 'unassigned'; }",
        arg=victim,
    )
    assert page.errors == []


def _spread_team(n: int) -> dict[str, Any]:
    """The three UCAVs with ``n`` single verify tasks injected at t=1 around one point."""
    from test_console import team

    return team(
        duration=2000.0,
        operator=[{"id": "console"}],
        inject=[
            {
                "name": f"t{i}",
                "time": 1.0,
                "operator": "console",
                "template": "verify",
                "at": [2000.0 + 900.0 * (i % 5), 1500.0 + 900.0 * (i // 5)],
            }
            for i in range(n)
        ],
    )


def _frames(page: Any) -> int:
    return int(page.evaluate("() => Number(document.body.dataset.frames || 0)"))


def test_held_clicks_on_targets_rows_and_retract_all_land_while_the_mission_updates(
    browser: Any, serve: Any
) -> None:
    server = serve(_spread_team(20))
    page = open_console(browser, server)
    step(page, 4.0)
    page.wait_for_function("() => document.querySelectorAll('.task-card').length === 20")
    page.click("#fit-btn")
    groups = sorted(r.group for r in server.binding.groups())
    # The mission keeps moving: the simulation runs (slowly enough that every task is
    # still to be flown when the last Retract is clicked, however loaded the machine)
    # and frames arrive every 50 ms.
    page.check("#show-finished")
    page.request.post(server.url + "api/control", data={"paused": False, "speed": 0.1})
    before = _frames(page)
    for i in range(20):
        g = groups[i]
        held_click(page, page.locator(f'.target[data-group="{g}"]'))
        page.wait_for_function(
            "id => document.body.dataset.selected === id", arg=f"{g}/0", timeout=2000
        )
    for i in range(20):
        g = groups[(i * 7) % 20]
        held_click(page, page.locator(f'.part[data-task="{g}/0"]'))
        page.wait_for_function(
            "id => document.body.dataset.selected === id", arg=f"{g}/0", timeout=2000
        )
    for g in groups:
        held_click(page, page.locator(f'.task-card[data-group="{g}"] .retract-btn'))
        page.wait_for_selector(
            f'.task-card[data-group="{g}"][data-state="retracted"]', state="attached", timeout=3000
        )
    assert _frames(page) - before > 40  # frames kept arriving through every click
    assert page.errors == []


def test_focus_on_a_button_survives_updates(browser: Any, serve: Any) -> None:
    server = serve(_spread_team(3))
    page = open_console(browser, server)
    step(page, 4.0)
    page.wait_for_selector(".task-card .retract-btn")
    page.request.post(server.url + "api/control", data={"paused": False, "speed": 5})
    page.focus(".task-card .retract-btn")
    page.wait_for_timeout(1500)  # some 30 frames
    assert page.evaluate("() => document.activeElement.classList.contains('retract-btn')")
    # Everything that takes a click takes keyboard focus too (or sits inside what does).
    clickable, unreachable = page.evaluate(
        """() => { const all = [...document.querySelectorAll("body *")].filter(e =>
             getComputedStyle(e).cursor === "pointer" && e.getClientRects().length);
           return [all.length, all.filter(e =>
             !e.closest("button, a[href], select, input, summary, [tabindex]"))
           .map(e => e.outerHTML.slice(0, 80))]; }"""
    )
    assert clickable > 10 and unreachable == [], unreachable
    # Keyboard alone selects a task row (Enter) and places a target (T, then Enter on the map).
    page.focus(".part")
    page.keyboard.press("Enter")
    page.wait_for_function("() => !!document.body.dataset.selected")
    page.focus("#map")
    page.keyboard.press("t")
    page.keyboard.press("Enter")
    page.wait_for_selector("#pending-target")
    assert page.errors == []


def test_double_clicked_inject_makes_one_mission(browser: Any, serve: Any) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    page.click("#place-btn")
    px, py = screen_point(page, server, 3000.0, 2800.0)
    page.mouse.click(px, py)
    page.wait_for_selector("#pending-target")
    page.select_option("#template-select", "three-phase")
    page.dblclick("#inject-btn")
    page.wait_for_selector(".task-card")
    page.wait_for_timeout(500)
    assert len(server.binding.groups()) == 1
    # The server, too, acts once on a request id however often it arrives.
    codes = page.evaluate(
        """async () => { const body = JSON.stringify({template: "verify", x: 100, y: 100,
             request_id: "same-click"});
           const send = () => fetch("/api/inject", {method: "POST", body,
             headers: {"content-type": "application/json"}}).then(async r => [r.status, (await r.json()).group]);
           return Promise.all([send(), send(), send()]); }"""
    )
    assert [c for c, _ in codes] == [200, 200, 200] and len({g for _, g in codes}) == 1
    assert len(server.binding.groups()) == 2
    assert page.errors == []


def test_far_target_is_refused_and_the_page_keeps_rendering(browser: Any, serve: Any) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    for x, y in ((1e12, 0.0), (500000.0, 4500000.0)):
        r = page.request.post(
            server.url + "api/inject", data={"template": "three-phase", "x": x, "y": y}
        )
        assert r.status == 400 and "outside" in r.json()["error"], r.text()
    r = page.request.post(
        server.url + "api/inject", data={"template": "verify", "lat": 89.9, "lon": 179.0}
    )
    assert r.status == 400 and "outside" in r.json()["error"]
    assert server.binding.groups() == []
    before = _frames(page)
    page.wait_for_function(f"() => Number(document.body.dataset.frames) > {before}", timeout=1000)
    t = page.evaluate(
        "() => new Promise(ok => { const t0 = performance.now();"
        " requestAnimationFrame(() => ok(performance.now() - t0)); })"
    )
    assert t < 1000
    # The page refuses a click outside the operating area before sending anything.
    page.evaluate("() => CMap.map.setView([0, 0], 4, {animate: false})")
    page.click("#place-btn")
    page.mouse.click(300, 300)
    assert "outside the operating area" in (page.text_content("#inject-error") or "")
    assert page.locator("#pending-target").count() == 0
    assert page.errors == []


def _outside(browser: Any, server: Server) -> tuple[Any, list[str]]:
    """A page whose every request off 127.0.0.1 is blocked (and recorded)."""
    context = browser.new_context(viewport=VIEWPORT)
    blocked: list[str] = []

    def route(r: Any) -> None:
        if r.request.url.startswith(f"http://127.0.0.1:{server.port}/") or r.request.url.startswith(
            "data:"
        ):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    context.route("**/*", route)
    page = context.new_page()
    page.goto(server.url)
    page.wait_for_selector("#conn.up")
    return page, blocked


def test_offline_base_renders_with_all_network_blocked(browser: Any, serve: Any) -> None:
    from collabtask.console import MapOptions
    from test_console import team

    server = serve(team())
    page, blocked = _outside(browser, server)
    page.wait_for_selector(".leaflet-tile-loaded")
    assert page.locator("canvas.leaflet-tile").count() > 0
    page.mouse.move(500, 300)
    page.mouse.wheel(0, -400)
    page.wait_for_timeout(600)
    assert blocked == []
    page.context.close()
    # With --tiles the template is what is fetched (here refused: no network).
    tiles = serve(team(), MapOptions(tiles="https://tiles.example.invalid/{z}/{x}/{y}.png"))
    page, blocked = _outside(browser, tiles)
    page.wait_for_timeout(800)
    assert blocked and all(u.startswith("https://tiles.example.invalid/") for u in blocked)
    page.context.close()


def test_wheel_zoom_and_drag_pan_move_the_view_and_never_place_a_target(
    browser: Any, serve: Any
) -> None:
    from test_console import team

    server = serve(team())
    page = open_console(browser, server)
    view = "() => [CMap.map.getZoom(), CMap.map.getCenter().lat, CMap.map.getCenter().lng]"
    z0, _, _ = page.evaluate(view)
    page.mouse.move(450, 300)
    page.mouse.wheel(0, -300)
    page.wait_for_function(f"() => CMap.map.getZoom() > {z0}")
    page.wait_for_timeout(500)  # the zoom animation ends
    _, lat1, lon1 = page.evaluate(view)
    for placing in (False, True):
        if placing:
            page.click("#place-btn")
        page.mouse.move(450, 300)
        page.mouse.down()
        page.mouse.move(550, 380, steps=8)
        page.mouse.up()
        page.wait_for_timeout(400)
        _, lat2, lon2 = page.evaluate(view)
        assert (lat2, lon2) != (lat1, lon1), "drag did not pan"
        lat1, lon1 = lat2, lon2
        assert page.locator("#pending-target").count() == 0, "a drag placed a target"
    assert server.binding.groups() == []
    page.mouse.click(450, 300)  # a click in placement mode does place one
    page.wait_for_selector("#pending-target")
    assert page.errors == []


def test_no_sideways_scrolling_from_1024x768_to_1920x1080(browser: Any, serve: Any) -> None:
    server = serve(_spread_team(6))
    for w, h in ((1024, 768), (1280, 720), (1920, 1080)):
        page = open_console(browser, server, {"width": w, "height": h})
        step(page, 4.0)
        page.wait_for_selector(".task-card .part[data-state='assigned']")
        sizes = page.evaluate(
            "() => [document.documentElement.scrollWidth, document.documentElement.clientWidth,"
            " document.querySelector('#tasks-panel').clientHeight]"
        )
        assert sizes[0] <= sizes[1], (w, h, sizes)
        assert sizes[2] >= 200, (w, h, sizes)  # room for several mission cards
        page.close()


def _axe(page: Any) -> list[dict[str, Any]]:
    page.add_script_tag(path=str(AXE))
    result = page.evaluate(
        "async () => (await axe.run(document, {resultTypes: ['violations']})).violations"
    )
    return [
        {"id": v["id"], "impact": v["impact"], "nodes": [n["target"] for n in v["nodes"]][:5]}
        for v in result
        if v["impact"] in ("serious", "critical")
    ]


def test_axe_finds_no_serious_or_critical_violations_on_the_main_views(
    browser: Any, serve: Any
) -> None:
    from test_console import lost_assignee_scenario, team

    server = serve(team())
    page = open_console(browser, server)
    assert _axe(page) == []  # empty console
    group = inject_by_click(page, server, "three-phase", 3180.0, 2790.0)
    step(page, 3.0)
    page.click(f'.part[data-task="{group}/1"]')
    page.wait_for_selector(".heatmap.winner")
    assert _axe(page) == []  # a mission assigned, its costs shown
    page.click(f'.task-card[data-group="{group}"] .modify-btn')
    assert _axe(page) == []  # modifying
    data, _ = lost_assignee_scenario()
    lossy = serve(data)
    page = open_console(browser, lossy)
    step(page, 40.0)
    page.wait_for_selector(".alert[data-kind='reoffer']")
    violations = _axe(page)
    assert violations == [], json.dumps(violations)  # alerts listed


def test_a_file_dropped_on_the_map_creates_missions(browser: Any, serve: Any) -> None:
    from test_console import firms_csv, team

    server = serve(team())
    page = open_console(browser, server)
    page.wait_for_selector("#export-plan:not(.hidden)")
    page.select_option("#template-select", "three-phase")
    lat, lon = server.latlon(3000.0, 2800.0)
    page.evaluate(
        """([text]) => { const dt = new DataTransfer();
           dt.items.add(new File([text], "fires.csv"));
           document.querySelector("#map-pane").dispatchEvent(
             new DragEvent("drop", {dataTransfer: dt, bubbles: true, cancelable: true})); }""",
        [firms_csv((lat, lon))],
    )
    page.wait_for_selector(".task-card")
    page.wait_for_function(
        "() => /1 mission\\(s\\) injected/.test(document.querySelector('#map-hint').textContent)"
    )
    (rec,) = server.binding.groups()
    assert rec.request.template == "three-phase" and abs(rec.request.x - 3000.0) < 0.01
    assert page.errors == []
