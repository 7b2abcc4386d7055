"""The report and the demo page in a real browser: headless Chromium (Debian's ``chromium``) driven by Playwright.

Each page is opened from disk with every request recorded; a request for
anything but the page itself and ``data:`` images fails the test (nothing may
leave the machine).  The screenshots are kept in ``tests/screenshots/`` for a
person to look at.  Where Chromium is not installed (``.ci/run`` installs it),
these tests are skipped with the reason.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")
SCREENSHOTS = Path(__file__).parent / "screenshots"
CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser")) if p), None)

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed: `apt-get install chromium` "
                                                          "(.ci/run installs it when it can)")


def eombench(*args, timeout=600):
    result = subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr + result.stdout
    return result


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (pip install playwright)")
    with sync_api.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield chromium
        chromium.close()


def open_offline(browser, path: Path, screenshot: str):
    """The page at ``path``, loaded with every request recorded and any network request refused."""
    page = browser.new_page(viewport={"width": 1300, "height": 900})
    requests: list[str] = []

    def route(r):
        url = r.request.url
        requests.append(url)
        if url.startswith(("file://", "data:")):
            r.continue_()
        else:
            r.abort()

    page.route("**/*", route)
    page.goto(path.resolve().as_uri(), wait_until="load")
    SCREENSHOTS.mkdir(exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / screenshot), full_page=True)
    return page, requests


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser")
    eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler,dalembert,sympy_kane", "--backends",
             "sympy,casadi", "--repeat", "2", "--out", str(out / "results"), "--quiet")
    eombench("scale", "--n", "1..4", "--methods", "newton_euler", "--backends", "casadi,symengine",
             "--out", str(out / "results"), "--quiet")
    eombench("report", str(out / "results"), "--out", str(out / "report"))
    return out / "report" / "index.html"


def test_the_report_opens_from_disk_with_every_image_loaded_and_no_network(browser, report):
    page, requests = open_offline(browser, report, "report.png")
    images = page.evaluate("""Array.from(document.images).map(i => ({ok: i.complete && i.naturalWidth > 0,
                                 w: i.getBoundingClientRect().width, h: i.getBoundingClientRect().height}))""")
    assert len(images) == 4 and all(i["ok"] and i["w"] > 100 and i["h"] > 100 for i in images), images
    assert all(url.startswith(("file://", "data:")) for url in requests), requests
    assert page.evaluate("document.querySelectorAll('table').length") >= 3
    assert "planar_2r (2 DoF)" in page.inner_text("body")
    page.close()


def test_the_demo_page_renders_its_equations_as_mathml_with_no_network(browser, tmp_path):
    eombench("demo", "--out", str(tmp_path))
    page, requests = open_offline(browser, tmp_path / "demo.html", "demo.png")
    boxes = page.evaluate("""Array.from(document.querySelectorAll('math')).map(m => {
                                 const r = m.getBoundingClientRect(); return [r.width, r.height]; })""")
    assert len(boxes) > 40
    assert all(w > 0 and h > 0 for w, h in boxes), [b for b in boxes if not (b[0] > 0 and b[1] > 0)][:5]
    # MathML laid out as MathML (not as unknown inline text): a fraction-free matrix has table rows of height.
    assert page.evaluate("getComputedStyle(document.querySelector('math')).display") in ("block", "block math")
    assert page.evaluate("document.querySelectorAll('mtable').length") > 10
    assert all(url.startswith(("file://", "data:")) for url in requests), requests
    text = page.inner_text("body")
    assert "The four methods reduce to the same form (10.9)" in text and "identical" in text
    page.close()
