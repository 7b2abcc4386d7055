"""The report's evaluation section, from stores written by the real ``eombench evaluate``."""

from __future__ import annotations

import html
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from eombench.benchmarks.codegen import FUNCTIONS
from eombench.benchmarks.results.analysis import load_frame
from eombench.benchmarks.results.load import load_results
from eombench.benchmarks.results.schema import EVALUATION_FILENAME as FILENAME
from eombench.reports import evaluation

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")
FIGURES = ["evaluation_chains_ratio.png", "evaluation_chains_time.png", "evaluation_robots.png"]


def eombench(*args, env=None, timeout=600):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def _evaluate(out: Path, robots: str, method: str, env=None):
    return eombench("evaluate", "--robots", robots, "--methods", method, "--backends", "casadi", "--states", "200",
                    "--budget", "0.01", "--out", str(out), "--quiet", env=env)


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """``good``: an evaluation alone (planar_2r and chain:2, Newton-Euler on casadi); ``bad``: a cell whose
    compiler fails (``CC=false``), an error row; ``both``: a bench and an evaluation in one folder."""
    root = tmp_path_factory.mktemp("evaluation")
    good, bad, both = root / "good", root / "bad", root / "both"
    run = _evaluate(good, "planar_2r,chain:2", "newton_euler")
    assert run.returncode == 0, run.stderr
    run = _evaluate(bad, "planar_2r", "lagrange", env={"CC": "false"})
    assert run.returncode == 1 and "CompileError" in run.stdout, run.stdout + run.stderr
    run = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                   "--target", "canonical", "--repeat", "1", "--out", str(both), "--quiet")
    assert run.returncode == 0, run.stderr
    shutil.copy(good / FILENAME, both / FILENAME)
    return {"good": good, "bad": bad, "both": both}


def _report(tmp_path, *folders, formats="html,md"):
    run = eombench("report", *map(str, folders), "--out", str(tmp_path), "--format", formats, timeout=300)
    assert run.returncode == 0, run.stderr
    return (tmp_path / "index.html").read_text(), (tmp_path / "report.md").read_text()


def _best(frame, robot: str, function: str):
    """The faster C build's row of the store's Newton-Euler cell."""
    rows = frame[(frame.robot == robot) & (frame.method == "newton_euler") & (frame.function == function)
                 & frame.build.isin(["O2", "O3-native"])]
    return rows.loc[rows.batch_us.idxmin()]


@pytest.mark.slow      # a report of the evaluation store alone (~15 s): make test-slow
def test_a_folder_with_only_the_evaluation_makes_a_report(stores, tmp_path):
    frame = load_results(stores["good"])
    assert frame.empty and frame.attrs["evaluation"] == [str(stores["good"] / FILENAME)]
    page, md = _report(tmp_path, stores["good"], formats="html,md,pdf")
    for text in (evaluation.TITLE, "planar_2r (2 DoF)", "Ratio to Pinocchio C++", "Pinocchio", "newton_euler"):
        assert text in page and text in md, text
    assert "chain:2 (2 DoF)" not in md                              # a chain is in the figures, not a table of its own
    assert "http://" not in page and "https://" not in page and "<script" not in page
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert set(FIGURES) <= set(figures) and "finding_evaluation_inverse_dynamics.png" in figures
    assert all(f"(figures/{name})" in md for name in figures) and page.count("data:image/png;base64,") == len(figures)
    assert "Generated C of τ (inverse_dynamics) beside Pinocchio's C++ rnea" in md      # its finding
    assert (tmp_path / "report.pdf").read_bytes().startswith(b"%PDF")
    assert "| evaluate |" in md                                      # its run is in the table of runs
    page_of_the_file, _ = _report(tmp_path / "file", stores["good"] / FILENAME)
    assert evaluation.TITLE in page_of_the_file


def test_the_table_shows_the_store_s_numbers(stores, tmp_path):
    frame = load_frame(stores["good"])
    page, md = _report(tmp_path, stores["good"])
    mine = frame[(frame.robot == "planar_2r") & (frame.method == "newton_euler")]
    cells = [f"{format(r.batch_us, '.3g')} (×{format(r.ratio, '.3g')}) ★"          # the only generated row: best
             for r in (_best(frame, "planar_2r", f) for f in FUNCTIONS)]
    numpy = mine[(mine.build == "numpy") & (mine.function == "inverse_dynamics")].batch_us.iloc[0]
    cells += [format(numpy, ".3g"), format(_best(frame, "planar_2r", "inverse_dynamics").ops_after_cse, ",.0f"),
              format(mine[mine.build == "O3-native"].compile_s.max(), ".3g")]
    row = "<td class=''>newton_euler</td><td class=''>casadi</td>" + "".join(
        f"<td class='num'>{html.escape(c)}</td>" for c in cells)
    assert row in page
    assert "| newton_euler | casadi | " + " | ".join(cells) + " |" in md
    cpp = frame[(frame.robot == "planar_2r") & (frame.method == "pinocchio") & (frame.backend == "c++")]
    assert "| Pinocchio | C++ | " + " | ".join(
        format(cpp[cpp.function == f].batch_us.iloc[0], ".3g") for f in FUNCTIONS) + " |" in md
    ratios = ", ".join(f"{s} ×{format(_best(frame, 'chain:2', f).ratio, '.3g')}"
                       for f, s in (("inverse_dynamics", "τ"), ("mass_matrix", "M")))
    assert f"| chain:2 | 2 | {ratios} |" in md
    first = frame.iloc[0]
    overhead = frame[frame.build.isin(["O2", "O3-native"])].loop_overhead_us
    for text in (f"{first.cpu} ({first.cpus} cores) on host {first.host}", f"batch of {first.batch_states:,} seeded",
                 f"{format(overhead.min(), '.3g')}–{format(overhead.max(), '.3g')} µs per state",
                 "-O3 -march=native -DNDEBUG", f"pin {first.pinocchio_version} wheel"):
        assert text in md and html.escape(text) in page, text


