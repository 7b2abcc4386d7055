"""Generated code of a floating robot against Pinocchio's free flyer: values through the velocity map, each
side timed on its own coordinates (:mod:`eombench.benchmarks.codegen.pinocchio_cpp`).

The robot: a two-joint arm on a free trunk, written here as URDF (a ``floating`` joint from ``world``), with
offsets, products of inertia and two axes, so that no term of the free joint vanishes by symmetry.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import pinocchio as pin
import pytest

from eombench.benchmarks.codegen import FUNCTIONS, build, generate, pinocchio_cpp, timing
from eombench.benchmarks.codegen.pinocchio_cpp import FLOATING_NOTE, engine_states, time_cpp, time_python
from eombench.benchmarks.engines.pinocchio_engine import PinocchioEngine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.states import random_states
from eombench.benchmarks.results.analysis import load_frame
from eombench.methods.registry import get_method
from eombench.robots.floating import BODY, quaternion_wxyz, trunk_pose, velocity_map
from eombench.robots.urdf import load_urdf

URDF = """<robot name="free_arm">
  <link name="world"/>
  <joint name="root" type="floating"><parent link="world"/><child link="trunk"/></joint>
  <link name="trunk"><inertial><origin xyz="0.1 -0.05 0.02" rpy="0.1 0.2 0.3"/><mass value="3"/>
    <inertia ixx="0.12" ixy="0.01" ixz="-0.02" iyy="0.2" iyz="0.015" izz="0.25"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="trunk"/><child link="upper"/>
    <origin xyz="0.2 0.1 0.05" rpy="0.3 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <link name="upper"><inertial><origin xyz="0.02 0.01 -0.25"/><mass value="1.2"/>
    <inertia ixx="0.02" ixy="0.002" ixz="0" iyy="0.025" iyz="-0.001" izz="0.008"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0 0.03 -0.5"/><axis xyz="1 0 0.5"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <link name="fore"><inertial><origin xyz="0 -0.02 -0.2"/><mass value="0.7"/>
    <inertia ixx="0.01" ixy="0" ixz="0.001" iyy="0.012" iyz="0" izz="0.004"/></inertial></link>
