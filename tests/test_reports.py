"""Reports from benchmark stores, the step-by-step derivations (explain) and the teaching demo."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp
from textbook_2r import planar_2r_textbook
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app
from eombench.benchmarks.results.load import ResultsError, load_results
from eombench.reports import explain, literature, plots
from eombench.reports.site import write_report
from eombench.robots.catalogue import get_robot

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


def eombench(*args, timeout=600):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def store(small_store, tmp_path_factory):
    """A real store: the run's small store (a bench of planar_2r and a scale over chain:1..4, conftest), copied, plus a
    killed cell."""
    out = tmp_path_factory.mktemp("store") / "results"
    shutil.copytree(small_store, out)
    # the Lagrange peer forms puma560 in about a minute and a half: a 0.3 s limit on the formation kills it
    killed = eombench("bench", "--robots", "puma560", "--methods", "sympy_lagrange", "--backends", "sympy",
                      "--target", "mhg", "--repeat", "2", "--timeout", "0.3", "--out", str(out), "--quiet")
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
    assert frame.attrs["problems"] and "the last line is an incomplete row" in frame.attrs["problems"][0]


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
    for figure in (plots.time_against_dof(frame), plots.size_against_dof(frame), plots.robot_bars(frame, "planar_2r"),
                   plots.robot_bars(frame, "planar_2r", "mhg"), plots.equivalence_matrix(frame, "planar_2r")):
        assert figure.axes
    methods, pairwise, engines = plots.equivalence_tables(frame, "planar_2r")
    assert set(methods) == {"newton_euler", "general_laws", "dalembert", "sympy_kane"}   # sympy_lagrange timed out
    assert (pairwise.to_numpy() < 1e-12).all() and (engines.to_numpy() < 1e-9).all()


@pytest.mark.slow
def test_the_report_shows_every_cell_including_the_killed_ones(store, tmp_path):
    result = eombench("report", str(store), "--out", str(tmp_path), "--format", "html,md,pdf", timeout=300)
    assert result.returncode == 0, result.stderr
    page = (tmp_path / "index.html").read_text()
    md = (tmp_path / "report.md").read_text()
    for text in ("planar_2r (2 DoF)", "sympy_kane", "timeout ×1", "skipped ×1", "Growth with the number of joints",
                 "newton_euler", "casadi", "symengine"):
        assert text in page and text in md, text
    assert "http://" not in page and "https://" not in page and "<script" not in page     # opens offline
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert page.count("<img ") == page.count("data:image/png;base64,") == len(figures)     # every figure, once
    assert {"at_a_glance.png", "growth_size.png", "growth_time.png", "planar_2r_equivalence.png",
            "planar_2r_equivalence_mhg.png", "planar_2r_times.png", "planar_2r_times_mhg.png",
            "puma560_times_mhg.png"} <= set(figures)                                    # one chart per target
    assert all(f"(figures/{name})" in md for name in figures)
    # the report opens with what a reader came for: the findings, then per robot and target the fastest row and
    # each peer's multiple
    assert page.index("id='findings'") < page.index("id='at-a-glance'") < page.index("<h2 id='runs'>Runs</h2>")
    assert md.index("## Findings") < md.index("## At a glance") < md.index("## Runs")
    glance = page[page.index("id='at-a-glance'"):page.index("<h2 id='canonical'>")]
    rows = load_results([str(store)])
    ok = rows[rows.current & (rows.robot == "planar_2r") & (rows.target == "mhg") & (rows.status == "ok")]
    medians = ok.groupby(["method", "backend"]).mhg_s.median()         # recomputed here from the rows themselves
    ours = medians[[m != "sympy_kane" for m, _ in medians.index]]
    (method, backend), fastest = ours.idxmin(), ours.min()
    kane = medians["sympy_kane"].iloc[0]
    assert f"{method} on {backend}" in glance and f"sympy_kane {kane / fastest:,.3g}×" in glance
    assert "Growth with the number of joints N" in glance
    findings = page[page.index("id='findings'"):page.index("id='at-a-glance'")]
    assert f"sympy_kane (sympy) beside eombench, like with like: for M, h, g, {kane / fastest:,.3g}×" in findings
    for text in ("M(q), h(q, q̇) = C(q, q̇) q̇ and g(q) (--target mhg)", "planar_2r: the peers beside eombench",
                 "No peer forms the Christoffel symbols"):                          # the peers only within a target
        assert text in page and text in md, text
    assert (tmp_path / "report.pdf").read_bytes().startswith(b"%PDF")


def test_a_newer_row_of_a_cell_wins_and_the_older_is_listed(store, tmp_path):
    rows = [json.loads(line) for line in (store / "results.jsonl").read_text().splitlines()]
    old = next(r for r in rows if r["method"] == "newton_euler" and r["backend"] == "casadi"
               and r["robot"] == "planar_2r" and r["target"] == "canonical")
    newer = {**old, "finished": "2099-01-01T00:00:00+00:00", "run_id": "later-run", "equations_s": 123.0}
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows + [newer]))
    frame = load_results(tmp_path)
    cell = frame[(frame.method == "newton_euler") & (frame.backend == "casadi") & (frame.robot == "planar_2r")
                 & (frame.repetition == old["repetition"]) & (frame.target == "canonical")]
    assert cell[cell.current].run_id.tolist() == ["later-run"] and (~cell.current).sum() == 1
    written = write_report(frame, tmp_path / "report", ["html"])
    assert "Older results" in written["html"].read_text()


# ---------------------------------------------------------------------------
# New store columns: target (canonical | tau), check_status, operation kinds; the tau study
# ---------------------------------------------------------------------------

FINISHED = "2025-01-01T00:00:00+00:00"


def _row(**values) -> dict:
    row = {"robot": "chain:1", "dof": 1, "method": "newton_euler", "backend": "casadi", "repetition": 0,
           "status": "ok", "finished": FINISHED, "run_id": "synthetic", "kind": "scale", "timeout_s": 60.0,
           "check_timeout_s": 30.0}
    return {**row, **values}


def _synthetic_store(folder: Path) -> Path:
    """Rows as the new harness writes them: a bench of planar_2r (one formation killed, one check that ran out),
    a canonical scale over chain:1..8 (a check that ran out at N = 6, a formation timeout at N = 8) and a
    ``--target tau`` scale with operation counts by kind (RNE-like 150N − 40 multiplications)."""
    rows = []
    for rep in (0, 1):
        rows.append(_row(robot="planar_2r", dof=2, kind="bench", method="general_laws", backend="symengine",
                         repetition=rep, canonical_s=0.5 + rep, equations_s=0.2, ops_after_cse=300,
                         check_status="timeout" if rep else "ok", check_s=None if rep else 0.4,
                         equivalent=None if rep else True, terms="a, Γ, Q"))
        rows.append(_row(robot="planar_2r", dof=2, kind="bench", method="lagrange", backend="sympy", repetition=rep,
                         status="timeout" if rep == 0 else "skipped", check_status="skipped", terms="a, Γ, Q"))
    for n in range(1, 9):
        rows.append(_row(robot=f"chain:{n}", dof=n, method="general_laws", backend="symengine", terms="a, Γ, Q",
                         target="canonical", equations_s=0.01 * n ** 2, canonical_s=0.02 * n ** 2.5,
                         ops_after_cse=100 * n ** 3, check_status="timeout" if n == 6 else "ok",
                         check_s=None if n == 6 else 1.0, equivalent=None if n == 6 else True))
        rows.append(_row(robot=f"chain:{n}", dof=n, method="dalembert", backend="casadi", target="canonical",
                         status="timeout" if n == 8 else "ok", check_status="skipped" if n == 8 else "ok",
                         canonical_s=None if n == 8 else 0.01 * n ** 3, ops_after_cse=None if n == 8 else 50 * n ** 2,
                         equivalent=None if n == 8 else True))
        for method, backend, muls, adds in (("newton_euler", "casadi", 150, 131), ("lagrange", "symengine", 400, 300)):
            if method == "lagrange" and n == 8:
                rows.append(_row(robot=f"chain:{n}", dof=n, method=method, backend=backend, target="tau",
                                 status="timeout", check_status="skipped", terms="τ"))
                continue
            rows.append(_row(robot=f"chain:{n}", dof=n, method=method, backend=backend, target="tau", terms="τ",
                             equations_s=0.001 * n ** 2, ops_equations_muls_after_cse=muls * n - 40 + n % 3,
                             ops_equations_adds_after_cse=adds * n - 40, ops_equations_after_cse=(muls + adds) * n,
                             check_status="ok", check_s=0.1, equivalent=True))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return folder


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    return load_results(_synthetic_store(tmp_path_factory.mktemp("synthetic")))


def test_old_rows_are_canonical_and_their_check_status_comes_from_equivalent(tmp_path):
    old = [_row(equivalent=True), _row(backend="sympy", equivalent=False),
           _row(backend="symengine", status="timeout", equivalent=None)]
    tau = _row(target="tau", check_status="timeout", finished="2025-02-01T00:00:00+00:00")
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in old + [tau]))
    frame = load_results(tmp_path)
    assert frame.target.tolist() == ["canonical", "canonical", "canonical", "tau"]
    assert frame.check_status.tolist() == ["ok", "failed", "", "timeout"]
    assert frame.check_status_derived.tolist() == [True, True, True, False]
    assert frame.terms.tolist() == ["a, Γ, Q", "a, Γ, Q", "a, Γ, Q", "τ"]
    # (chain:1, newton_euler, casadi, 0) formed as canonical and as tau: two cells, both current
    assert frame.current.all()


def test_literature_formulas_are_in_one_place_and_say_what_was_confirmed():
    by_key = {e["key"]: e for e in literature.INVERSE_DYNAMICS}
    rne, rl, uk = by_key["rne"], by_key["recursive_lagrange"], by_key["uicker_kahn"]
    assert (literature.formula(rne, "multiplications") == "150n − 48"
            and literature.formula(rne, "additions") == "131n − 48")
    assert (literature.count(rne, "multiplications", 6), literature.count(rne, "additions", 6)) == (852, 738)
    assert literature.formula(uk, "multiplications") == "32½n⁴ + 86 5/12 n³ + 171¼n² + 53⅓n − 128"
    assert literature.formula(uk, "additions") == "25n⁴ + 66⅓n³ + 129½n² + 42⅓n − 96"
    assert literature.count(uk, "additions", 6) == uk["at_6"]["additions"] == 51548
    # The source's multiplication polynomial and its n = 6 count disagree; both are kept and the note says so.
    assert literature.count(uk, "multiplications", 6) == 67143 and uk["at_6"]["multiplications"] == 66271
    assert [e["key"] for e in literature.INVERSE_DYNAMICS if not e["confirmed"]] == ["recursive_lagrange"]
    assert literature.count(rl, "multiplications", 6) == rl["at_6"]["multiplications"] == 4388
    note = literature.note()
    assert note.startswith("Reference lines:") and literature.HOLLERBACH_1980 in note and "730–736" in note
    assert "Not confirmed" in note and "830n − 592" in note and "67,143" in note and "66,271" in note


@pytest.mark.slow
def test_the_stanford_arm_is_set_beside_kane_and_levinsons_published_count(tmp_path):
    """A real ``--target tau`` bench of the Stanford arm: its section of the report lists the published count
    (marked not confirmed) and each formed row's multiplications and additions as the store has them."""
    bench = eombench("bench", "--robots", "stanford", "--methods", "newton_euler", "--backends", "casadi,symengine",
                     "--target", "tau", "--repeat", "1", "--out", str(tmp_path), "--quiet")
    assert bench.returncode == 0, bench.stderr
    frame = load_results(tmp_path)
    write_report(frame, tmp_path / "report", formats=("md",))
    md = (tmp_path / "report" / "report.md").read_text()
    section = md[md.index("### stanford: τ beside the published count"):]
    assert "Kane & Levinson" in section and "| 646 | 394 | not confirmed" in section
    for r in frame.itertuples():
        muls, adds = (getattr(r, column) for column in plots.TAU_COUNTS.values())
        assert f"| newton_euler / {r.backend} | {muls:,.0f} | {adds:,.0f} | formed (this run) |" in section
    assert literature.arm_table("puma560", [{"method": "m", "backend": "b", "multiplications": 1,
                                             "additions": 1}]) == []        # nothing published for it


