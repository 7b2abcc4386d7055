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
def report(small_store, tmp_path_factory):
    """The report of the run's small store (conftest: a bench of planar_2r and a scale over chain:1..4)."""
    out = tmp_path_factory.mktemp("browser")
    eombench("report", str(small_store), "--out", str(out / "report"))
    return out / "report" / "index.html"


def test_the_report_opens_from_disk_with_every_image_loaded_and_no_network(browser, report):
    page, requests = open_offline(browser, report, "report.png")
    images = page.evaluate("""Array.from(document.images).map(i => ({ok: i.complete && i.naturalWidth > 0,
                                 w: i.getBoundingClientRect().width, h: i.getBoundingClientRect().height}))""")
    # the findings' figures, the opening figure, a bar chart per target, the equivalence matrices, the growth figures
    assert len(images) >= 10 and all(i["ok"] and i["w"] > 100 and i["h"] > 100 for i in images), images
    assert page.evaluate("document.querySelector('h2').id") == "findings"
    findings = page.evaluate("""Array.from(document.querySelectorAll('ol.findings > li')).map(li => ({
        text: li.querySelector('p').innerText, rows: Array.from(li.querySelectorAll('p.rows a')).map(a =>
            a.getAttribute('href')), figure: li.querySelector('img') !== null}))""")
    assert len(findings) >= 5 and all(f["rows"] for f in findings), findings
    targets = [h[1:] for f in findings for h in f["rows"]]
    assert all(page.evaluate(f"document.getElementById({t!r}) !== null") for t in targets), targets   # links land
    assert sum(f["figure"] for f in findings) >= 5
    # heat-map numbers at the page's scale: the figure is drawn at 110 dpi and shown at its natural width or more
    scale = page.evaluate("""(() => { const i = Array.from(document.images).find(i => i.alt.includes('equivalence'));
                              return i.getBoundingClientRect().width / i.naturalWidth; })()""")
    assert scale >= 0.99, scale
    assert all(url.startswith(("file://", "data:")) for url in requests), requests
    assert page.evaluate("document.querySelectorAll('table').length") >= 3
    assert "planar_2r (2 DoF)" in page.inner_text("body")
    page.close()


@pytest.fixture(scope="module")
def demo(planar_2r_demo):
    done, out = planar_2r_demo
    assert done.returncode == 0, done.stderr + done.stdout
    return out / "demo.html"


def test_the_demo_page_renders_its_equations_as_mathml_with_no_network(browser, demo):
    page, requests = open_offline(browser, demo, "demo.png")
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


# Every matrix of two or more rows: the brackets beside it in its <mrow>, their heights and the table's, in px.
MATRIX_BRACKETS = """Array.from(document.querySelectorAll('mtable'))
    .filter(t => t.querySelectorAll(':scope > mtr').length >= 2)
    .map(t => ({table_h: t.getBoundingClientRect().height,
                fences_h: t.parentElement.localName !== 'mrow' ? [] : Array.from(t.parentElement.children)
                    .filter(m => m.localName === 'mo' && '[]()'.includes(m.textContent.trim()))
                    .map(m => m.getBoundingClientRect().height)}))"""


def test_the_demo_page_stretches_its_matrix_brackets_over_the_rows(browser, demo):
    """Both brackets of a matrix of ≥ 2 rows are as tall as its table, less 1 px at most (Chromium stretches
    them only with a math font that has an OpenType MATH table: the page embeds one, which must be in use)."""
    page, requests = open_offline(browser, demo, "demo-brackets.png")
    page.evaluate("document.fonts.ready.then(() => true)")
    embedded = page.evaluate("""Array.from(document.fonts).map(f => [f.family.replace(/["']/g, ''), f.status])""")
    assert ["eombench LM Math", "loaded"] in embedded, embedded
    matrices = page.evaluate(MATRIX_BRACKETS)
    assert len(matrices) >= 20, matrices                 # the page's M, Γ, Q, recursions, ...
    short = [m for m in matrices if len(m["fences_h"]) != 2 or min(m["fences_h"]) < m["table_h"] - 1.0]
    assert not short, f"{len(short)} of {len(matrices)} matrices with brackets shorter than the rows: {short[:5]}"
    assert all(url.startswith(("file://", "data:")) for url in requests), requests
    page.close()


@pytest.fixture(scope="module")
def fourbar_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo-fourbar")
    eombench("demo", "--robot", "fourbar", "--out", str(out))
    return out / "demo.html"


# The animated SVG's size, its <animate> elements, and the coupler's bars at two times of the (paused) animation.
MECHANISM = """(() => { const svg = document.querySelector('#mechanism-animation');
    const r = svg.getBoundingClientRect(), bar = svg.querySelector("polyline.link[data-link='2']");
    svg.pauseAnimations(); svg.setCurrentTime(0); const a = bar.getBBox();
    svg.setCurrentTime(0.4); const b = bar.getBBox(); svg.unpauseAnimations();
    return {w: r.width, h: r.height, animate: svg.querySelectorAll('animate').length,
            frames: document.querySelectorAll('#mechanism-frames g.frame').length,
            strip_w: document.querySelector('#mechanism-frames').getBoundingClientRect().width,
            at0: [a.x, a.y, a.width, a.height], at04: [b.x, b.y, b.width, b.height]}; })()"""


@pytest.mark.slow      # the four-bar demo built again for the browser (~30 s): make test-slow
def test_the_fourbar_demo_opens_offline_and_animates_its_mechanism(browser, fourbar_demo):
    page, requests = open_offline(browser, fourbar_demo, "demo-fourbar.png")
    assert all(url.startswith(("file://", "data:")) for url in requests), requests
    m = page.evaluate(MECHANISM)
    assert m["w"] > 100 and m["h"] > 100, m
    assert m["animate"] >= 10 and m["frames"] == 8 and m["strip_w"] > 500, m
    assert max(abs(x - y) for x, y in zip(m["at0"], m["at04"])) > 1.0, m        # the coupler moves
    page.locator("#mechanism-animation").screenshot(path=str(SCREENSHOTS / "demo-fourbar-animation.png"))
    text = page.inner_text("body")
    assert "The four methods reduce to the same form (10.40)" in text
    assert "3. The multipliers: the reaction at the cut" in text
    assert page.evaluate("document.querySelectorAll('#multiplier-values tr.lam').length") == 2
    page.close()