</robot>
"""

TOLERANCE = 1e-9
"""Generated code against Pinocchio's mapped values (the brief's bound; both agree to ~1e-15)."""


@pytest.fixture(scope="module")
def robot():
    robot = load_urdf(URDF)
    assert robot.floating and robot.dof == 8
    return robot


@pytest.fixture(scope="module")
def terms(robot):
    from eombench.benchmarks.codegen import evaluation_terms

    return evaluation_terms(get_method("newton_euler").form(robot, "casadi"))


@pytest.fixture(scope="module")
def library(robot, terms, tmp_path_factory):
    folder = tmp_path_factory.mktemp("free_arm")
    generated = generate(terms, "c")
    build.write(generated, folder)
    path = folder / f"lib{generated.prefix}.so"
    build.compile_shared(folder / f"{generated.prefix}.c", path, ["-O2"])
    return build.Library(path, generated.prefix)


def stacked(robot, S: int, seed: int):
    return [np.array(column) for column in zip(*random_states(robot, S, seed))]


def own_pinocchio_values(robot, q, qd, qdd) -> dict:
    """Pinocchio's four functions at one state of the robot's Euler coordinates, from a model of this file's URDF
    built here (not the engine's export) and mapped here: ``q_e`` from the trunk's pose, ``v = S q̇``,
    ``a = S q̈ + Ṡ q̇``, outputs brought back with ``S`` (the joints keep the robot's order in this model)."""
    model = pin.buildModelFromXML(URDF)                       # the floating joint: Pinocchio's free flyer
    assert (model.nq, model.nv) == (robot.dof + 1, robot.dof)
    assert [model.joints[model.getJointId(name)].idx_v for name in ("root", "shoulder", "elbow")] == [0, 6, 7]
    model.gravity = pin.Motion(np.asarray(robot.gravity, dtype=float), np.zeros(3))
    data = model.createData()
    position, rotation = trunk_pose(q)
    w, x, y, z = quaternion_wxyz(rotation)
    q_e = np.concatenate([position, [x, y, z, w], q[6:]])
    S6, dS6 = velocity_map(q, qd, linear=BODY, angular=BODY)
    T, dT = np.eye(robot.dof), np.zeros((robot.dof, robot.dof))
    T[:6, :6], dT[:6, :6] = S6, dS6
    v, a = T @ qd, T @ qdd + dT @ qd
    tau = pin.rnea(model, data, q_e, v, a).copy()
    M = pin.crba(model, data, q_e).copy()
    M = np.triu(M) + np.triu(M, 1).T
    C = pin.computeCoriolisMatrix(model, data, q_e, v).copy()
    g = pin.computeGeneralizedGravity(model, data, q_e).copy()
    return {"inverse_dynamics": T.T @ tau, "mass_matrix": T.T @ M @ T, "coriolis": T.T @ (C @ T + M @ dT),
            "gravity": T.T @ g}


def test_generated_code_equals_pinocchio_free_flyer_through_the_velocity_map(robot, library, terms, tmp_path):
    """Against a Pinocchio model built and mapped in this test, and against the engine's own mapping (the check of
    ``evaluate``), C and NumPy."""
    q, qd, qdd = stacked(robot, 12, seed=3)
    for k in range(len(q)):
        expected = own_pinocchio_values(robot, q[k], qd[k], qdd[k])
        for name in FUNCTIONS:
            inputs = {"inverse_dynamics": (q[k], qd[k], qdd[k]), "coriolis": (q[k], qd[k])}.get(name, (q[k],))
            got = library(name, *inputs)
            assert relative_difference(got, expected[name]) <= TOLERANCE, (name, k)
    assert build.check(robot, library, tol=TOLERANCE).passed
    python = generate(terms, "python")
    build.write(python, tmp_path)
    result = build.check(robot, build.python_evaluator(build.load_python(tmp_path / f"{python.prefix}.py")),
                         tol=TOLERANCE)
    assert result.passed, result.failures()


def test_a_wrong_free_joint_convention_would_be_caught(robot, library):
    """The same comparison with the trunk's velocity taken in the world's axes (another engine's convention)
    differs: the check could fail."""
    q, qd, qdd = (x[0] for x in stacked(robot, 1, seed=5))
    S6, dS6 = velocity_map(q, qd, linear="world", angular="world")
    T = np.eye(robot.dof)
    T[:6, :6] = S6
    engine = PinocchioEngine(robot)
    q_e, _, _, _ = engine.floating_state(q, qd)
    M = engine._mass_matrix(q_e)
    assert relative_difference(library("mass_matrix", q), T.T @ M @ T) > 1e-3


def test_the_mapped_coriolis_matrix_is_the_christoffel_matrix_of_the_euler_coordinates(robot, library):
    """``Tᵀ (C_e T + M_e Ṫ)`` is not only a matrix with the same ``C q̇``: it equals
    ``C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k`` of central differences of ``M``, so the check
    compares ``C`` entry by entry."""
    engine = PinocchioEngine(robot)
    n, h = robot.dof, 1e-5
    for q, qd, _ in random_states(robot, 3, 7):
        qd = 3 * np.asarray(qd)
        dM = np.array([(engine.mass_matrix(q + h * e) - engine.mass_matrix(q - h * e)) / (2 * h) for e in np.eye(n)])
        christoffel = 0.5 * (np.einsum("kij,k->ij", dM, qd) + np.einsum("jik,k->ij", dM, qd)
                             - np.einsum("ijk,k->ij", dM, qd))
        mapped = engine.coriolis_matrix(q, qd)
        assert relative_difference(mapped, christoffel) < 1e-8
        assert relative_difference(library("coriolis", q, qd), christoffel) < 1e-8
        skew = mapped - christoffel.T                     # not trivially so: C is far from symmetric here
        assert np.max(np.abs(skew)) > 1e-3 * np.max(np.abs(mapped))


def test_pinocchio_states_are_its_own_coordinates(robot):
    """``nq = n + 1`` with a unit quaternion of the trunk's rotation, ``v = T q̇``, ``a = T q̈ + Ṫ q̇``."""
    engine = PinocchioEngine(robot)
    q, qd, qdd = stacked(robot, 5, seed=1)
    states = engine_states(engine, q, qd, qdd)
    n = robot.dof
    assert states.q.shape == (5, n + 1) and states.v.shape == states.a.shape == (5, n)
    assert states.T.shape == states.dT.shape == (min(5, pinocchio_cpp.OUTPUT_STATES), n, n)
    start = engine._free_q
    for k in range(5):
        quaternion = states.q[k, start + 3:start + 7]
        assert abs(np.linalg.norm(quaternion) - 1) < 1e-14
        x, y, z, w = quaternion
        np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), trunk_pose(q[k])[1], atol=1e-14)
        np.testing.assert_allclose(states.q[k, start:start + 3], q[k, :3], atol=0)
        _, v, T, dT = engine.floating_state(q[k], qd[k])
        np.testing.assert_allclose(states.v[k], T @ qd[k], atol=1e-15)
        np.testing.assert_allclose(states.a[k], T @ qdd[k] + dT @ qd[k], atol=1e-14)
        assert np.max(np.abs(dT)) > 0                     # the acceleration does carry Ṫ q̇