def test_the_tau_figure_has_multiplications_and_additions_with_fits_and_the_published_lines(synthetic):
    fig = plots.tau_operations_against_dof(synthetic)
    axes = fig.axes
    assert [ax.get_title() for ax in axes] == ["τ: multiplications after CSE", "τ: additions after CSE"]
    for ax, kind in zip(axes, ("multiplications", "additions")):
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        fitted = next(t for t in labels if t.startswith("newton_euler / casadi"))
        assert re.search(r"k = 1\.\d\d \[\d\.\d\d, \d\.\d\d\]", fitted), fitted
        lines = {line.get_label(): line for line in ax.get_lines()}
        rne = lines["recursive Newton–Euler (Luh, Walker & Paul): "
                    f"{literature.formula(literature.INVERSE_DYNAMICS[0], kind)}"]
        n, y = rne.get_data()
        assert y[list(n).index(6)] == {"multiplications": 852, "additions": 738}[kind]
        assert any("not confirmed" in t for t in labels)
        star = next(c for c in ax.collections if c.get_label().startswith("Uicker/Kahn as tabulated"))
        assert star.get_offsets().tolist() == [[6, {"multiplications": 66271, "additions": 51548}[kind]]]
        assert "formation timeout (at the time limit)" in labels
        # the ops of the lagrange cells stop at N = 7: a cross marks N = 8, not a point on the line
        ours = lines[next(t for t in labels if t.startswith("lagrange / symengine"))]
        assert list(ours.get_xdata()) == list(range(1, 8))


