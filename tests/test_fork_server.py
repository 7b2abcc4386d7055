"""The fork server (opt-in, ``EOMBENCH_FORK_SERVER=1``): every cell is still a process of its own, forked from a
server that has imported what every cell imports and has formed nothing — so no cache of a symbolic engine is warm
in a cell — and it is replaced when it dies, when the environment changes or when eombench's sources do; by
default every cell is its own interpreter."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal

import psutil
import pytest
from plugins import install_entry_points

from eombench.benchmarks.results.store import Store
from eombench.benchmarks.runner import supervisor
from eombench.benchmarks.runner.bench import Cell, Plan, Runner

# The fork server is opt-in (it biases formation times, docs/benchmark.md); its tests start servers and cells
# (~21 s in all): make test-slow.
pytestmark = pytest.mark.slow


@pytest.fixture
def reports(tmp_path, monkeypatch):
    install_entry_points(tmp_path / "site", monkeypatch, reports_its_process="plugins.faulty_methods:ReportsItsProcess")
    folder = tmp_path / "reports"
    folder.mkdir()
    monkeypatch.setenv("EOMBENCH_TEST_REPORTS", str(folder))
    monkeypatch.setenv(supervisor.FORK_SERVER_VARIABLE, "1")
    return folder


def _run(tmp_path, cells, name="store") -> tuple[list[dict], list[dict]]:
    """The rows of ``cells`` (one group) and what each cell's process reported, in the order they ran."""
    plan = Plan("bench", [cells], timeout=120, memory_mb=8000)
    with Store(tmp_path / name) as store, cf.ThreadPoolExecutor(1) as pool:
        rows = Runner(plan, store, pool, 1).run()
    folder = tmp_path / "reports"
    found = [json.loads(p.read_text()) for p in folder.iterdir()]
    for p in folder.iterdir():
        p.unlink()
    return rows, sorted(found, key=lambda r: r["pid"])


def _cells(n: int, robot: str = "planar_2r") -> list[Cell]:
    return [Cell(robot, "reports_its_process", "sympy", r, "tau") for r in range(n)]


def test_cells_are_forked_fresh_from_one_server_that_formed_nothing(reports, tmp_path):
    rows, seen = _run(tmp_path, _cells(3))
    assert [r["status"] for r in rows] == ["ok"] * 3 and all(r["equivalent"] for r in rows)
    assert len({r["pid"] for r in seen}) == 3                                  # a process per cell
    assert len({r["ppid"] for r in seen}) == 1 and os.getpid() not in {r["ppid"] for r in seen}
    assert all("eombench.benchmarks.runner.cell --fork-server" in r["parent"] for r in seen)
    # each cell begins with SymPy's caches empty, as in an interpreter that formed nothing: the cells before it
    # filled them in their own processes only
    assert [r["sympy_cache"] for r in seen] == [0, 0, 0] and all(r["sympy_cache_after"] > 0 for r in seen)


def test_by_default_each_cell_is_its_own_interpreter(reports, tmp_path, monkeypatch):
    monkeypatch.delenv(supervisor.FORK_SERVER_VARIABLE)
    rows, seen = _run(tmp_path, _cells(2))
    assert [r["status"] for r in rows] == ["ok"] * 2
    assert {r["ppid"] for r in seen} == {os.getpid()}                           # started by this process
    assert all("--fork-server" not in r["parent"] for r in seen)


def test_a_server_that_died_is_replaced_and_the_cells_run(reports, tmp_path):
    _, before = _run(tmp_path, _cells(1))
    server = psutil.Process(before[0]["ppid"])
    server.send_signal(signal.SIGKILL)
    server.wait(10)
    rows, after = _run(tmp_path, _cells(2), "after")
    assert [r["status"] for r in rows] == ["ok"] * 2
    assert {r["ppid"] for r in after} != {before[0]["ppid"]} and len({r["ppid"] for r in after}) == 1


def test_a_new_environment_or_newer_sources_get_a_new_server(reports, tmp_path, monkeypatch):
    _, first = _run(tmp_path, _cells(1))
    monkeypatch.setenv("EOMBENCH_TEST_SOMETHING_ELSE", "1")
    _, second = _run(tmp_path, _cells(1), "second")
    stamp = supervisor._sources_stamp()
    monkeypatch.setattr(supervisor, "_sources_stamp", lambda: (stamp[0] + 1,))     # a source edited since
    _, third = _run(tmp_path, _cells(1), "third")
    assert len({first[0]["ppid"], second[0]["ppid"], third[0]["ppid"]}) == 3
