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

from eombench.benchmarks import bench
from eombench.benchmarks.bench import Cell, Plan, Runner, execute, fit_exponent, judge
from eombench.benchmarks.cli import app
from eombench.benchmarks.cli_bench import parse_sizes
from eombench.benchmarks.store import Store, load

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
                      "--repeat", "2", "--out", str(out), "--quiet")
    return out, result


def test_bench_writes_a_store_pandas_reads_with_one_call(small_run):
    out, result = small_run
    assert result.returncode == 0, result.stderr + result.stdout
    frame = pd.read_json(out / "results.jsonl", lines=True)
    assert set(REQUIRED_COLUMNS) <= set(frame.columns)
    # 2 methods × 3 backends + the Kane peer on sympy, 2 repetitions each
    assert len(frame) == (2 * 3 + 1) * 2
    assert set(frame.status) == {"ok"} and frame.equivalent.all()
    assert frame[frame.method == "sympy_kane"].backend.unique().tolist() == ["sympy"]
    ours = frame[frame.method != "sympy_kane"]
    assert (ours.canonical_s >= ours.equations_s).all() and ours.ops_after_cse.gt(0).all()
    assert (ours.ops_after_cse <= ours.ops_before_cse).all()
    assert frame[frame.method == "sympy_kane"].canonical_s.isna().all()    # the peers give no Christoffel symbols
    assert "planar_2r" in result.stdout and "faster than sympy_kane" in result.stdout
    for engine in ("pinocchio", "mujoco", "pybullet"):            # every cell beside every engine
        assert frame[f"vs_{engine}"].lt(1e-9).all(), engine
    assert frame.fingerprint.map(len).eq(3 * 3 * 2).all()


def test_a_rerun_runs_nothing_and_force_adds_rows_beside_the_old(small_run, tmp_path):
    out, _ = small_run
    before = (out / "results.jsonl").read_text()
    again = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler,general_laws,sympy_kane",
                     "--repeat", "2", "--out", str(out), "--quiet")
    assert again.returncode == 0
    assert (out / "results.jsonl").read_text() == before          # nothing ran, nothing rewritten
    forced = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                      "--repeat", "1", "--out", str(out), "--quiet", "--force")
    assert forced.returncode == 0
    after = (out / "results.jsonl").read_text()
    assert after.startswith(before) and len(after.splitlines()) == len(before.splitlines()) + 1


def test_a_cell_formed_by_other_code_is_run_again(small_run, tmp_path):
    import shutil

    out, _ = small_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns(".lock"))
    rows = [json.loads(line) for line in (copy / "results.jsonl").read_text().splitlines()]
    assert len({r["source_hash"] for r in rows if r["method"] == "newton_euler"}) == 1
    stale = next(i for i, r in enumerate(rows)       # repetition 1: the one row of its cell (--force adds #0)
                 if r["method"] == "newton_euler" and r["backend"] == "casadi" and r["repetition"] == 1)
    rows[stale]["source_hash"] = "edited-code"
    (copy / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    again = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                     "--repeat", "2", "--out", str(copy), "--quiet")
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
    assert verdict["equivalent"] is False and "Γ[0,1,0] at state 1" in verdict["check"]
    not_reduced = {**good, "reduced": False, "check": "affine in q̈: E[0] ..."}
    assert judge(not_reduced, reference, 1e-8)["equivalent"] is False
    assert judge(good, None, 1e-8)["equivalent"] is None


# ---------------------------------------------------------------------------
# Limits: time, memory, errors; a killed cell stops its group
# ---------------------------------------------------------------------------


def test_a_cell_over_its_time_limit_is_killed_and_recorded_as_timeout_soon_after():
    spec = {"kind": "cell", "robot": "puma560", "method": "lagrange", "backend": "sympy", "repetition": 0}
    result = execute(spec, timeout=3.0, memory_mb=8000)
    assert result["status"] == "timeout" and "3 s" in result["error"]
    assert 3.0 <= result["wall_s"] < 5.0


def test_a_cell_that_raises_is_an_error_with_its_message_and_the_run_goes_on(tmp_path):
    plan = Plan("bench", [[Cell("planar_2r", "sympy_kane", "casadi")], [Cell("planar_2r", "newton_euler", "casadi")]],
                timeout=120, memory_mb=8000)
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


# ---------------------------------------------------------------------------
# A killed run loses no finished cell; the rerun runs only the missing ones
# ---------------------------------------------------------------------------


def test_a_run_killed_with_sigkill_keeps_every_finished_cell_and_the_rerun_runs_only_the_missing(tmp_path):
    out = tmp_path / "store"
    args = ["bench", "--robots", "planar_2r", "--methods", "newton_euler,dalembert", "--backends",
            "sympy,symengine,casadi", "--repeat", "2", "--jobs", "1", "--out", str(out), "--quiet"]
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
    finished = [json.loads(line) for line in kept.splitlines()]
    assert 3 <= len(finished) < total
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
                                          "--backends", "casadi,symengine", "--repeat", "1", "--out", str(tmp_path),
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
