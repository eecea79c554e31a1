"""Screenshots of the operator console for docs/console.md and the README.

    PYTHONPATH=src python3 scripts/console_screenshots.py [--out docs/img] [--chromium PATH]

Drives the page in headless Chromium (Playwright) at 1280x720 over two
simulated missions stepped through the page's own API, so every run takes
the same pictures: ``console.png`` (examples/three-phase.toml, the paper's
mission, between the first and the last crossing, the act task's cost
functions shown) and
``console-reoffer.png`` (examples/lost-assignee.toml after the loss of the
act assignee: the lost vehicle, the challenge and the re-offer).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run"]
VIEWPORT = {"width": 1280, "height": 720}


def _page(browser: Any, server: Any) -> Any:
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(server.url)
    page.wait_for_selector("#conn.up")
    return page


def _step(page: Any, server: Any, seconds: float) -> None:
    r = page.request.post(server.url + "api/control", data={"step": seconds})
    assert r.ok, r.text()


def main(argv: list[str] | None = None) -> int:
    from playwright.sync_api import sync_playwright

    from collabtask.console import BackgroundServer, SimBinding, create_app
    from collabtask.sim import load_scenario

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    p.add_argument(
        "--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser")
    )
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    def serve(scenario: Any) -> Any:
        binding = SimBinding(scenario, paused=True)
        return BackgroundServer(create_app(binding, push_interval=0.1))

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=FLAGS)
        server = serve(load_scenario(str(ROOT / "examples" / "three-phase.toml")))
        try:
            page = _page(browser, server)
            _step(page, server, 0.1)
            group = page.wait_for_selector(".task-card").get_attribute("data-group")
            _step(page, server, 3.0)
            page.wait_for_selector(f'.part[data-task="{group}/1"][data-state="assigned"]')
            page.click("#fit-btn")
            page.click(f'.part[data-task="{group}/1"]')
            _step(page, server, 19.0)  # verify flown at t=20, act and assess still to come
            page.wait_for_selector(".heatmap.winner")
            page.wait_for_timeout(700)
            page.screenshot(path=str(args.out / "console.png"))
        finally:
            server.close()
        server = serve(load_scenario(str(ROOT / "examples" / "lost-assignee.toml")))
        try:
            page = _page(browser, server)
            _step(page, server, 2.0)
            page.wait_for_selector(".task-card")
            page.click("#fit-btn")
            for _ in range(20):
                _step(page, server, 2.0)
                if page.locator(".alert[data-kind='reoffer']").count():
                    break
            _step(page, server, 3.0)
            page.click(".alert[data-kind='reoffer'] .alert-body")
            page.wait_for_timeout(700)
            page.screenshot(path=str(args.out / "console-reoffer.png"))
        finally:
            server.close()
        browser.close()
    print(f"wrote {args.out / 'console.png'} and {args.out / 'console-reoffer.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
