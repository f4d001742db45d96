"""The viewer in a real browser (Debian's chromium through Playwright): the paper's grasps reach data-state=ready
with the right type and dimensions, the canvas is not blank, a malformed request shows the field the API names,
and no request leaves the machine. Skipped, saying so, when no browser is installed (.ci/run always installs one)."""

from __future__ import annotations

import pytest

from tests.server.browser import chromium_path, launch

if chromium_path() is None:
    pytest.skip("no chromium on this machine: the viewer's browser tests are skipped (.ci/run installs it)",
                allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api")

EXPECTED = {"fig2": ("dexterous", "6,0,3,0"), "fig3": ("intermediate", "2,4,7,0"), "fig4": ("power", "0,6,8,0")}

VARIANCE = """() => {
  const source = document.getElementById('scene');
  const copy = document.createElement('canvas');
  copy.width = source.width; copy.height = source.height;
  const context = copy.getContext('2d');
  context.drawImage(source, 0, 0);
  const data = context.getImageData(0, 0, copy.width, copy.height).data;
  let sum = 0, sum2 = 0, count = 0;
  for (let i = 0; i < data.length; i += 16) { const v = (data[i] + data[i + 1] + data[i + 2]) / 3; sum += v; sum2 += v * v; count++; }
  const mean = sum / count;
  return sum2 / count - mean * mean;
}"""


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        b = launch(playwright)
        yield b
        b.close()


def _page(browser, server, requests):
    page = browser.new_page(viewport={"width": 1200, "height": 800})
    page.on("request", lambda r: requests.append(r.url))
    return page


@pytest.mark.parametrize("example", sorted(EXPECTED))
def test_paper_examples_are_drawn(browser, server, example):
    requests: list[str] = []
    page = _page(browser, server, requests)
    page.goto(f"http://127.0.0.1:{server}/viewer?example={example}")
    page.wait_for_selector("body[data-state=ready]", timeout=30000)
    grasp_type, dims = EXPECTED[example]
    summary = page.locator("#summary")
    assert summary.get_attribute("data-dims") == dims
    assert grasp_type in summary.inner_text() and "optimal" in summary.inner_text()
    assert page.locator("#webgl-message").is_hidden(), "WebGL should render through SwiftShader"
    page.wait_for_timeout(300)
    assert page.evaluate(VARIANCE) > 20.0, "the canvas is blank"
    local = f"http://127.0.0.1:{server}/"
    assert requests and all(url.startswith(local) for url in requests), [u for u in requests if not u.startswith(local)]
    assert any(url.endswith("three.module.js") for url in requests)
    page.close()


def test_a_malformed_request_shows_the_field(browser, server):
    requests: list[str] = []
    page = _page(browser, server, requests)
    page.goto(f"http://127.0.0.1:{server}/viewer")
    page.wait_for_selector("body[data-state=ready]", timeout=30000)
    page.fill("#request", '{"contacts": [{"model": "point_friction", "position": [0, 0, 0], "normal": [0, 0, 0], "mu": 0.5}]}')
    page.click("#solve")
    page.wait_for_selector("body[data-state=error]", timeout=30000)
    assert "contacts[0].normal" in page.locator("#summary").inner_text()
    page.fill("#request", "{not json")
    page.click("#solve")
    page.wait_for_selector("body[data-state=error]", timeout=30000)
    assert "Malformed JSON" in page.locator("#summary").inner_text()
    page.close()


def test_viewer_is_linked_from_the_docs(server):
    import urllib.request
    with urllib.request.urlopen(f"http://127.0.0.1:{server}/openapi.json") as r:
        assert b"/viewer" in r.read()


def test_an_unknown_example_is_an_error_naming_the_known_ones(browser, server):
    page = _page(browser, server, [])
    page.goto(f"http://127.0.0.1:{server}/viewer?example=fig9")
    page.wait_for_selector("body[data-state=error]", timeout=30000)
    text = page.locator("#summary").inner_text()
    assert "fig9" in text and all(name in text for name in ("fig2", "fig3", "fig4"))
    page.close()


def test_a_pasted_objective_is_solved_as_written_and_added_defaults_are_shown(browser, server):
    import json

    from graspforce.schemas.examples import fig2_dexterous

    page = _page(browser, server, [])
    page.goto(f"http://127.0.0.1:{server}/viewer")
    page.wait_for_selector("body[data-state=ready]", timeout=30000)
    doc = fig2_dexterous()
    doc["options"] = {"objective": "min_force"}
    page.fill("#request", json.dumps(doc))
    page.dispatch_event("#request", "input")
    assert page.locator("#objective").input_value() == "min_force"
    page.click("#solve")
    page.wait_for_selector("body[data-state=ready]", timeout=30000)
    assert "objective min_force" in page.locator("#summary").inner_text()
    assert json.loads(page.locator("#request").input_value()) == doc  # nothing added behind the user's back
    page.select_option("#objective", "max_margin")
    page.wait_for_selector("body[data-state=ready]", timeout=30000)
    page.wait_for_function("document.querySelector('#summary').innerText.includes('objective max_margin')")
    written = json.loads(page.locator("#request").input_value())
    assert written["options"] == {"objective": "max_margin", "max_normal_force": 10.0}
    assert "max_normal_force = 10 N" in page.locator("#note").inner_text()
    page.close()


@pytest.mark.parametrize("example,grasp_type", [("jaw_box", "intermediate"), ("rolling_pad", "power")])
def test_scene_examples_are_drawn_from_the_contacts_mujoco_found(browser, server, example, grasp_type):
    page = _page(browser, server, [])
    page.goto(f"http://127.0.0.1:{server}/viewer?example={example}")
    page.wait_for_selector("body[data-state=ready]", timeout=30000)
    summary = page.locator("#summary").inner_text()
    assert grasp_type in summary and "optimal" in summary
    page.wait_for_timeout(300)
    assert page.evaluate(VARIANCE) > 20.0, "the canvas is blank"
    page.close()
