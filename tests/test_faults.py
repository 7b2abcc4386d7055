"""Faults a long benchmark meets: a memory spike between two polls, a cell killed from outside, a dask
worker killed mid-cell.  The misbehaving methods (``plugins/faulty_methods.py``) run in the cells' own
processes, registered as an installed package would be."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import resource
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import psutil
import pytest
from plugins import install_entry_points
from test_bench import eombench

from eombench.benchmarks.codegen import build
from eombench.benchmarks.results.analysis import scale_summary
from eombench.benchmarks.results.load import load_results
from eombench.benchmarks.results.schema import CHECK_STOPPED, PREDICTED
from eombench.benchmarks.results.store import Store, read_records
from eombench.benchmarks.runner import bench as bench_runner
from eombench.benchmarks.runner.bench import Cell, Plan, Runner, predicted_formation, scale_plan

FAULTY = dict(memory_spike="plugins.faulty_methods:MemorySpike", hangs="plugins.faulty_methods:Hangs",
              kills_its_worker="plugins.faulty_methods:KillsItsWorker",
              starts_a_hog="plugins.faulty_methods:StartsAHog")


@pytest.fixture
def faulty(tmp_path, monkeypatch):
    install_entry_points(tmp_path / "site", monkeypatch, **FAULTY)


def _run(plan: Plan, folder, jobs: int = 1) -> dict[str, dict]:
    with Store(folder) as store, cf.ThreadPoolExecutor(jobs) as pool:
        rows = Runner(plan, store, pool, jobs).run()
    return {r["method"]: r for r in rows}


def test_the_hard_limit_refuses_what_goes_past_it_and_only_that():
    code = ("import sys; sys.path[:0] = " + repr(sys.path) + "\n"
            "from eombench.benchmarks.runner.child import arm_memory_limit\n"
            "limit = arm_memory_limit(200)\n"
            "small = bytearray(150 * 2**20)\n"              # within the limit: granted
            "try:\n    bytearray(300 * 2**20)\nexcept MemoryError:\n    print('refused', limit)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("refused ")
    assert resource.getrlimit(resource.RLIMIT_DATA)[0] == resource.RLIM_INFINITY     # only the child was limited


def test_a_memory_spike_between_two_polls_is_refused_and_recorded_as_memory_and_the_run_goes_on(faulty, tmp_path):
    # 6 GiB asked for at once: refused by the cell's hard limit, it never becomes resident (granted, the poll
    # would only stop it once its zero-fill had passed the limit, and by however much it filled in 50 ms)
    plan = Plan("bench", [[Cell("planar_2r", "memory_spike", "casadi"), Cell("planar_2r", "memory_spike", "casadi", 1)],
                          [Cell("planar_2r", "newton_euler", "casadi")]], timeout=120, memory_mb=1000)
    start = time.perf_counter()
    with Store(tmp_path) as store, cf.ThreadPoolExecutor(1) as pool:
        spike, skipped, ok = Runner(plan, store, pool, 1).run()
    assert spike["status"] == "memory" and spike["check_status"] == "skipped"
    assert "the hard memory limit" in spike["error"] and "--memory 1000 MB" in spike["error"]
    assert "MemoryError" in spike["error"] and spike["peak_rss_mb"] < 1000
    assert skipped["status"] == "skipped" and skipped["repetition"] == 1      # a killed cell stops its group
    assert ok["status"] == "ok" and ok["equivalent"] is True                  # the run went on
    assert time.perf_counter() - start < 120
    stored, problems = read_records(tmp_path / "results.jsonl")
    assert [r["status"] for r in stored] == ["memory", "skipped", "ok"] and not problems


def test_a_cell_killed_from_outside_is_a_row_that_names_the_signal_and_the_run_goes_on(faulty, tmp_path,
                                                                                         monkeypatch):
    pidfile = tmp_path / "hanging-cell.pid"
    monkeypatch.setenv("EOMBENCH_TEST_PIDFILE", str(pidfile))
    plan = Plan("bench", [[Cell("planar_2r", "hangs", "casadi")], [Cell("planar_2r", "newton_euler", "casadi")]],
                timeout=300, memory_mb=8000)
    killed = []

    def kill_the_hanging_cell():                 # the cell only (its process writes its pid), not the run
        deadline = time.time() + 300
        while time.time() < deadline and not pidfile.exists():
            time.sleep(0.05)
        pid = int(pidfile.read_text())
        assert "eombench.benchmarks.runner.cell" in " ".join(psutil.Process(pid).cmdline())
        psutil.Process(pid).send_signal(signal.SIGKILL)
        killed.append(pid)

    killer = threading.Thread(target=kill_the_hanging_cell)
    killer.start()
    start = time.perf_counter()
    rows = _run(plan, tmp_path)
    killer.join()
    assert killed and time.perf_counter() - start < 250          # not the 300 s of the sleep or of the limit
    hung, ok = rows["hangs"], rows["newton_euler"]
    assert hung["status"] == "error" and hung["signal"] == "SIGKILL"
    assert "killed by SIGKILL from outside eombench" in hung["error"] and "during the formation" in hung["error"]
    assert ok["status"] == "ok" and ok["equivalent"] is True
    stored, problems = read_records(tmp_path / "results.jsonl")
    assert [r["method"] for r in stored] == ["hangs", "newton_euler"] and not problems


def _gone(pid: int, within_s: float = 5.0) -> bool:
    """Whether process ``pid`` has ended (or is a zombie nobody reaped) within ``within_s``."""
    deadline = time.time() + within_s
    while time.time() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow      # a compiler held past two limits (~14 s): make test-slow
@pytest.mark.parametrize("limit", ["memory", "timeout"])
def test_a_cell_killed_by_a_limit_takes_the_compiler_it_started_with_it(faulty, tmp_path, monkeypatch, limit):
    """The child holds 450 MB in a process group of its own, as GCC does on a big file: its memory is the cell's
    (a 500 MB limit kills the cell, whose own resident size is below it, and so is the child's: the cell's hard
    limit, which the child inherits, does not refuse it), and it dies with the cell, whichever limit killed it
    (before, it went on, a core and gigabytes taken from the next cell)."""
    pidfile = tmp_path / "hog.pid"
    monkeypatch.setenv("EOMBENCH_TEST_PIDFILE", str(pidfile))
    monkeypatch.setenv("EOMBENCH_TEST_HOG_MB", "450")
    memory_mb, timeout = (500, 120) if limit == "memory" else (8000, 5)
    plan = Plan("bench", [[Cell("planar_2r", "starts_a_hog", "casadi")], [Cell("planar_2r", "newton_euler", "casadi")]],
                timeout=timeout, memory_mb=memory_mb)
    start = time.perf_counter()
    rows = _run(plan, tmp_path)
    assert time.perf_counter() - start < 100                      # not the hog's 300 s of sleep
    hog, ok = rows["starts_a_hog"], rows["newton_euler"]
    assert hog["status"] == limit
    if limit == "memory":
        assert "the cell and the processes it started" in hog["error"] and hog["peak_rss_mb"] > 500
    assert _gone(int(pidfile.read_text()))
    assert ok["status"] == "ok" and ok["equivalent"] is True


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_a_run_stopped_by_a_signal_stops_its_cells_and_what_they_started(faulty, tmp_path, stop):
    """``kill`` or Ctrl-C sent to the run alone (a cell's compiler is in a process group of its own and hears
    neither): the run ends at once, by that signal, and the cell and its child end with it; the pool does not wait
    for the cell to end by itself (300 s here)."""
    pidfile = tmp_path / "hog.pid"
    environment = {**os.environ, "EOMBENCH_TEST_PIDFILE": str(pidfile), "EOMBENCH_TEST_HOG_MB": "10"}
    run = subprocess.Popen([sys.executable, "-m", "eombench.benchmarks.cli", "bench", "--robots", "planar_2r",
                            "--methods", "starts_a_hog", "--backends", "casadi", "--target", "canonical",
                            "--repeat", "1", "--out", str(tmp_path / "out"), "--quiet"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment)
    deadline = time.time() + 120
    while time.time() < deadline and not (pidfile.exists() and pidfile.read_text()):
        time.sleep(0.05)
    hog = int(pidfile.read_text())
    cells = [p.pid for p in psutil.Process(run.pid).children() if "runner.cell" in " ".join(p.cmdline())]
    start = time.perf_counter()
    run.send_signal(stop)
    run.communicate(timeout=60)
    assert time.perf_counter() - start < 30
    assert run.returncode == (-signal.SIGTERM if stop == signal.SIGTERM else 130)     # 130: as after Ctrl-C
    assert cells and all(_gone(pid) for pid in cells) and _gone(hog)


def test_a_compile_past_its_time_limit_leaves_no_process_of_the_compiler(tmp_path, monkeypatch):
    """``cc`` is a driver whose child does the work: the time limit kills the child too."""
    pidfile = tmp_path / "cc1.pid"
    fake = tmp_path / "cc"
    fake.write_text(f"#!/bin/sh\nsleep 300 &\necho $! > {pidfile}\nwait\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    start = time.perf_counter()
    with pytest.raises(build.CompileError, match="compiling the test file took longer than 1 s"):
        build.run_compiler(["x.c"], "the test file", timeout=1)
    assert time.perf_counter() - start < 30
    assert _gone(int(pidfile.read_text()))


@pytest.mark.slow      # a dask cluster started and a worker killed (~16 s): make test-slow
def test_a_dask_worker_killed_mid_cell_leaves_no_duplicate_and_no_lost_row(faulty, tmp_path, monkeypatch):
    from distributed import LocalCluster

    marker = tmp_path / "killed-worker"
    monkeypatch.setenv("EOMBENCH_TEST_MARKER", str(marker))
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tcp",
                      dashboard_address=None) as cluster:
        result = eombench("bench", "--robots", "planar_2r", "--methods", "kills_its_worker,newton_euler",
                          "--backends", "casadi", "--target", "canonical", "--repeat", "2", "--out", str(out), "--dask",
                          cluster.scheduler_address, "--json", timeout=300)
    assert result.returncode == 0, result.stderr
    assert marker.exists()                                        # a worker was killed in the middle of a cell
    rows, problems = read_records(out / "results.jsonl")
    keys = [(r["method"], r["repetition"]) for r in rows]
    assert not problems and sorted(keys) == [(m, r) for m in ("kills_its_worker", "newton_euler") for r in range(2)]
    assert all(r["status"] == "ok" and r["equivalent"] for r in rows), json.dumps(rows, default=str)[:2000]


def _stub_cells(monkeypatch, result_of) -> list[int]:
    """Cells of chain:N that report ``result_of(N)`` without a process (the runner's decisions alone are under
    test); the sizes started, in order."""
    started = []

    def execute(spec, *limits):
        if spec["kind"] == "reference":
            return {"status": "error", "error": "no reference in this test"}
        n = int(spec["robot"].split(":")[1])
        started.append(n)
        return {"status": "ok", "dof": n, **result_of(n)}

    monkeypatch.setattr(bench_runner, "execute", execute)
    return started


def test_a_scale_group_stops_after_a_check_that_ran_past_its_limit(monkeypatch, tmp_path):
    """The check of N = 6 runs past its limit (the cell process reports it so; here the runner's decision alone is
    under test): N = 7 and 8 are not run, their rows and the summary say it was the harness's check that stopped
    the series, not the formation; the checks that finished before stopped nothing."""
    started = _stub_cells(monkeypatch, lambda n: {"equations_s": 0.01 * n, "wall_s": 1.0,
                                                  "check_status": "timeout" if n == 6 else "done"})
    plan = scale_plan("chain", [4, 5, 6, 7, 8], ["newton_euler"], ["casadi"], target="tau", timeout=10,
                      check_timeout=30, memory_mb=4000)
    with Store(tmp_path) as store, cf.ThreadPoolExecutor(1) as pool:
        rows = bench_runner.Runner(plan, store, pool, 1).run()
    by_n = {r["dof"]: r for r in rows}
    assert started == [4, 5, 6]
    assert [by_n[n]["status"] for n in range(4, 9)] == ["ok"] * 3 + ["skipped"] * 2
    assert by_n[7]["error"] == (f"{CHECK_STOPPED} = 6 ran past its time limit of 30 s (the harness's limit, not the "
                                "formation's: N = 6 formed in 0.06 s)") == by_n[8]["error"]
    summary = scale_summary(load_results(tmp_path))
    assert list(summary.stopped) == ["the check's limit (the harness's) before N = 7"] and list(summary.n_max) == [6]


def test_the_prediction_is_the_power_law_through_the_sizes_from_half_the_last_on():
    exact = [(n, 0.01 * n ** 3) for n in (1, 2, 3, 4, 5, 6)]
    seconds, k, sizes = predicted_formation(exact, 8)
    assert sizes == [3, 4, 5, 6] and abs(k - 3) < 1e-12 and abs(seconds - 0.01 * 8 ** 3) < 1e-12
    # close sizes with a few per cent of timing noise: three of them alone gave N^31 once (48, 49, 50); the sizes
    # from half the last on give the growth
    rng = np.random.default_rng(1)
    noisy = [(n, 0.001 * n ** 3 * rng.uniform(0.97, 1.03)) for n in range(1, 51)]
    seconds, k, sizes = predicted_formation(noisy, 51)
    assert sizes == list(range(25, 51)) and abs(k - 3) < 0.2 and abs(seconds / (0.001 * 51 ** 3) - 1) < 0.1
    noisy = [(4, 0.64), (4, 9.0), (4, 0.64), (5, 1.0), (6, 1.44)]            # repetitions: the median of each size
    assert abs(predicted_formation(noisy, 8)[0] - 2.56) < 1e-9
    assert predicted_formation([(1, 5.0), (2, 0.1), (3, 0.2)], 9) is None     # N = 1 is not fitted: two sizes left


def test_a_scale_group_stops_before_the_size_predicted_over_its_limit(monkeypatch, tmp_path):
    """Cells whose formation takes 0.02 N² s (what their processes would report; here the runner's decision alone is
    under test) under a 1.2 s limit: N = 4..7 form (0.98 s at 7); N = 8 is predicted at 1.28 s and is skipped with
    that prediction, not run to be killed; N = 9 after it; the summary says where and why."""
    started = _stub_cells(monkeypatch, lambda n: {"equations_s": 0.02 * n ** 2, "wall_s": 0.02 * n ** 2})
    plan = scale_plan("chain", [4, 5, 6, 7, 8, 9], ["newton_euler"], ["casadi"], target="tau", timeout=1.2,
                      memory_mb=4000)
    with Store(tmp_path) as store, cf.ThreadPoolExecutor(1) as pool:
        rows = bench_runner.Runner(plan, store, pool, 1).run()
    by_n = {r["dof"]: r for r in rows}
    assert started == [4, 5, 6, 7]
    assert [by_n[n]["status"] for n in range(4, 10)] == ["ok"] * 4 + ["skipped"] * 2
    assert by_n[8]["error"] == (f"{PREDICTED} = 8 was predicted at 1.28 s, over the limit of 1.2 s (N^2.00 through "
                                "N = 4, 5, 6, 7: 0.98 s at N = 7)") == by_n[9]["error"]
    summary = scale_summary(load_results(tmp_path))
    assert list(summary.stopped) == ["formation predicted over the limit at N = 8"] and list(summary.n_max) == [7]
    # below PREDICTION_FLOOR of the limit no prediction is trusted: the same growth under a 100 s limit runs all
    started.clear()
    plan = scale_plan("chain", [4, 5, 6, 7, 8, 9], ["newton_euler"], ["casadi"], target="tau", timeout=100,
                      memory_mb=4000)
    with Store(tmp_path / "wide") as store, cf.ThreadPoolExecutor(1) as pool:
        bench_runner.Runner(plan, store, pool, 1).run()
    assert started == [4, 5, 6, 7, 8, 9]
