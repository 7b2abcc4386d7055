"""The report for papers (``--format tex``, ``--format pdf``) and the layout of its figures and tables, on a store
made for the purpose (:mod:`synthetic_stores`)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from pypdf import PdfReader
from synthetic_stores import row, write

from eombench.benchmarks.results.load import load_results
from eombench.reports import plots, tex
from eombench.reports.render import Table, md_table
from eombench.reports.site import build

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


def _rows():
    rows = []
    for rep in (0, 1):
        rows += [row("planar_2r", "crba", "casadi", seconds=0.004 + 0.001 * rep, ops=50, repetition=rep),
                 row("planar_2r", "newton_euler", "symengine", seconds=0.011, ops=40, repetition=rep),
                 row("planar_2r", "sympy_kane", "sympy", seconds=0.2, ops=30, repetition=rep),
                 row("planar_2r", "newton_euler", "symengine", "canonical", 0.003, ops=70, repetition=rep),
                 row("planar_2r", "lagrange", "sympy", "canonical", 0.009, ops=90, repetition=rep),
                 row("planar_2r", "sympy_kane", "sympy", "canonical", None, status="not applicable", repetition=rep,
                     error="sympy_kane cannot form a, Γ, Q: no peer forms the Christoffel symbols")]
    for n in range(1, 7):
        rows.append(row(f"chain:{n}", "newton_euler", "casadi", "canonical", 1e-3 * n ** 2, dof=n, ops=10 * n ** 2,
                        kind="scale"))
    return rows


@pytest.fixture(scope="module")
def papers(tmp_path_factory):
    folder = tmp_path_factory.mktemp("papers")
    store = write(folder / "store", _rows())
    done = subprocess.run([CONSOLE_SCRIPT, "report", str(store), "--out", str(folder / "report"), "--format",
                           "html,md,tex,pdf"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return folder / "report", build(load_results(store), [str(store)])


def test_the_tex_is_ascii_booktabs_tables_and_the_findings_itemized(papers):
    folder, report = papers
    source = (folder / "report.tex").read_bytes()
    assert all(b < 128 for b in source), "report.tex is ASCII"
    text = source.decode("ascii")
    assert text.startswith(r"\documentclass") and text.rstrip().endswith(r"\end{document}")   # standalone
    assert text.count(r"\begin{longtable}") == text.count(r"\end{longtable}") >= 5
    assert text.count(r"\toprule") >= 10 and r"\midrule" in text and r"\bottomrule" in text
    findings = text[text.index(r"\begin{enumerate}"):text.index(r"\end{enumerate}")]
    assert findings.count(r"\item ") == len(report.findings) >= 4
    labels = set(re.findall(r"\\label\{([^}]*)\}", text))
    linked = set(re.findall(r"\\hyperref\[([^\]]*)\]", text)) | set(re.findall(r"\\ref\{([^}]*)\}", text))
    assert linked and linked <= labels, linked - labels
    for name in re.findall(r"\\includegraphics\[[^\]]*\]\{([^}]*)\}", text):
        assert (folder / name).is_file(), name
    assert text.count("{") == text.count("}") + text.count(r"\{") - text.count(r"\}")
    # the handout's symbols as LaTeX, the specials escaped
    assert r"\ensuremath{\Gamma}" in text and r"\ensuremath{\dot{q}}" in text and r"planar\_2r" in text


def test_latex_escapes_the_specials_and_writes_every_symbol():
    assert tex.latex("50 % & #1_{x}^2 ~ \\") == r"50 \% \& \#1\_\{x\}\textasciicircum{}2 \textasciitilde{} " \
                                                  r"\textbackslash{}"
    assert tex.latex("τ ≈ c·N^k, k = 2.9 [2.7, 3.1] — 1.5× q̈") == (
        r"\ensuremath{\tau} \ensuremath{\approx} c\ensuremath{\cdot}N\textasciicircum{}k, k = 2.9 [2.7, 3.1] --- "
        r"1.5\ensuremath{\times} \ensuremath{\ddot{q}}")
    block = Table([{"method": "a_b", "µs": "0.3 (×0.8)"}], caption="x & y", id="t-1")
    source = tex.table(block, 1)
    assert r"\caption{x \& y}\label{t-1}" in source and r"a\_b & 0.3 (\ensuremath{\times}0.8) \\" in source


def test_the_pdf_has_pages_of_one_size_the_findings_and_the_captions(papers):
    folder, report = papers
    reader = PdfReader(folder / "report.pdf")
    sizes = {(round(float(p.mediabox.width)), round(float(p.mediabox.height))) for p in reader.pages}
    assert sizes == {(842, 595)}, sizes                     # A4 landscape on every page
    text = " ".join(" ".join(p.extract_text().split()) for p in reader.pages)
    for f in report.findings:
        assert " ".join(f.text.split())[:60] in text, f.text[:60]
    assert "Findings" in text and "Table 1." in text and "Figure 1." in text
    for f in report.findings:
        if f.figure is not None:
            assert f"Finding {f.number}: {f.figure.title}" in text


def test_the_report_opens_with_the_findings_and_says_each_shared_sentence_once(papers):
    folder, report = papers
    page = (folder / "index.html").read_text()
    md = (folder / "report.md").read_text()
    headings = re.findall(r"<h2 id='([^']*)'", page)
    assert headings[:2] == ["findings", "at-a-glance"] and headings.index("canonical") < headings.index("planar_2r")
    assert md.index("## Findings") < md.index("## At a glance")
    assert page.lower().count("no peer forms the christoffel symbols") == 1        # once for the target, not per table
    for heading in ("<th>median (s)</th>", "<th>min–max (s)</th>", "<th>ops after CSE</th>",
                    "<th>slowest / fastest (×)</th>", "<th>fastest (s)</th>"):
        assert heading in page, heading
    assert "<th>s</th>" not in page and "<th>note</th>" not in page        # no bare unit; the empty note is gone
    assert "class='ok nowrap'" in page                                      # check cells do not wrap


def test_bar_axes_fit_the_data_and_captions_say_only_what_is_drawn(tmp_path):
    rows = [row("planar_2r", "crba", "casadi", seconds=0.004), row("planar_2r", "newton_euler", "sympy", seconds=0.011)]
    frame = load_results(write(tmp_path, rows))
    ax = plots.robot_bars(frame, "planar_2r", "mhg").axes[0]
    low, high = ax.get_xlim()
    assert high <= 0.011 * 1.5 and low >= 0.004 / 3                # not a 2 s axis for data ≤ 0.011 s
    assert "peers" not in ax.get_xlabel() and "min–max" not in ax.get_title()    # no peer, one repetition


def test_heat_map_numbers_are_legible_and_name_their_target(tmp_path):
    rows = [row("planar_2r", m, "casadi", seconds=0.01, fingerprint=[1.0, 2.0]) for m in ("crba", "kane", "metric")]
    rows.append(row("planar_2r", "lagrange", "casadi", seconds=0.02, fingerprint=[1.0, 2.0], vs_drake=4e-15))
    fig = plots.equivalence_matrix(load_results(write(tmp_path, rows)), "planar_2r", target="mhg")
    texts = [t for ax in fig.axes[:2] for t in ax.texts]
    assert texts and min(t.get_fontsize() for t in texts) * 110 / 72 >= 11      # ≥ 11 px at the report's 110 dpi
    assert fig.get_figwidth() * 110 <= 1200                 # never wider than the page: shown at its natural size
    assert fig.axes[0].get_title() == "planar_2r · M, h, g: method × method"
    assert [t.get_text() for t in fig.axes[1].get_xticklabels()] == ["pinocchio", "mujoco", "pybullet", "drake"]


def test_an_empty_column_is_left_out_of_a_table():
    assert md_table([{"a": 1, "note": ""}, {"a": 2, "note": ""}]).splitlines()[0] == "| a |"
    assert "note" in md_table([{"a": 1, "note": ""}, {"a": 2, "note": "x"}])
