"""The README: its findings are computed from the store committed in docs/run/ (regenerated here and compared), its
first screen says what eombench found with a figure, and everything it cites is in the repository."""

from __future__ import annotations

import re
from pathlib import Path

from eombench.reports import readme

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = [README, ROOT / "THEORY.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_readmes_findings_are_the_ones_the_committed_store_gives():
    text = README.read_text(encoding="utf-8")
    block = readme.current_block(text)
    assert block, "the README has no findings block between its markers"
    assert block == readme.block([str(ROOT / readme.STORE)]), (
        "the README's findings differ from those of docs/run: run `make readme` and commit README.md and "
        "docs/findings.png")
    assert re.search(r"^1\. Fastest formation of ", block, re.MULTILINE)
    figure = ROOT / readme.FIGURE
    assert figure.read_bytes().startswith(b"\x89PNG") and f"]({readme.FIGURE})" in block


def test_the_first_screen_states_what_it_found_with_a_figure():
    text = README.read_text(encoding="utf-8")
    lines = text.splitlines()
    found = lines.index("## What it found")
    assert found < 40 and "make demo" in "\n".join(lines[:found]) and "make test" in "\n".join(lines[:found])
    assert lines.index("## What it found") < lines.index("## A tour of the verbs") < lines.index("## Reference")
    tour = text[text.index("## A tour of the verbs"):text.index("## Reference")]
    assert "### From Python" in tour and "```python\nimport eombench\n" in tour   # the Python API's example


def test_everything_the_readme_cites_is_in_the_repository():
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        assert "../shared" not in text and "shared/THEORY" not in text, page
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.name} links to {target}, which is not in the repository"
    theory = (ROOT / "THEORY.md").read_text(encoding="utf-8")
    for number in [*range(1, 27), 40]:
        assert f"(10.{number})" in theory, f"(10.{number})"


def test_no_bullet_runs_past_about_eight_lines():
    for page in PAGES:
        bullet, start = 0, 0
        for k, line in enumerate(page.read_text(encoding="utf-8").splitlines(), start=1):
            if re.match(r"\s*([-*]|\d+\.) ", line) and not line.startswith("   ![") :
                bullet, start = 1, k
            elif bullet and line.startswith("  ") and line.strip():
                bullet += 1
                assert bullet <= 9, f"{page.name}:{start}: a bullet of more than about eight lines"
            else:
                bullet = 0
