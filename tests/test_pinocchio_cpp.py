"""Pinocchio timed in C++ and from Python (:mod:`eombench.benchmarks.codegen.pinocchio_cpp`).

The C++ program is built once for the module (about two minutes the first time on a
machine, then cached).  Its outputs are compared with the Python engine's own values,
on a robot whose Pinocchio order is the robot's and on a tree that Pinocchio numbers
in another order.
"""

from __future__ import annotations

import math
import os
import struct
import threading

import numpy as np
import pytest
from handmade_robots import branching_tree

from eombench.benchmarks.codegen import pinocchio_cpp, timing
from eombench.benchmarks.codegen.pinocchio_cpp import FUNCTIONS, PinocchioBuildError, build, time_cpp, time_python
from eombench.benchmarks.engines.pinocchio_engine import PinocchioEngine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.states import random_states
from eombench.robots.catalogue import get_robot

ROBOTS = {"planar_2r": lambda: get_robot("planar_2r").numeric(), "branching_tree": branching_tree}


def stacked_states(robot, S: int, seed: int = 0):
    return [np.array(column) for column in zip(*random_states(robot, S, seed))]


def expected_values(engine, q, qd, qdd) -> dict:
    """The engine's values at one state, robot order; the inverse dynamics from M, h and g rather
    than from ``rnea``, so that it is not the C++ program's algorithm again."""
    return {"inverse_dynamics": engine.mass_matrix(q) @ qdd + engine.velocity_term(q, qd) + engine.gravity_term(q),
            "mass_matrix": engine.mass_matrix(q), "coriolis": engine.coriolis_matrix(q, qd),
            "gravity": engine.gravity_term(q)}


def assert_outputs_match(result, robot, q, qd, qdd):
    engine = PinocchioEngine(robot)
    assert set(result["outputs"]) == set(FUNCTIONS)
    K = result["outputs"]["gravity"].shape[0]
    assert K == min(pinocchio_cpp.OUTPUT_STATES, q.shape[0])
    for k in range(K):
        for name, expected in expected_values(engine, q[k], qd[k], qdd[k]).items():
            got = result["outputs"][name][k]
            assert got.shape == expected.shape, name
            tolerance = 1e-10 if name == "inverse_dynamics" else 1e-12
            assert relative_difference(got, expected) <= tolerance, (robot.name, name, k)


def assert_timings_sane(result, S: int):
    assert set(result["functions"]) == set(FUNCTIONS) | set(pinocchio_cpp.REGRESSOR)
    for name, measured in result["functions"].items():
        for key in ("batch_us", "batch_median_us", "single_us"):
            assert math.isfinite(measured[key]) and measured[key] > 0, (name, key, measured[key])
        assert measured["batch_us"] <= measured["batch_median_us"], name
        assert pinocchio_cpp.MIN_PASSES <= measured["repeats"] <= pinocchio_cpp.MAX_PASSES, name
        assert measured["batch_states"] == S, name
    overhead = result["loop_overhead_us"]
    assert math.isfinite(overhead) and overhead > 0


@pytest.fixture(scope="module")
def program():
    path, _ = build()
    return path


def test_build_is_cached(program):
    assert os.access(program, os.X_OK)
    assert build() == (program, None)


@pytest.mark.parametrize("robot_name", sorted(ROBOTS))
def test_cpp_outputs_equal_python_pinocchio(program, robot_name):
    robot = ROBOTS[robot_name]()
    q, qd, qdd = stacked_states(robot, 7, seed=4)
    result = time_cpp(robot, q, qd, qdd, budget_s=0.01)
    assert_outputs_match(result, robot, q, qd, qdd)
    assert all(difference <= pinocchio_cpp.CHECK_TOLERANCE for difference in result["check"].values())
    assert result["pinocchio_version"] == PinocchioEngine.version()


def test_tree_is_numbered_otherwise_by_pinocchio():
    """The tree of the test above is a case where a missing or wrong mapping of orders shows."""
    engine = PinocchioEngine(branching_tree())
    assert engine._engine_index.tolist() != list(range(engine.dof))
    q, _, _ = random_states(engine.robot, 1, seed=4)[0]
    in_pinocchio_order = engine._mass_matrix(engine._to_engine_order(q, "q"))
    assert relative_difference(in_pinocchio_order, engine.mass_matrix(q)) > 1e-3


