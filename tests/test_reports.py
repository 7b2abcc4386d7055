"""Reports from benchmark stores, the step-by-step derivations (explain) and the teaching demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp
from typer.testing import CliRunner

from textbook_2r import planar_2r_textbook

from eombench.benchmarks.cli import app
from eombench.reports import explain, plots
from eombench.reports.results import ResultsError, load_results
from eombench.reports.site import write_report
from eombench.robots.catalogue import get_robot

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


def eombench(*args, timeout=600):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """A real store: a bench of planar_2r and a scale over chain:1..4, plus a killed cell."""
    out = tmp_path_factory.mktemp("store")
    bench = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler,general_laws,sympy_kane",
                     "--backends", "sympy,casadi", "--repeat", "2", "--out", str(out), "--quiet")
    assert bench.returncode == 0, bench.stderr
    scale = eombench("scale", "--n", "1..4", "--methods", "newton_euler", "--backends", "casadi,symengine",
                     "--out", str(out), "--quiet")
    assert scale.returncode == 0, scale.stderr
    killed = eombench("bench", "--robots", "planar_2r", "--methods", "lagrange", "--backends", "sympy",
                      "--repeat", "2", "--timeout", "0.5", "--out", str(out), "--quiet")
    assert killed.returncode == 0, killed.stderr
    return out


def test_load_results_is_one_call_and_marks_the_newest_row_of_each_cell(store, tmp_path):
    frame = load_results(store)
    assert {"robot", "method", "backend", "repetition", "status", "canonical_s", "current"} <= set(frame.columns)
    assert frame.current.all()
    twice = load_results([store, store / "results.jsonl"])              # the same rows twice: one of each is current
    assert len(twice) == 2 * len(frame) and twice.current.sum() == len(frame)


def test_a_truncated_last_line_is_reported_and_skipped(store, tmp_path):
    broken = tmp_path / "results.jsonl"
    broken.write_text((store / "results.jsonl").read_text() + '{"robot": "planar_2r", "meth')
    frame = load_results(broken)
    assert len(frame) == len(load_results(store))
    assert frame.attrs["problems"] and "the last line is not a complete JSON row" in frame.attrs["problems"][0]


@pytest.mark.parametrize("content, message", [
    (None, "no such results store"),
    ("", "the store has no results"),
    ('{"robot": "x", "method": "m", "backend": "b", "repetition": 0, "schema": 99}\n', "schema version 99, newer"),
])
def test_a_store_that_cannot_be_read_says_why(content, message, tmp_path):
    path = tmp_path / "results.jsonl"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ResultsError, match=message):
        load_results(tmp_path)
    result = eombench("report", str(tmp_path), "--out", str(tmp_path / "report"), timeout=120)
    assert result.returncode == 2 and message.split(",")[0] in result.stderr and result.stderr.count("\n") == 1


def test_every_figure_is_one_function_of_the_frame(store):
    frame = load_results(store)
    for figure in (plots.time_against_dof(frame), plots.size_against_dof(frame),
                   plots.robot_bars(frame, "planar_2r"), plots.equivalence_matrix(frame, "planar_2r")):
        assert figure.axes
    methods, pairwise, engines = plots.equivalence_tables(frame, "planar_2r")
    assert set(methods) == {"newton_euler", "general_laws", "sympy_kane"}       # lagrange only timed out
    assert (pairwise.to_numpy() < 1e-12).all() and (engines.to_numpy() < 1e-9).all()


def test_the_report_shows_every_cell_including_the_killed_ones(store, tmp_path):
    result = eombench("report", str(store), "--out", str(tmp_path), "--format", "html,md,pdf", timeout=300)
    assert result.returncode == 0, result.stderr
    page = (tmp_path / "index.html").read_text()
    md = (tmp_path / "report.md").read_text()
    for text in ("planar_2r (2 DoF)", "sympy_kane", "timeout ×1", "skipped ×1", "Growth with the number of joints",
                 "newton_euler", "casadi", "symengine"):
        assert text in page and text in md, text
    assert "http://" not in page and "https://" not in page and "<script" not in page     # opens offline
    assert page.count("<img ") == 4 and page.count("data:image/png;base64,") == 4
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == [
        "growth_size.png", "growth_time.png", "planar_2r_equivalence.png", "planar_2r_times.png"]
    assert (tmp_path / "figures.pdf").read_bytes().startswith(b"%PDF")


def test_a_newer_row_of_a_cell_wins_and_the_older_is_listed(store, tmp_path):
    rows = [json.loads(line) for line in (store / "results.jsonl").read_text().splitlines()]
    old = next(r for r in rows if r["method"] == "newton_euler" and r["backend"] == "casadi" and r["robot"] == "planar_2r")
    newer = {**old, "finished": "2099-01-01T00:00:00+00:00", "run_id": "later-run", "equations_s": 123.0}
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows + [newer]))
    frame = load_results(tmp_path)
    cell = frame[(frame.method == "newton_euler") & (frame.backend == "casadi") & (frame.robot == "planar_2r")
                 & (frame.repetition == old["repetition"])]
    assert cell[cell.current].run_id.tolist() == ["later-run"] and (~cell.current).sum() == 1
    written = write_report(frame, tmp_path / "report", ["html"])
    assert "Older results" in written["html"].read_text()


# ---------------------------------------------------------------------------
# explain
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("method, numbers", [
    ("general_laws", ["(10.1)", "(10.2)", "(10.3)", "(10.8)", "(10.6)", "(10.10)", "(10.9)"]),
    ("dalembert", ["(10.20), (10.24)", "(10.21), (10.26)", "(10.16), (10.17)", "(10.13)", "(10.9)"]),
    ("lagrange", ["(8.38)", "(8.7)", "(10.9)"]),
    ("newton_euler", ["(10.1)", "(10.2)", "(10.9)"]),
])
def test_explain_follows_the_handout_and_ends_in_the_textbook_form(method, numbers):
    robot = get_robot("planar_2r")
    d = explain.derive(robot, method)
    text = explain.render(d, "text")
    for number in numbers:
        assert number in text, number
    final = {q.label: q.value for q in d.steps[-1].quantities}
    q = sp.symbols("q1 q2", real=True)
    a, gamma, Q = planar_2r_textbook(robot, q)
    shown = explain.for_display
    assert sp.simplify(final["a"] - shown(sp.Matrix(a))).is_zero_matrix
    assert sp.simplify(final["Q"] - shown(sp.Matrix(Q))).is_zero_matrix
    for g in range(2):
        textbook = shown(sp.Matrix(2, 2, lambda i, j: gamma[i][j][g]))
        assert sp.simplify(final[f"[Γ_αβ,{g + 1}]"] - textbook).is_zero_matrix


def test_explain_general_laws_shows_the_vectors_of_each_body():
    d = explain.derive(get_robot("planar_2r"), "general_laws")
    labels = [q.label for step in d.steps for q in step.quantities]
    for label in ("T_1(1)", "T_1(2)", "T_2(2)", "Ω_1(1)", "Γ_11(2)", "b_2(2)", "F_R(1)"):
        assert label in labels
    assert "T_2(1)" not in labels                      # body 1 is not moved by joint 2: T_2(1) = 0 is left out


@pytest.mark.parametrize("fmt, marker", [("md", "$$"), ("latex", r"\begin{align*}"), ("html", "<math")])
def test_explain_formats(fmt, marker):
    result = CliRunner().invoke(app, ["explain", "planar_2r", "--method", "lagrange", "--format", fmt])
    assert result.exit_code == 0, result.output
    assert marker in result.output and "Lagrange" in result.output


def test_parametric_replaces_the_numbers_by_symbols_with_the_numbers_as_defaults():
    from eombench.robots.parametric import parametric

    robot = get_robot("double_pendulum")
    model = parametric(robot)
    names = {str(s): v for s, v in model.parameters.items()}
    assert names["m_1"] == robot.links[1].mass and names["I_2xx"] == robot.links[2].inertia[0][0]
    assert names["p_2z"] == robot.joints[1].origin_xyz[2] and "p_1y" not in names       # zeros stay zeros
    assert model.numeric().links[1].mass == robot.links[1].mass
    assert parametric(get_robot("planar_2r")) is get_robot("planar_2r")                 # already parametric


@pytest.mark.slow
def test_explain_makes_a_robot_with_numbers_parametric():                  # ~40 s: random rotations to simplify
    result = CliRunner().invoke(app, ["explain", "chain:1", "--method", "general_laws"])
    assert result.exit_code == 0, result.output
    assert "m₁" in result.output and "c_1x" in result.output.replace("c₁ₓ", "c_1x")
    assert "parameters (defaults): c_1x = " in result.output


@pytest.mark.slow
def test_explain_double_pendulum_with_its_full_inertia_tensors():          # ~2 min: sympy simplification
    result = CliRunner().invoke(app, ["explain", "double_pendulum", "--method", "newton_euler"])
    assert result.exit_code == 0, result.output
    assert "m₁" in result.output and "I_2xx" in result.output.replace("I₂ₓₓ", "I_2xx")


@pytest.mark.parametrize("args, message", [
    (["explain", "nao", "--method", "lagrange"], "unknown robot 'nao'; known: planar_2r"),
    (["explain", "planar_2r", "--method", "hamilton"], "newton_euler"),
    (["explain", "iiwa", "--method", "lagrange"], "has 7 DoF; explain and demo show derivations of robots with at "
                                                  "most 3 DoF: planar_2r, double_pendulum"),
    (["demo", "--robot", "puma560"], "has 6 DoF"),
    (["explain", "planar_2r", "--method", "lagrange", "--format", "pdf"], "--format 'pdf' is not one of"),
])
def test_explain_and_demo_bad_input_lists_the_valid_names(args, message):
    result = eombench(*args, timeout=120)
    assert result.returncode == 2 and message in result.stderr and result.stderr.count("\n") == 1


# ---------------------------------------------------------------------------
# demo
# ---------------------------------------------------------------------------


def test_demo_of_planar_2r_shows_all_methods_one_form_and_the_verdicts(tmp_path):
    result = eombench("demo", "--out", str(tmp_path), timeout=600)
    assert result.returncode == 0, result.stderr + result.stdout
    out = result.stdout
    assert "verdict: the four methods reduce to the same form (10.9), and it agrees with Pinocchio, MuJoCo and PyBullet" in out
    assert "6/6 pairs of methods agree exactly" in out
    for engine in ("pinocchio", "mujoco", "pybullet"):
        assert f"{engine}" in out
    page = (tmp_path / "demo.html").read_text()
    for title in ("General laws of mechanics", "Alembert&#x27;s principle", "Lagrange", "Newton–Euler", "The one form (10.9)",
                  "Agreement with the engines"):
        assert title in page
    assert page.count("<math") > 40 and "http://" not in page.replace("http://www.w3.org", "")
    assert (tmp_path / "demo.md").read_text().count("$$") > 40
    assert r"\begin{align*}" in (tmp_path / "demo.tex").read_text()
    assert (tmp_path / "summary.txt").read_text().strip() in out
