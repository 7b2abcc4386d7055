"""The formation benchmark: cells in fresh processes with limits, a store that survives a killed run
and resumes, the check against the reference, the verbs and their bad input, dask."""

from __future__ import annotations

import concurrent.futures as cf
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app
from eombench.benchmarks.cli.bench import parse_sizes
from eombench.benchmarks.harness.verdict import judge
from eombench.benchmarks.results.analysis import fit_exponent, fit_growth, scale_summary
from eombench.benchmarks.results.schema import TERMS
from eombench.benchmarks.results.store import Store, load, read_records
from eombench.benchmarks.runner.bench import Cell, Plan, Runner
from eombench.benchmarks.runner.supervisor import execute

REQUIRED_COLUMNS = ["robot", "dof", "method", "backend", "repetition", "status", "equations_s", "canonical_s",
                    "peak_rss_mb", "ops_before_cse", "ops_after_cse", "equivalent", "python", "platform", "cpu",
                    "sympy_version", "symengine_version", "casadi_version", "commit", "finished", "run_id"]


CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


def eombench(*args, timeout=600):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)


def _run_plan(plan: Plan, folder, jobs: int = 2) -> list[dict]:
    with Store(folder) as store, cf.ThreadPoolExecutor(jobs) as pool:
        return Runner(plan, store, pool, jobs).run()


# ---------------------------------------------------------------------------
# One small real run: the store, its columns, the check
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    result = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler,general_laws,sympy_kane",
                      "--target", "canonical,mhg", "--repeat", "2", "--out", str(out), "--quiet")
    return out, result


def test_bench_writes_a_store_pandas_reads_with_one_call(small_run):
    out, result = small_run
    assert result.returncode == 0, result.stderr + result.stdout
    frame = pd.read_json(out / "results.jsonl", lines=True)
    assert set(REQUIRED_COLUMNS) <= set(frame.columns)
    # per target: 2 methods × 3 backends + the Kane peer on sympy, 2 repetitions each
    assert len(frame) == 2 * (2 * 3 + 1) * 2
    kane = frame[frame.method == "sympy_kane"]
    assert kane.backend.unique().tolist() == ["sympy"]
    # the peers give no Christoffel symbols: not applicable to the canonical target, without a process
    canonical, mhg = frame[frame.target == "canonical"], frame[frame.target == "mhg"]
    assert set(canonical[canonical.method == "sympy_kane"].status) == {"not applicable"}
    ran = frame[frame.status != "not applicable"]
    assert set(ran.status) == {"ok"} and ran.equivalent.all() and len(ran) == len(frame) - 2
    ours = canonical[canonical.method != "sympy_kane"]
    assert (ours.canonical_s >= ours.equations_s).all() and ours.ops_after_cse.gt(0).all()
    assert (ours.ops_after_cse <= ours.ops_before_cse).all()
    assert mhg.canonical_s.isna().all() and (mhg.mhg_s >= mhg.equations_s).all()
    assert set(frame.terms) == {"a, Γ, Q", "M, h, g"} and (frame.terms == frame.target.map(TERMS)).all()
    assert "planar_2r" in result.stdout and "peer sympy_kane (M, h, g)" in result.stdout
    assert "the time of eombench's fastest M, h, g" in result.stdout
    assert "not applicable: sympy_kane — no peer forms the Christoffel symbols" in result.stdout
    for engine in ("pinocchio", "mujoco", "pybullet"):            # every cell beside every engine
        assert ran[f"vs_{engine}"].lt(1e-9).all(), engine
    assert ours.fingerprint.map(len).eq(3 * 3 * 2).all()
    # a fresh --out: the peer's refused canonical rows this run wrote are no resume
    assert "resuming" not in result.stderr, result.stderr


def test_a_peer_named_in_methods_runs_on_its_engine_added_to_the_backends(tmp_path):
    """``--backends casadi`` with the sympy peer ``sympy_kane`` named: the peer runs on sympy, and the run says that
    it added the backend (it refused the command before)."""
    result = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler,sympy_kane", "--backends", "casadi",
                      "--target", "mhg", "--repeat", "1", "--out", str(tmp_path), "--quiet")
    assert result.returncode == 0, result.stderr
    note = "--backends: added sympy for the peer sympy_kane, which runs on it only"
    assert note in result.stdout and note in result.stderr and "resuming" not in result.stderr
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert {(r["method"], r["backend"], r["status"]) for r in rows} == {("newton_euler", "casadi", "ok"),
                                                                        ("sympy_kane", "sympy", "ok")}