def test_a_wrong_output_is_rejected(program, monkeypatch):
    robot = ROBOTS["planar_2r"]()
    monkeypatch.setattr(pinocchio_cpp, "CHECK_TOLERANCE", -1.0)
    with pytest.raises(RuntimeError, match="rnea \\(inverse_dynamics\\) differs from Python Pinocchio"):
        time_cpp(robot, *stacked_states(robot, 2), budget_s=0.001)


@pytest.mark.parametrize("timer", [time_cpp, time_python], ids=["cpp", "python"])
def test_timings_are_positive_and_finite(program, timer):
    robot = get_robot("chain:5").numeric()
    S = 13
    q, qd, qdd = stacked_states(robot, S, seed=1)
    result = timer(robot, q, qd, qdd, budget_s=0.02)
    assert_timings_sane(result, S)
    assert_outputs_match(result, robot, q, qd, qdd)


def test_python_outputs_follow_the_robot_order():
    robot = branching_tree()
    q, qd, qdd = stacked_states(robot, 4, seed=2)
    assert_outputs_match(time_python(robot, q, qd, qdd, budget_s=0.001), robot, q, qd, qdd)


def test_states_must_be_two_dimensional_and_sized():
    robot = ROBOTS["planar_2r"]()
    q, qd, qdd = stacked_states(robot, 3)
    with pytest.raises(ValueError, match="shape \\(S, 2\\)"):
        time_python(robot, q[:, :1], qd, qdd)
    with pytest.raises(ValueError, match="same shape"):
        timing.write_states(os.devnull, q, qd[:2], qdd)


def test_state_file_layout(tmp_path):
    q, qd, qdd = (np.arange(6.0).reshape(2, 3) + 10 * i for i in range(3))
    path = tmp_path / "states.bin"
    timing.write_states(str(path), q, qd, qdd)
    data = path.read_bytes()
    assert struct.unpack("<qq", data[:16]) == (2, 3)
    values = np.frombuffer(data[16:], dtype="<f8")
    assert values.tolist() == [*q.ravel(), *qd.ravel(), *qdd.ravel()]


def test_a_bad_compiler_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("EOMBENCH_CACHE", str(tmp_path))
    monkeypatch.setenv("CXX", "/bin/false")
    with pytest.raises(PinocchioBuildError) as error:
        build()
    message = str(error.value)
    assert "\n" not in message and "/bin/false" in message and "CXX" in message
    assert not [name for name in os.listdir(tmp_path) if not name.endswith(".lock")]


def fake_compiler(folder, body: str) -> str:
    script = folder / "fake-cxx"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(0o755)
    return str(script)


def test_the_compiler_error_line_is_reported(tmp_path, monkeypatch):
    monkeypatch.setenv("EOMBENCH_CACHE", str(tmp_path))
    monkeypatch.setenv("CXX", fake_compiler(tmp_path, "echo 'a.cpp:1: warning: w' >&2\n"
                                                      "echo 'a.cpp:2:3: error: no such header' >&2\n"
                                                      "echo '1 error generated.' >&2\nexit 1\n"))
    with pytest.raises(PinocchioBuildError, match="failed: a.cpp:2:3: error: no such header; set CXX"):
        build()


def test_two_builds_at_once_compile_once(tmp_path, monkeypatch):
    """The second build waits for the first one's lock and finds its binary."""
    log = tmp_path / "calls"
    monkeypatch.setenv("EOMBENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CXX", fake_compiler(tmp_path, f"echo call >> {log}\nsleep 1\n"
                                                      'while [ $# -gt 0 ]; do [ "$1" = -o ] && echo binary > "$2"; '
                                                      "shift; done\n"))
    results = []
    threads = [threading.Thread(target=lambda: results.append(build())) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(results) == 2 and results[0][0] == results[1][0]
    assert sorted(seconds is None for _, seconds in results) == [False, True]
    assert log.read_text().splitlines() == ["call"]
    assert sorted(os.listdir(tmp_path / "cache")) == sorted([os.path.basename(results[0][0]),
                                                             os.path.basename(results[0][0]) + ".lock"])
