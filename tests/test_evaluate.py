"""``eombench evaluate``: generated code timed beside Pinocchio, rows in a durable store."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pandas as pd
import pytest

from eombench.benchmarks.codegen import FUNCTIONS
from eombench.benchmarks.results.analysis import load_frame
from eombench.benchmarks.results.schema import EVALUATION_FILENAME as FILENAME
from eombench.benchmarks.runner.evaluation_cell import check_and_time

STATES = 300


def eombench(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "eombench.benchmarks.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluation")
    done = eombench("evaluate", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "sympy,casadi",
                    "--states", str(STATES), "--budget", "0.01", "--out", str(out))
    return out, done


def test_every_function_and_build_has_a_checked_timed_row(run):
    out, done = run
    assert done.returncode == 0, done.stderr
    frame = load_frame(out)
    mine = frame[frame["method"] == "newton_euler"]
    assert len(mine) == 2 * len(FUNCTIONS) * 3
    assert set(mine["build"]) == {"O2", "O3-native", "numpy"} and set(mine["status"]) == {"ok"}
    assert (mine["check_max_rel"] <= 1e-12).all()
    assert (mine["batch_states"] == STATES).all() and (mine["batch_us"] > 0).all() and (mine["repeats"] >= 3).all()
    assert (mine["ops_after_cse"] > 0).all()
    c = mine[mine["build"] != "numpy"]
    assert (c["compile_s"] > 0).all() and (c["object_bytes"] > 0).all() and (c["loop_overhead_us"] > 0).all()


def test_pinocchio_is_timed_in_cpp_and_python_and_the_ratio_is_to_its_cpp_time(run):
    out, _ = run
    frame = load_frame(out)
    pin = frame[frame["method"] == "pinocchio"]
    assert set(zip(pin["backend"], pin["build"])) == {("c++", "O3-native"), ("python", "python")}
    assert set(pin["pinocchio_function"]) == {"rnea", "crba", "computeCoriolisMatrix", "computeGeneralizedGravity",
                                              "computeJointTorqueRegressor"}    # Y beside a base_regressor
    cpp = pin[pin["backend"] == "c++"].set_index("function")["batch_us"]
    mine = frame[frame["method"] == "newton_euler"]
    for _, row in mine.iterrows():
        assert row["pinocchio_us"] == cpp[row["function"]]
        assert row["ratio"] == pytest.approx(row["batch_us"] / cpp[row["function"]], rel=1e-12)


def test_progress_says_from_the_first_second_which_cell_which_phase_and_how_many_are_left(run):
    """``evaluate`` printed nothing for its first 97 s (Pinocchio's C++ program building, then the cells); each step
    is a line now, with the time since the start."""
    _, done = run
    lines = [line for line in done.stderr.splitlines() if line.startswith("[")]
    clocks = [float(re.match(r"\[\s*([0-9.]+) s\]", line).group(1)) for line in lines]
    assert clocks and clocks[0] < 1.0 and clocks == sorted(clocks)
    text = " ".join(done.stderr.split())
    assert "2 cells to run" in text and "Pinocchio on planar_2r: timing Pinocchio in C++" in text
    assert "Pinocchio on planar_2r: timing Pinocchio from Python" in text
    for number, backend in ((1, "sympy"), (2, "casadi")):
        cell = f"cell {number} of 2"
        assert f"{cell} ({2 - number} left after it): planar_2r · newton_euler · {backend}: starting" in text
        for step in ("formation (the method's (10.9) and the four functions)", "check phase", "compiling the C code",
                     "checking the code against Pinocchio", "timing the code"):
            assert f"{cell}: planar_2r · newton_euler · {backend}: {step}" in text, (cell, step)


def test_the_summary_names_pinocchio_and_the_cells(run):
    _, done = run
    assert "Pinocchio" in done.stdout and "newton_euler" in done.stdout and "×" in done.stdout


def test_a_rerun_runs_only_what_is_missing(run):
    out, _ = run
    before = (out / FILENAME).read_text()
    done = eombench("evaluate", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "sympy,casadi",
                    "--states", str(STATES), "--budget", "0.01", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "resuming: 2 of 2 cells" in done.stderr
    assert (out / FILENAME).read_text() == before


def test_the_generated_code_is_kept_beside_the_store(run):
    out, _ = run
    assert (out / "code" / "planar_2r" / "newton_euler-casadi" / "planar_2r.c").exists()


@pytest.mark.parametrize("args, message", [
    (("--robots", "nosuch"), "nosuch"),
    (("--methods", "lagrang"), "--methods: unknown name 'lagrang'"),
    (("--backends", "maxima"), "--backends: unknown name 'maxima'"),
    (("--states", "0"), "--states must be at least 1"),
    (("--budget", "-1"), "--budget must be a positive number"),
    (("--max-ops", "0"), "--max-ops must be a positive number"),
])
def test_bad_input_is_refused_before_any_work(tmp_path, args, message):
    done = eombench("evaluate", *args, "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and message in done.stderr and done.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_code_that_differs_from_pinocchio_fails_the_cell_and_names_the_function(tmp_path):
    """A method with the sign of one gravity term flipped is still form (10.9): only Pinocchio can tell."""
    from plugins.wrong_methods import FlippedGravity

    from eombench.benchmarks.codegen import evaluation_terms
    from eombench.robots.catalogue import get_robot

    robot = get_robot("planar_2r").numeric()
    formed = FlippedGravity().form(robot, "casadi")
    spec = {"folder": str(tmp_path), "robot": "planar_2r", "method": "flipped_gravity", "backend": "casadi",
            "states": 50, "budget_s": 0.01}
    result = check_and_time(spec, robot, formed, evaluation_terms(formed))
    assert result["status"] == "failed"
    assert "differs from Pinocchio" in result["check"]
    assert result["check"].split(": ")[1].split()[0] in ("inverse_dynamics", "gravity")
    assert "rows" not in result


def test_json_output_is_json(run):
    out, _ = run
    done = eombench("evaluate", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                    "--states", str(STATES), "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    best = pd.DataFrame(data["best"])
    assert set(best["function"]) == set(FUNCTIONS) and data["failures"] == []


def test_a_cell_past_its_check_timeout_is_a_row_that_says_so_and_the_run_goes_on(tmp_path):
    done = eombench("evaluate", "--robots", "planar_2r", "--methods", "lagrange", "--backends", "sympy",
                    "--states", "50", "--budget", "0.01", "--check-timeout", "0.2", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr             # a limit is a result, not a failure
    frame = load_frame(tmp_path)
    (row,) = frame[frame["method"] == "lagrange"].to_dict(orient="records")
    assert (row["status"], row["function"], row["build"]) == ("timeout", "*", "*")
    assert "--check-timeout" in row["error"] and "the formation had finished" in row["error"]
    assert set(frame[frame["method"] == "pinocchio"]["status"]) == {"ok"}


def test_a_cell_whose_largest_function_is_over_max_ops_is_not_compiled_and_its_row_says_so(tmp_path):
    """planar_2r's Lagrangian Coriolis matrix has more than 20 operations after CSE; its gravity fewer: the row names
    the largest function and its count, with the others', and the run goes on (a limit is a result)."""
    done = eombench("evaluate", "--robots", "planar_2r", "--methods", "lagrange,newton_euler", "--backends", "casadi",
                    "--states", "50", "--budget", "0.01", "--max-ops", "20", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    frame = load_frame(tmp_path)
    rows = frame[frame["method"] != "pinocchio"].to_dict(orient="records")
    assert {(r["method"], r["status"], r["function"], r["build"]) for r in rows} == {
        ("lagrange", "skipped", "*", "*"), ("newton_euler", "skipped", "*", "*")}
    for row in rows:
        counted = dict(re.findall(r"(\w+) ([\d,]+)(?=[,)])", row["error"].split("(the largest function a cell "
                                                                                   "compiles; ")[1]))
        largest = max(counted, key=lambda name: int(counted[name].replace(",", "")))
        assert row["error"].startswith(f"not generated: {largest} has {counted[largest]} operations after CSE, "
                                       "over --max-ops 20")
        assert int(counted["gravity"].replace(",", "")) < int(counted[largest].replace(",", ""))
        assert row["max_ops"] == 20 and not list(tmp_path.glob(f"code/planar_2r/{row['method']}-*/*.c"))


def test_a_cell_killed_at_the_memory_limit_in_its_check_says_how_much_the_cell_and_its_compilers_held(tmp_path):
    """The supervisor's result of a cell killed in its check phase (GCC's gigabytes count with the cell's) becomes
    one row that gives the limit and the resident size at the kill, not the formation's peak."""
    from eombench.benchmarks.runner.evaluation import EvalCell, EvalPlan, EvalRunner, open_store

    plan = EvalPlan(["talos"], ["gibbs_appell"], ["symengine"], timeout=600, check_timeout=1800, memory_mb=8000,
                    states=10, budget_s=0.01)
    with open_store(tmp_path) as store:
        (row,) = EvalRunner(plan, store)._cell_rows(
            EvalCell("talos", "gibbs_appell", "symengine"),
            {"status": "ok", "check_status": "memory", "check_peak_rss_mb": 8123.4, "peak_rss_mb": 249.0,
             "formation_s": 0.2, "dof": 36})
    assert (row["status"], row["function"], row["build"]) == ("memory", "*", "*")
    assert "the memory limit of 8000 MB (--memory; 8123 MB resident, the cell and its compilers)" in row["error"]
    assert row["check_peak_rss_mb"] == 8123.4 and row["peak_rss_mb"] == 249.0