def test_a_rerun_runs_nothing_and_force_adds_rows_beside_the_old(small_run, tmp_path):
    out, _ = small_run
    before = (out / "results.jsonl").read_text()
    again = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler,general_laws,sympy_kane",
                     "--target", "canonical,mhg", "--repeat", "2", "--out", str(out), "--quiet")
    assert again.returncode == 0
    assert (out / "results.jsonl").read_text() == before          # nothing ran, nothing rewritten
    forced = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                      "--target", "canonical", "--repeat", "1", "--out", str(out), "--quiet", "--force")
    assert forced.returncode == 0
    after = (out / "results.jsonl").read_text()
    assert after.startswith(before) and len(after.splitlines()) == len(before.splitlines()) + 1


def test_a_cell_formed_by_other_code_is_run_again(small_run, tmp_path):
    import shutil

    out, _ = small_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("*.lock"))
    rows = [json.loads(line) for line in (copy / "results.jsonl").read_text().splitlines()]
    assert len({r["source_hash"] for r in rows if r["method"] == "newton_euler"}) == 1
    stale = next(i for i, r in enumerate(rows)       # repetition 1: the one row of its cell (--force adds #0)
                 if r["method"] == "newton_euler" and r["backend"] == "casadi" and r["repetition"] == 1)
    rows[stale]["source_hash"] = "edited-code"
    (copy / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    again = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                     "--target", "canonical", "--repeat", "2", "--out", str(copy), "--quiet")
    assert again.returncode == 0 and "formed by other code" in again.stderr
    after = [json.loads(line) for line in (copy / "results.jsonl").read_text().splitlines()]
    assert len(after) == len(rows) + 1 and after[-1]["repetition"] == rows[stale]["repetition"]


def test_the_check_names_the_entry_where_a_result_differs_from_the_reference():
    rng = np.random.default_rng(0)
    reference = {"status": "ok", "values": {"a": rng.normal(size=(2, 2, 2)).tolist(),
                                            "gamma": rng.normal(size=(2, 2, 2, 2)).tolist(),
                                            "Q": rng.normal(size=(2, 2)).tolist()}}
    good = {"status": "ok", "reduced": True, "values": {"residuals": json.loads(json.dumps(reference["values"]))}}
    assert judge(good, reference, 1e-8)["equivalent"] is True
    bad = json.loads(json.dumps(good))
    bad["values"]["residuals"]["gamma"][1][0][1][0] += 0.5
    verdict = judge(bad, reference, 1e-8)
    assert verdict["equivalent"] is False and "Γ_12,1 at state 1" in verdict["check"]
    not_reduced = {**good, "reduced": False, "check": "affine in q̈: E_1 ..."}
    assert judge(not_reduced, reference, 1e-8)["equivalent"] is False
    assert judge(good, None, 1e-8)["equivalent"] is None


# ---------------------------------------------------------------------------
# Limits: time, memory, errors; a killed cell stops its group
# ---------------------------------------------------------------------------


def test_a_cell_over_its_time_limit_is_killed_and_recorded_as_timeout_soon_after():
    # Lagrange on sympy forms a random 12-joint chain in more than a minute here (the PUMA 560, once the cell this
    # test used, takes half a second since its model is read without float noise)
    spec = {"kind": "cell", "robot": "chain:12", "method": "lagrange", "backend": "sympy", "repetition": 0}
    result = execute(spec, timeout=3.0, memory_mb=8000, check_timeout=600)
    assert result["status"] == "timeout" and "3 s on the formation" in result["error"]
    assert result["check_status"] == "skipped"
    # the limit is on the formation alone: start-up comes before it and is not counted
    assert 0 < result["startup_s"] and 3.0 <= result["wall_s"] - result["startup_s"] < 5.0