def test_python_timing_runs_on_the_free_flyer_and_its_outputs_map_back(robot):
    q, qd, qdd = stacked(robot, 6, seed=2)
    result = time_python(robot, q, qd, qdd, budget_s=0.002)
    assert (result["nq"], result["nv"]) == (robot.dof + 1, robot.dof)
    for k in range(result["outputs"]["gravity"].shape[0]):
        expected = own_pinocchio_values(robot, q[k], qd[k], qdd[k])
        for name in FUNCTIONS:
            assert relative_difference(result["outputs"][name][k], expected[name]) <= 1e-12, (name, k)
    assert all(measured["batch_us"] > 0 for measured in result["functions"].values())


@pytest.fixture(scope="module")
def program():
    path, _ = pinocchio_cpp.build()               # cached; built by the first test of the C++ program (minutes)
    return path


def test_cpp_timing_runs_on_the_free_flyer_and_passes_its_check(robot, program):
    q, qd, qdd = stacked(robot, 7, seed=4)
    result = time_cpp(robot, q, qd, qdd, budget_s=0.002)
    assert (result["nq"], result["nv"]) == (robot.dof + 1, robot.dof)
    assert max(result["check"].values()) <= pinocchio_cpp.CHECK_TOLERANCE
    expected = own_pinocchio_values(robot, q[0], qd[0], qdd[0])
    for name in FUNCTIONS:
        assert relative_difference(result["outputs"][name][0], expected[name]) <= 1e-12, name


def test_the_cpp_program_refuses_states_of_the_wrong_size(robot, program):
    """States of ``n`` positions for a model of ``nq = n + 1``: one line, no timing of misread states."""
    engine = PinocchioEngine(robot)
    q, qd, qdd = stacked(robot, 2, seed=0)
    with tempfile.TemporaryDirectory() as folder:
        model, states = os.path.join(folder, "model.bin"), os.path.join(folder, "states.bin")
        engine.model.saveToBinary(model)
        timing.write_states(states, q, qd, qdd)
        done = subprocess.run([program, model, states, "0.001", "1"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert "bytes" in done.stderr and f"nq = {robot.dof + 1}" in done.stderr


def test_evaluate_runs_on_a_floating_robot_and_its_rows_say_how_they_compare(tmp_path, program):
    path = tmp_path / "free_arm.urdf"
    path.write_text(URDF)
    out = tmp_path / "evaluation"
    done = subprocess.run([sys.executable, "-m", "eombench.benchmarks.cli", "evaluate", "--robots", str(path),
                           "--methods", "newton_euler", "--backends", "casadi", "--states", "40", "--budget", "0.002",
                           "--out", str(out), "--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["failures"] == []
    frame = load_frame(out)
    assert set(frame["status"]) == {"ok"} and frame["floating"].eq(True).all()
    assert (frame["comparison"] == FLOATING_NOTE).all()
    mine = frame[frame["method"] == "newton_euler"]
    assert len(mine) == 3 * len(FUNCTIONS) and (mine["check_max_rel"] <= 1e-12).all()
    assert mine["ratio"].notna().all()
    pin_rows = frame[frame["method"] == "pinocchio"]
    assert set(pin_rows["backend"]) == {"c++", "python"}
    assert (pin_rows["nq"] == 9).all() and (pin_rows["nv"] == 8).all()
