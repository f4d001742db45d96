"""make screenshots: the paper's three grasps in the viewer, saved as docs/img/viewer-fig{2,3,4}.png (shown in
the README). Needs Debian's chromium (apt-get install chromium) and the playwright package (the test extra)."""

from __future__ import annotations

import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

from tests.server.browser import chromium_path, launch
from tests.server.conftest import start_server

OUT = Path(__file__).resolve().parent.parent / "docs" / "img"


def main() -> int:
    if chromium_path() is None:
        print("screenshots: no chromium found (apt-get install chromium)", file=sys.stderr)
        return 1
    OUT.mkdir(parents=True, exist_ok=True)
    process, port = start_server()
    try:
        with sync_playwright() as playwright:
            browser = launch(playwright)
            for example in ("fig2", "fig3", "fig4"):
                page = browser.new_page(viewport={"width": 1280, "height": 760})
                page.goto(f"http://127.0.0.1:{port}/viewer?example={example}")
                page.wait_for_selector("body[data-state=ready]", timeout=30000)
                page.wait_for_timeout(500)
                path = OUT / f"viewer-{example}.png"
                page.screenshot(path=str(path))
                print(f"screenshots: {path.relative_to(OUT.parent.parent)}")
                page.close()
            browser.close()
    finally:
        process.terminate()
        process.wait(timeout=30)
    return 0


if __name__ == "__main__":
    sys.exit(main())