def test_a_check_over_its_own_limit_keeps_the_formation_and_its_counts_and_does_not_stop_a_bench_group(tmp_path):
    # chain:16 on casadi forms in ~0.4 s and its check takes ~1 s, of which the count of τ is the first
    # 0.05 s: a 0.4 s check limit cuts the check only, after that count.  (A scale series stops there instead:
    # tests/test_faults.py::test_a_scale_group_stops_after_a_check_that_ran_past_its_limit.)
    plan = Plan("bench", [[Cell("chain:15", "newton_euler", "casadi"), Cell("chain:16", "newton_euler", "casadi")]],
                timeout=120, memory_mb=8000, check_timeout=0.4)
    rows = _run_plan(plan, tmp_path)
    assert [r["status"] for r in rows] == ["ok", "ok"]                 # no formation timeout, nothing skipped
    assert [r["check_status"] for r in rows] == ["timeout", "timeout"]
    for r in rows:
        assert r["equivalent"] is None and "the formation had finished" in r["check"]
        assert r["canonical_s"] > 0 and r["equations_s"] > 0 and r["check_s"] >= 0.4
        assert r["ops_equations_after_cse"] > 0                        # what was counted before the limit is kept
    summary = scale_summary(load(tmp_path))
    (row,) = summary.to_dict(orient="records")
    assert row["n_max"] == 16 and row["stopped"] == "" and row["check"] == "check timeout at N = 15, 16"


def test_the_summary_says_which_limit_ran_out():
    base = {"method": "newton_euler", "backend": "symengine", "repetition": 0, "target": "canonical",
            "equations_s": 0.01, "canonical_s": 0.1, "ops_after_cse": 100.0, "equivalent": True, "error": "",
            "max_rel_error": 0.0, "peak_rss_mb": 100.0, "ops_before_cse": 1e3, "ops_equations_after_cse": 50.0}
    rows = [{**base, "robot": f"chain:{n}", "dof": n, "finished": f"2026-01-01T00:00:{n:02d}",
             "status": "ok", "check_status": "ok", "check_s": 0.5} for n in range(1, 7)]
    rows[5].update(check_status="timeout", equivalent=None)
    rows.append({**base, "robot": "chain:7", "dof": 7, "finished": "2026-01-01T00:00:07", "status": "timeout",
                 "check_status": "skipped", "canonical_s": None, "equivalent": None})
    (row,) = scale_summary(pd.DataFrame(rows)).to_dict(orient="records")
    assert row["n_max"] == 6 and row["stopped"] == "formation timeout at N = 7"
    assert row["check"] == "check timeout at N = 6"


@pytest.mark.slow      # a scale of τ over three methods and sizes (~14 s): make test-slow
def test_scale_target_tau_forms_the_inverse_dynamics_alone_and_checks_it_against_pinocchio(tmp_path):
    result = eombench("scale", "--target", "tau", "--n", "1..3", "--methods", "newton_euler,general_laws",
                      "--backends", "casadi", "--out", str(tmp_path), "--json")
    assert result.returncode == 0, result.stderr
    frame = load(tmp_path)
    assert (frame.target == "tau").all() and (frame.terms == "τ").all() and frame.canonical_s.isna().all()
    assert (frame.check_status == "ok").all() and frame.equivalent.all() and (frame.vs_pinocchio < 1e-9).all()
    assert (frame.vs_mujoco < 1e-6).all()
    # multiplications, additions, divisions and calls add up to the count after CSE
    parts = sum(frame[f"ops_equations_{k}_after_cse"] for k in ("adds", "muls", "divs", "calls"))
    assert (parts == frame.ops_equations_after_cse).all() and (frame.ops_equations_muls_after_cse > 0).all()
    assert (tmp_path / "references" / "chain_3.tau.json").exists()
    # the canonical study of the same sizes is another cell: it runs, beside the τ rows
    again = eombench("scale", "--n", "3", "--methods", "newton_euler", "--backends", "casadi", "--out", str(tmp_path),
                     "--json")
    assert again.returncode == 0, again.stderr
    frame = load(tmp_path)
    assert len(frame) == 7 and sorted(frame.target.unique()) == ["canonical", "tau"]