def test_the_figures_draw_the_store_s_times_and_pinocchio_as_the_reference(stores):
    frame = evaluation.load([stores["good"] / FILENAME])
    stored = load_frame(stores["good"])
    times = evaluation.against_n(frame, "batch_us")
    assert [ax.get_title() for ax in times.axes] == list(FUNCTIONS)
    for ax, function in zip(times.axes, FUNCTIONS):
        lines = {line.get_label().split("  (")[0]: line for line in ax.get_lines()}
        pin = stored[(stored.robot == "chain:2") & (stored.backend == "c++") & (stored.function == function)]
        assert lines["Pinocchio C++"].get_linestyle() == "--" and lines["Pinocchio C++"].get_color() == "black"
        assert list(lines["Pinocchio C++"].get_ydata()) == [pin.batch_us.iloc[0]]
        assert list(lines["newton_euler / casadi"].get_ydata()) == [_best(stored, "chain:2", function).batch_us]
        assert ax.get_yscale() == "log"
    ratios = evaluation.against_n(frame, "ratio")
    for ax in ratios.axes:
        assert [line.get_ydata()[0] for line in ax.get_lines() if line.get_label().startswith("Pinocchio")] == [1.0]
    bars = evaluation.robot_times(frame).axes
    assert [ax.get_title() for ax in bars] == ["inverse_dynamics: µs per state", "mass_matrix: µs per state"]
    assert [p.get_height() for p in bars[0].patches] == [_best(stored, "planar_2r", "inverse_dynamics").batch_us]


def test_a_cell_without_timings_shows_its_error(stores, tmp_path):
    error = load_frame(stores["bad"]).query("method == 'lagrange'")
    assert error.function.tolist() == ["*"] and error.status.tolist() == ["error"]
    page, md = _report(tmp_path, stores["good"], stores["bad"])
    text = f"planar_2r · lagrange · casadi: error: {error.error.iloc[0]}"
    assert text in md and html.escape(text) in page
    assert "Cells without timings" in md and "<li class='bad'>" in page
    table = md.split("### Ratio to Pinocchio C++")[1]
    assert "| lagrange / casadi | newton_euler / casadi |" in table and "| planar_2r | 2 | error | τ ×" in table
    assert md.count("| evaluate |") == 2                           # both runs


def test_a_folder_with_both_stores_has_both_reports(stores, tmp_path):
    page, md = _report(tmp_path, stores["both"])
    assert evaluation.TITLE in md and "## planar_2r (2 DoF)" in md and "### planar_2r (2 DoF)" in md
    assert set(FIGURES + ["at_a_glance.png", "planar_2r_equivalence.png", "planar_2r_times.png"]) <= {
        p.name for p in (tmp_path / "figures").iterdir()}
    assert md.index("## planar_2r (2 DoF)") < md.index(evaluation.TITLE)     # the formation first
    assert "| bench |" in md and "| evaluate |" in md


def test_a_folder_with_neither_store_is_the_one_line_error(tmp_path):
    run = eombench("report", str(tmp_path), "--out", str(tmp_path / "report"), timeout=120)
    assert run.returncode == 2 and "no such results store" in run.stderr and run.stderr.count("\n") == 1
    assert "eombench evaluate" in run.stderr


def test_the_glance_names_the_fastest_row_and_the_slowest_method_per_function():
    """Three methods on one robot, times chosen so that every pick differs: the fastest row is one backend of one
    method, the slowest method is judged by its own fastest backend (not by its slowest row)."""
    us = {("a", "casadi"): 1.0, ("a", "sympy"): 9.0,      # a's slow backend must not make a the slowest method
          ("b", "casadi"): 4.0, ("b", "sympy"): 3.0,      # b's best: 3.0 — the slowest of the three bests
          ("c", "casadi"): 2.0}
    rows = [{"robot": "arm", "dof": 2, "method": m, "backend": b, "function": f, "build": "O2", "status": "ok",
             "batch_us": t * (1 + k), "single_us": t, "pinocchio_us": 2.0 * (1 + k), "ratio": t / 2.0,
             "ops_after_cse": 10, "compile_s": 0.1, "object_bytes": 1}
            for (m, b), t in us.items() for k, f in enumerate(FUNCTIONS)]
    rows.append({**rows[0], "method": "pinocchio", "backend": "c++", "batch_us": 0.01})   # not a generated row
    table = evaluation.glance_table(pd.DataFrame(rows))
    assert [r["function"] for r in table] == list(FUNCTIONS)
    for r in table:
        assert r["fastest"] == "a / casadi" and r["slowest method"] == "b / sympy" and r["methods"] == "3"
    fastest = table[0][evaluation.FASTEST_US]
    assert fastest.startswith("1") and "×0.5" in fastest