def test_every_bar_chart_draws_its_grid_behind_the_bars(synthetic):
    ax = plots.robot_bars(synthetic, "planar_2r").axes[0]
    assert ax.patches and ax.get_axisbelow() is True
    assert ax.xaxis.get_zorder() < min(p.get_zorder() for p in ax.patches)             # drawn before the bars
    texts = [t.get_text() for t in ax.texts]
    assert any("check timeout ×1" in t for t in texts)                          # formed, then its check ran out
    assert any(t.strip() == "formation timeout (limit 60 s)" for t in texts)


def test_a_check_that_ran_out_is_drawn_as_a_formed_point_not_as_a_timeout(synthetic):
    ax = plots.time_against_dof(synthetic[synthetic.robot.str.startswith("chain:")]).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "check timeout (formation finished; not checked)" in labels
    general = next(line for line in ax.get_lines() if line.get_label().startswith("general_laws / symengine"))
    assert 6 in list(general.get_xdata())                               # its time counts
    assert re.search(r"k = 2\.\d\d \[", general.get_label())
    late = [c for c in ax.collections if len(c.get_offsets()) and c.get_offsets()[:, 0].tolist() == [6]]
    assert late and all(c.get_facecolors().size == 0 or (c.get_facecolors()[:, 3] == 0).all() for c in late)
    crosses = [c for c in ax.collections if len(c.get_offsets()) and c.get_offsets()[:, 0].tolist() == [8]]
    assert [c.get_offsets()[0, 1] for c in crosses] == [60.0]          # dalembert killed at N = 8: at its limit
    assert "formation timeout (at the time limit)" in labels