def test_the_tau_check_names_the_joint_and_state_where_the_inverse_dynamics_differ():
    tau = np.random.default_rng(1).normal(size=(3, 4))
    reference = {"status": "ok", "values": {"tau": tau.tolist()}, "reference": "pinocchio",
                 "engines": {"pinocchio": {"tau": tau.tolist()}}}
    good = {"status": "ok", "check_status": "done", "reduced": True, "values": {"tau": tau.tolist()}}
    verdict = judge(good, reference, 1e-8)
    assert verdict["equivalent"] is True and verdict["check_status"] == "ok" and verdict["vs_pinocchio"] == 0
    wrong = tau.copy()
    wrong[2, 1] += 1e-3
    verdict = judge({**good, "values": {"tau": wrong.tolist()}}, reference, 1e-8)
    assert verdict["equivalent"] is False and verdict["check_status"] == "failed"
    assert "τ_2 at state 2" in verdict["check"] and "pinocchio" in verdict["check"]


def test_a_cell_that_raises_is_an_error_with_its_message_and_the_run_goes_on(tmp_path):
    plan = Plan("bench", [[Cell("planar_2r", "sympy_kane", "casadi", 0, "mhg")],
                          [Cell("planar_2r", "newton_euler", "casadi")]], timeout=120, memory_mb=8000)
    rows = {r["method"]: r for r in _run_plan(plan, tmp_path)}
    assert rows["sympy_kane"]["status"] == "error"
    assert "ValueError" in rows["sympy_kane"]["error"] and "sympy only" in rows["sympy_kane"]["error"]
    assert rows["newton_euler"]["status"] == "ok" and rows["newton_euler"]["equivalent"] is True


def test_a_cell_over_its_memory_limit_is_memory_and_the_rest_of_its_group_is_skipped(tmp_path):
    plan = Plan("scale", [[Cell("chain:2", "newton_euler", "sympy"), Cell("chain:3", "newton_euler", "sympy")]],
                timeout=120, memory_mb=30)       # below what Python with sympy needs to start
    rows = _run_plan(plan, tmp_path)
    assert [r["status"] for r in rows] == ["memory", "skipped"]
    assert "memory limit of 30 MB" in rows[0]["error"] and "chain:2" in rows[1]["error"]
    assert [r["dof"] for r in rows] == [2, 3]


def test_fit_exponent_recovers_a_power_law():
    n = np.arange(1, 31)
    assert fit_exponent(n, 0.01 * n ** 2.5) == pytest.approx(2.5)
    assert np.isnan(fit_exponent([1, 2], [1.0, 2.0]))


def test_the_growth_interval_covers_the_true_exponent_and_narrows_with_more_points():
    rng = np.random.default_rng(3)
    n = np.arange(1, 101)
    noisy = 2e-3 * n ** 1.3 * np.exp(rng.normal(0, 0.1, n.size))
    wide, narrow = fit_growth(n[:12], noisy[:12]), fit_growth(n, noisy)
    assert wide.low < 1.3 < wide.high and narrow.low < 1.3 < narrow.high
    assert narrow.high - narrow.low < wide.high - wide.low
    assert str(narrow).startswith(f"{narrow.exponent:.2f} [")


# ---------------------------------------------------------------------------
# A killed run loses no finished cell; the rerun runs only the missing ones
# ---------------------------------------------------------------------------


@pytest.mark.slow      # a run killed and resumed (~19 s): make test-slow
def test_a_run_killed_with_sigkill_keeps_every_finished_cell_and_the_rerun_runs_only_the_missing(tmp_path):
    out = tmp_path / "store"
    args = ["bench", "--robots", "planar_2r", "--methods", "newton_euler,dalembert", "--backends",
            "sympy,symengine,casadi", "--target", "canonical", "--repeat", "2", "--jobs", "1", "--out", str(out),
            "--quiet"]
    total = 2 * 3 * 2
    proc = subprocess.Popen([CONSOLE_SCRIPT, *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    store = out / "results.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and (not store.exists() or len(store.read_text().splitlines()) < 3):
        time.sleep(0.05)
    cells = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    kept = store.read_text()
    # SIGKILL can land inside the write of a row: that torn last line is skipped, said, and set aside
    kept = kept[:kept.rfind("\n") + 1]
    finished, problems = read_records(store)
    assert 3 <= len(finished) < total and len(problems) <= 1
    gone, alive = psutil.wait_procs(cells, timeout=5)
    assert not alive, "a cell process outlived its killed parent"

    rerun = eombench(*args)
    assert rerun.returncode == 0, rerun.stderr
    text = store.read_text()
    assert text.startswith(kept)                              # the finished rows, byte for byte
    rows = [json.loads(line) for line in text.splitlines()]
    keys = [(r["robot"], r["method"], r["backend"], r["repetition"]) for r in rows]
    assert len(keys) == len(set(keys)) == total               # every cell exactly once
    new = [r for r in rows if r["run_id"] != finished[0]["run_id"]]
    assert len(new) == total - len(finished)                  # only the missing ones ran
    assert all(r["status"] == "ok" and r["equivalent"] for r in rows)


# ---------------------------------------------------------------------------
# scale, dask
# ---------------------------------------------------------------------------


@pytest.mark.slow
def test_scale_records_sizes_and_fits_exponents(tmp_path):
    result = eombench("scale", "--n", "3..6", "--methods", "newton_euler", "--backends", "casadi",
                      "--out", str(tmp_path), "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    frame = load(tmp_path)
    assert sorted(frame.dof) == [3, 4, 5, 6] and set(frame.robot) == {"chain:3", "chain:4", "chain:5", "chain:6"}
    (row,) = report["summary"]
    assert row["n_max"] == 6 and row["equivalent"] is True and 0 < row["size_exponent"] < 5


def test_dask_runs_the_same_cells_on_a_local_cluster(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                      dashboard_address=None) as cluster:
        result = CliRunner().invoke(app, ["bench", "--robots", "planar_2r", "--methods", "newton_euler",
                                          "--backends", "casadi,symengine", "--target", "canonical", "--repeat", "1",
                                          "--out", str(tmp_path),
                                          "--dask", cluster.scheduler_address, "--json"])
    assert result.exit_code == 0, result.output
    frame = load(tmp_path)
    assert sorted(frame.backend) == ["casadi", "symengine"] and (frame.status == "ok").all()


# ---------------------------------------------------------------------------
# Bad input: one line, exit 2, nothing lost
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("args, message", [
    (["bench", "--methods", "newton_euler,hamilton"], "--methods: unknown name 'hamilton'; known: "),
    (["bench", "--backends", "maple"], "--backends: unknown name 'maple'; known: sympy, symengine, casadi"),
    (["bench", "--robots", "planar_2r,nao"], "unknown robot 'nao'"),
    (["bench", "--repeat", "0"], "--repeat must be at least 1"),
    (["bench", "--timeout", "-1"], "--timeout must be a positive number"),
    (["scale", "--n", "1..x"], "--n '1..x' does not parse"),
    (["scale", "--n", "5..2"], "1 <= A <= B"),
    (["scale", "--family", "humanoid"], "--family 'humanoid' is not known"),
    (["bench", "--dask", "tcp://127.0.0.1:1"], "cannot reach the dask scheduler"),
])
def test_bad_input_is_one_line_and_exit_2(args, message, tmp_path):
    result = eombench(*args, "--out", str(tmp_path / "out"), timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and message in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out" / "results.jsonl").exists()


@pytest.mark.parametrize("where", ["a_file", "under_a_file"])
def test_an_unwritable_out_is_one_line_and_exit_2(where, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out = blocker if where == "a_file" else blocker / "sub"
    result = eombench("bench", "--robots", "planar_2r", "--out", str(out), timeout=120)
    assert result.returncode == 2 and result.stderr.startswith("eombench: error: --out ")
    assert result.stderr.count("\n") == 1 and blocker.read_text() == "not a folder"


def test_two_runs_on_one_store_the_second_is_refused(tmp_path):
    with Store(tmp_path):
        result = eombench("bench", "--robots", "planar_2r", "--out", str(tmp_path), timeout=120)
    assert result.returncode == 2 and "another eombench run is writing" in result.stderr


def test_parse_sizes():
    assert parse_sizes("1..5") == [1, 2, 3, 4, 5]
    assert parse_sizes("2..10:4,3") == [2, 3, 6, 10]
    assert parse_sizes(" 7 ") == [7]


def test_scale_refuses_sizes_out_of_range_before_any_work(tmp_path):
    out = tmp_path / "out"
    result = eombench("scale", "--n", "1000..1001", "--methods", "newton_euler", "--backends", "casadi",
                      "--out", str(out), timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "N = 1001 is out of range" in result.stderr and "1 <= N <= 1000" in result.stderr
    assert not out.exists()