def test_the_report_has_the_tau_section_the_check_column_and_intervals(synthetic, tmp_path):
    written = write_report(synthetic, tmp_path, ["html", "md"])
    page, md = written["html"].read_text(), written["md"].read_text()
    for text in ("Inverse dynamics τ: operations after CSE against N", "Reference lines:", "Hollerbach",
                 "Published counts for a general n-link arm", "150n − 48", "131n − 48", "852", "738", "66,271",
                 "51,548", "not confirmed", "formation timeout at N = 8", "formation timeout ×1", "check timeout ×1",
                 "timeout ×1 (limit 30 s)"):
        assert text in page and text in md, text
    growth = "".join(str(r) for r in write_report.__globals__["build"](synthetic, []).growth["table"])
    assert re.search(r"check (ran out|timeout) at N = 6", growth), growth          # listed, not a formation timeout
    assert (tmp_path / "figures" / "tau_operations.png").exists()
    assert "http://" not in page and "https://" not in page
    assert re.search(r"<td class='num'>2\.\d\d \[\d\.\d\d, \d\.\d\d\]</td>", page)    # time exponent with its CI
    robot = next(r for r in write_report.__globals__["build"](synthetic, []).robots if r["name"] == "planar_2r")
    (canonical,) = [t["table"] for t in robot["targets"] if t["target"] == "canonical"]
    general = next(r for r in canonical if r["method"] == "general_laws")
    assert general["status"] == "ok ×1, check timeout ×1" and general["equivalent"] == "yes"   # unknown ≠ failed
    assert general["check"].startswith("ok ×1 (0.4 s), timeout ×1")
    lagrange = next(r for r in canonical if r["method"] == "lagrange")
    assert lagrange["status"] == "formation timeout ×1, skipped ×1"
    assert lagrange["formed"] == "" and robot["targets"][0]["title"].endswith("a, Γ, Q")   # its heading says it
    tau = write_report.__globals__["build"](synthetic, []).tau["table"]
    assert [(r["method"], r["× at N = 6"], r["+ at N = 6"]) for r in tau] == [("lagrange", "2,360", "1,760"),
                                                                              ("newton_euler", "860", "746")]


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


def test_demo_of_planar_2r_shows_all_methods_one_form_and_the_verdicts(planar_2r_demo):
    result, tmp_path = planar_2r_demo
    assert result.returncode == 0, result.stderr + result.stdout
    out = result.stdout
    assert ("verdict: the four methods reduce to the same form (10.9), and it agrees with Pinocchio, MuJoCo "
            "and PyBullet" in out)
    assert "6/6 pairs of methods agree exactly" in out
    for engine in ("pinocchio", "mujoco", "pybullet"):
        assert f"{engine}" in out
    page = (tmp_path / "demo.html").read_text()
    for title in ("General laws of mechanics", "Alembert&#x27;s principle", "Lagrange", "Newton–Euler",
                  "The one form (10.9)", "Agreement with the engines"):
        assert title in page
    assert page.count("<math") > 40 and "http://" not in page.replace("http://www.w3.org", "")
    assert (tmp_path / "demo.md").read_text().count("$$") > 40
    assert r"\begin{align*}" in (tmp_path / "demo.tex").read_text()
    assert (tmp_path / "summary.txt").read_text().strip() in out
