"""Armature and joint friction (issue 36, part A): read from MJCF, URDF and tables, written back, formed by every
method its own way, checked exactly by the reduction (and a wrong method refuted), and compared with the engines
like with like — on files written here, and on a MuJoCo model from the wild (``pybullet_data``'s reacher).

The arm of :data:`GEARED_ARM` is an MJCF file of this test, not of the catalogue: three hinges and a slide, the
armature and damping given by ``<default>`` classes and per joint, as MuJoCo models give them."""

from __future__ import annotations

import json
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import mujoco
import numpy as np
import pybullet_data
import pytest
import sympy as sp
from plugins.wrong_methods import ArmatureLeftOut, FrictionAgainst, FrictionLeftOut, FrictionOnTheNextJoint
from test_mjcf import _mujoco_terms
from typer.testing import CliRunner

import eombench
from eombench.benchmarks.cli.app import app
from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.constrained import consistent_states, simulate
from eombench.benchmarks.harness.states import random_states
from eombench.benchmarks.peers import get_peer
from eombench.graph import dag
from eombench.methods.backends import get_backend
from eombench.methods.kinematics import joint_friction, rotor_inertias
from eombench.methods.registry import get_method, method_names
from eombench.robots.catalogue import DATA, get_robot
from eombench.robots.dh import load_dh_file
from eombench.robots.export import to_mjcf, to_urdf
from eombench.robots.mjcf import load_mjcf
from eombench.robots.model import ModelError
from eombench.robots.urdf import load_urdf

runner = CliRunner()
WIDE = {"COLUMNS": "250"}

GEARED_ARM = """<mujoco model="geared_arm">
  <compiler angle="degree" inertiafromgeom="false"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint armature="0.05" damping="0.4"/>
    <default class="wrist">
      <joint armature="0.01" damping="0.05"/>
    </default>
  </default>
  <worldbody>
    <body name="column" pos="0 0 0.3">
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0.1" mass="2.0" diaginertia="0.02 0.02 0.01"/>
      <body name="upper" pos="0 0 0.2" euler="0 10 0">
        <joint name="shoulder" type="hinge" axis="0 1 0" armature="0.12" damping="0.8"/>
        <inertial pos="0.15 0 0" quat="0.98 0.1 0.1 0.1" mass="1.5" diaginertia="0.003 0.02 0.021"/>
        <body name="slider" pos="0.3 0 0">
          <joint name="extend" type="slide" axis="1 0 0" armature="0.3"/>
          <inertial pos="0.05 0.01 0" mass="0.8" diaginertia="0.002 0.004 0.004"/>
          <body name="hand" pos="0.1 0 0">
            <joint name="wrist" class="wrist" type="hinge" axis="1 0 0" pos="0.02 0 0"/>
            <inertial pos="0.03 0 0.01" mass="0.3" fullinertia="0.0004 0.0006 0.0005 0.00002 0 0.00001"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
"""Armature ``I_a`` and damping ``f_v`` of the joints as MuJoCo compiles them: yaw (0.05, 0.4) from the default,
shoulder (0.12, 0.8) its own, extend (0.3, 0.4) its own armature and the default's damping, wrist (0.01, 0.05)
from the class."""
EXPECTED = {"yaw": (0.05, 0.4, 0), "shoulder": (0.12, 0.8, 0), "extend": (0.3, 0.4, 0), "wrist": (0.01, 0.05, 0)}
REACHER = Path(pybullet_data.getDataPath()) / "mjcf" / "reacher.xml"
"""OpenAI Gym's reacher, as ``pybullet_data`` ships it: ``<default><joint armature="1" damping="1"/>``, two arm
hinges and a target on two slides with their armature and damping set to zero."""


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("geared") / "geared_arm.xml"
    path.write_text(GEARED_ARM)
    return path


def with_dynamics(robot, *, armature=(), damping=(), friction=()):
    """``robot`` with the given per-joint values (missing entries 0)."""
    def value(values, k):
        return values[k] if k < len(values) else 0
    return replace(robot, joints=tuple(replace(j, armature=value(armature, k), damping=value(damping, k),
                                               friction=value(friction, k)) for k, j in enumerate(robot.joints)))


def assert_mujocos_terms_on_the_file(path: Path, formation, seed: int) -> None:
    """``M`` and ``h + g`` of ``formation`` against MuJoCo's ``qM`` and ``qfrc_bias − qfrc_passive``, MuJoCo reading
    the file itself, at five random states, to 1e-9 relative (the done-when of the issue)."""
    model = mujoco.MjModel.from_xml_path(str(path))
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q, qd = rng.uniform(-1.5, 1.5, model.nq), rng.uniform(-2, 2, model.nv)
        M, bias = _mujoco_terms(model, q, qd, passive=True)
        assert relative_difference(formation.M(q), M) <= 1e-9
        assert relative_difference(formation.h(q, qd) + formation.g(q), bias) <= 1e-9


# ---------------------------------------------------------------------------
# Reading and writing
# ---------------------------------------------------------------------------

def test_mjcf_armature_and_damping_as_mujoco_compiles_them_defaults_and_classes_too(arm_file):
    robot = load_mjcf(arm_file)
    assert {j.name: j.joint_dynamics for j in robot.joints} == EXPECTED          # the doubles MuJoCo parsed
    model = mujoco.MjModel.from_xml_path(str(arm_file))
    assert [j.armature for j in robot.joints] == list(model.dof_armature)


def test_mjcf_frictionloss_is_dry_friction_and_the_exporters_write_all_three_back():
    robot = with_dynamics(get_robot("puma560"), armature=(0.3, 0.2, 0.1), damping=(1.5, 0, 0.25),
                          friction=(0, 0.4, 0, 0, 0, 0.02))
    for reread in (load_mjcf(to_mjcf(robot)), load_urdf(to_urdf(robot))):
        assert [j.joint_dynamics for j in reread.joints] == [j.joint_dynamics for j in robot.joints]
    text = to_urdf(robot)
    assert '<dynamics damping="1.5" friction="0" />' in text and 'drake:rotor_inertia value="0.3"' in text
    assert to_urdf(get_robot("puma560")).count('damping="0" friction="0"') == 6      # as before: no extension
    assert "xmlns:drake" not in to_urdf(get_robot("puma560"))


def test_urdf_dynamics_and_drakes_rotor_inertia_times_the_gear_ratio_squared():
    text = """<robot name="geared" xmlns:drake="http://drake.mit.edu">
      <link name="base"/>
      <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1.2"/>
        <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
      <link name="hand"><inertial><origin xyz="0.05 0 0"/><mass value="0.4"/>
        <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
      <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
        <limit lower="-2" upper="2" effort="10" velocity="3"/><dynamics damping="0.7" friction="0.2"/></joint>
      <joint name="elbow" type="continuous"><parent link="arm"/><child link="hand"/><axis xyz="0 1 0"/>
        <origin xyz="0.4 0 0"/><dynamics damping="0.1"/></joint>
      <transmission name="t1" type="SimpleTransmission"><joint name="shoulder"/>
        <actuator name="m1"><drake:rotor_inertia value="2e-5"/><drake:gear_ratio value="100"/></actuator>
      </transmission>
      <transmission name="ros"><joint name="elbow"/><actuator name="m2"><mechanicalReduction>50</mechanicalReduction>
        </actuator></transmission>
    </robot>"""
    robot = load_urdf(text)
    shoulder, elbow = robot.joints
    assert shoulder.joint_dynamics == pytest.approx((100 ** 2 * 2e-5, 0.7, 0.2))       # I_a = G² I_m
    assert elbow.joint_dynamics == (0, 0.1, 0)                                          # no rotor inertia given


@pytest.mark.parametrize("bad, says", [
    ('<dynamics damping="-0.5"/>', "damping -0.5 is not a finite non-negative number"),
    ('<dynamics friction="x"/>', "is not a number"),
])
def test_urdf_bad_dynamics_is_one_line_naming_the_joint(bad, says):
    text = f"""<robot name="r"><link name="a"/><link name="b"><inertial><mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <joint name="j" type="continuous"><parent link="a"/><child link="b"/>{bad}</joint></robot>"""
    with pytest.raises(ModelError) as error:
        load_urdf(text)
    assert says in str(error.value) and "joint 'j'" in str(error.value) and "\n" not in str(error.value)


def test_mjcf_free_joint_with_damping_is_refused_in_one_line():
    text = """<mujoco><worldbody><body name="trunk"><joint type="free" name="root" damping="1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <body name="leg"><joint name="hip" type="hinge"/><inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.1 0.1 0.1"/>
      </body></body></worldbody></mujoco>"""
    with pytest.raises(ModelError) as error:
        load_mjcf(text)
    assert "free joint with damping" in str(error.value) and "\n" not in str(error.value)


def test_the_table_format_reads_armature_damping_friction_as_parameters():
    robot = load_dh_file(DATA / "geared_2r.yaml")
    assert [j.joint_dynamics for j in robot.joints] == [sp.symbols("Ia1 fv1 fc1"), sp.symbols("Ia2 fv2 fc2")]
    numeric = robot.numeric()
    assert [j.joint_dynamics for j in numeric.joints] == [(0.05, 0.4, 0.15), (0.02, 0.2, 0.05)]


def test_the_table_format_refuses_a_negative_armature_naming_the_row(tmp_path):
    text = (DATA / "geared_2r.yaml").read_text().replace("armature: Ia2", "armature: -0.1")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ModelError) as error:
        load_dh_file(path)
    assert "armature -0.1" in str(error.value) and "joint2" in str(error.value)


def test_catalogue_robots_are_their_files_rigid_bodies_and_the_file_is_read_whole():
    iiwa = get_robot("iiwa")
    assert not iiwa.has_joint_dynamics()
    whole = get_robot(iiwa.source)
    assert [j.damping for j in whole.joints] == [0.5] * 7 and whole.rigid_bodies().joints == iiwa.joints


# ---------------------------------------------------------------------------
# The methods, the reduction and the graph
# ---------------------------------------------------------------------------

def test_no_joint_dynamics_forms_the_very_same_expressions():
    """Zeros given explicitly (floats, as a file writes them) add nothing: the same graph, the same counts."""
    robot = get_robot("stanford")
    zeros = with_dynamics(robot, armature=(0.0,) * 6, damping=(0.0,) * 6, friction=(0.0,) * 6)
    for name in method_names():
        for backend in ("symengine", "casadi"):
            a, b = (get_method(name).form(r, backend) for r in (robot, zeros))
            assert dag.same_graph(a.backend.graph(a.residuals), b.backend.graph(b.residuals)), (name, backend)


@pytest.mark.parametrize("backend", ["sympy", "symengine", "casadi"])
def test_every_method_forms_the_same_armature_and_friction_as_pinocchio(backend):
    """A random spatial chain (a prismatic joint among the revolute ones) with every joint geared and rubbing: each
    method's inverse dynamics ``E(q, q̇, q̈, τ = 0)`` against Pinocchio's ``rnea`` with ``model.armature`` plus its
    ``model.damping``, ``model.friction`` as joint torques."""
    robot = get_robot("chain:4:3")
    robot = with_dynamics(robot, armature=(0.4, 0.3, 0.2, 0.1), damping=(1.0, 0.0, 0.3, 0.2),
                          friction=(0.2, 0.1, 0.0, 0.05))
    states = random_states(robot, 3, seed=4)
    with get_engine("pinocchio")(robot) as engine:
        expected = np.array([engine.inverse_dynamics(q, qd, qdd) for q, qd, qdd in states])
    values = {}
    for k in range(robot.dof):
        for prefix, column in (("q", 0), ("dq", 1), ("ddq", 2)):
            values[f"{prefix}{k + 1}"] = np.array([state[column][k] for state in states])
        values[f"tau{k + 1}"] = np.zeros(len(states))
    for name in method_names():
        formed = get_method(name).form(robot, backend)
        tau = np.array(formed.backend.graph(formed.residuals).evaluate(values)).T
        assert relative_difference(tau, expected) < 1e-12, name


def test_the_reduction_takes_the_models_friction_off_and_reads_a_with_the_armature():
    robot = with_dynamics(get_robot("double_pendulum"), armature=(0.25, 0.125), damping=(0.5, 0.75),
                          friction=(0.125, 0.25)).exact()
    points = reduction.exact_points(robot, 2, 0)
    rigid = reduction.reduce_formed(get_method("crba").form(robot.rigid_bodies(), "sympy"), points)
    for name in method_names():
        reduced = reduction.reduce_formed(get_method(name).form(robot, "sympy"), points)
        assert reduced.ok, [(c.name, c.detail) for c in reduced.checks if not c.ok]
        assert any(c.name.endswith(reduction.FRICTION_TAKEN_OFF) for c in reduced.checks)
        a = reduced.canonical.a
        assert (a[:, 0, 0] - rigid.canonical.a[:, 0, 0] == sp.Rational(1, 4)).all()          # I_a exactly, a_11
        assert (a[:, 0, 1] == rigid.canonical.a[:, 0, 1]).all()                               # nothing off it
        assert (reduced.canonical.gamma == rigid.canonical.gamma).all()                       # Γ: none of it
        assert (reduced.canonical.Q == rigid.canonical.Q).all()                               # Q: gravity's


@pytest.mark.parametrize("method, failing", [
    (FrictionLeftOut, "no term linear in q̇"),
    (FrictionAgainst, "no term linear in q̇"),
    (FrictionOnTheNextJoint, "no term linear in q̇"),
])
def test_a_method_with_the_wrong_friction_fails_the_exact_check(method, failing):
    robot = with_dynamics(get_robot("double_pendulum"), armature=(0.25,), damping=(0.5, 0.75),
                          friction=(0.125,)).exact()
    reduced = reduction.reduce_formed(method().form(robot, "sympy"), reduction.exact_points(robot, 2, 0))
    failed = [c for c in reduced.checks if not c.ok]
    assert failed and failed[0].name.startswith(failing) and "E_" in failed[0].detail


def test_a_method_without_the_armature_is_found_by_the_others_and_the_engines():
    robot = with_dynamics(get_robot("double_pendulum"), armature=(0.25, 0.5), damping=(0.5, 0.75)).exact()
    points = reduction.exact_points(robot, 2, 0)
    wrong = reduction.reduce_formed(ArmatureLeftOut().form(robot, "sympy"), points)
    right = reduction.reduce_formed(get_method("kane").form(robot, "sympy"), points)
    assert wrong.ok and right.ok                  # both of form (10.9): only a comparison can tell
    pair = reduction.agreement(wrong, right, points)
    assert not pair["equal"] and pair["detail"].startswith("a_11")


def test_the_sign_node_is_exact_zero_at_rest_and_of_derivative_zero():
    b = get_backend("symengine")
    dq = b.symbols("dq", 1)[0]
    graph = b.graph([3 * b.sign(dq) + 2 * dq])
    third = Fraction(1, 3)
    rates = np.array([reduction._rational(x) for x in (-2, 0, third)], dtype=object)
    exact = graph.evaluate({"dq1": rates}, "exact")[0]
    assert list(exact) == [-7, 0, 3 + 2 * third]
    assert list(graph.evaluate({"dq1": np.array([-2.0, 0.0, 0.5])})[0]) == [-7.0, 0.0, 4.0]
    ((value, slope),) = graph.evaluate({"dq1": reduction._rational(5)}, "exact", tangents={"dq1": 1})
    assert (value, slope) == (13, 2)
    for name in ("sympy", "symengine", "casadi"):
        backend = get_backend(name)
        x = backend.symbols("dq", 1)[0]
        assert float(backend.graph([backend.diff(4 * backend.sign(x) * x, x)]).evaluate({"dq1": -1.5})[0]) == -4.0
    assert dag.count_operations_by_kind(graph)["calls"] == 1


# ---------------------------------------------------------------------------
# The engines and the done-when
# ---------------------------------------------------------------------------

def test_verify_of_the_mjcf_arm_passes_and_compares_armature_and_damping(arm_file):
    result = runner.invoke(app, ["verify", str(arm_file), "--states", "4", "--json"], env=WIDE)
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["ok"] and report["armature"] and {e["engine"] for e in report["engines"]} == {"pinocchio", "mujoco"}
    assert all(e["max_rel"]["D"] <= 1e-12 for e in report["engines"])
    assert report["friction"]["mujoco"] == {"compared": ["f_v q̇"], "left out": []}
    assert "armature" in report["engines_skipped"]["pybullet"]


@pytest.mark.parametrize("method, backend", [("newton_euler", "symengine"), ("lagrange", "sympy"),
                                             ("crba", "casadi"), ("general_laws", "symengine")])
def test_m_and_h_are_mujocos_qm_and_bias_minus_passive_on_the_file(arm_file, method, backend):
    """The done-when: the arm's ``M`` and ``h + g`` against MuJoCo's ``qM`` and ``qfrc_bias − qfrc_passive``, MuJoCo
    reading the file itself, to 1e-9 relative."""
    formed = eombench.form(str(arm_file), method=method, backend=backend)
    assert_mujocos_terms_on_the_file(arm_file, formed, seed=11)
    q = np.full(4, 0.3)
    rigid = eombench.form(load_mjcf(arm_file).rigid_bodies(), method=method, backend=backend)
    assert np.allclose(formed.M(q) - rigid.M(q), np.diag([0.05, 0.12, 0.3, 0.01]), rtol=0, atol=1e-15)


def test_a_model_from_the_wild_reachers_armature_and_damping():
    robot = get_robot(str(REACHER))
    assert [j.joint_dynamics for j in robot.joints] == [(1.0, 1.0, 0), (1.0, 1.0, 0), (0, 0, 0), (0, 0, 0)]
    assert_mujocos_terms_on_the_file(REACHER, eombench.form(str(REACHER), method="newton_euler", backend="symengine"),
                                     seed=2)


def test_each_engine_carries_what_it_can_and_says_what_it_cannot():
    robot = with_dynamics(get_robot("puma560"), damping=(0.5,) * 6, friction=(0.1,) * 6)
    q, qd, _ = random_states(robot, 1, seed=3)[0]
    expected = robot.friction_forces(qd)
    viscous = robot.friction_forces(qd, dry=False)
    for name, wanted in (("pinocchio", expected), ("pybullet", expected), ("mujoco", viscous), ("drake", viscous)):
        with get_engine(name)(robot) as engine:
            assert relative_difference(engine.joint_friction(q, qd), wanted) <= 1e-15, name
            assert engine.friction_parts(robot)[0] == (["viscous", "dry"] if wanted is expected else ["viscous"])
    geared = with_dynamics(robot, armature=(0.2,) * 6)
    assert "armature" in get_engine("pybullet").limit_exceeded(geared)
    with get_engine("drake")(geared) as drake, get_engine("pinocchio")(geared) as pinocchio:
        assert relative_difference(drake.mass_matrix(q), pinocchio.mass_matrix(q)) <= 1e-12   # reflected inertia


def test_peers_form_rigid_bodies_and_refuse_joint_dynamics():
    robot = load_dh_file(DATA / "geared_2r.yaml")
    reason = get_peer("sympy_kane").static_reason("mhg", robot)
    assert reason.startswith("it forms the rigid bodies") and "armature" in reason
    assert get_peer("sympy_kane").static_reason("mhg", robot.rigid_bodies()) is None


def test_derive_shows_the_friction_and_explain_the_rotors_each_method_its_own_way():
    result = runner.invoke(app, ["derive", str(DATA / "geared_2r.yaml"), "--method", "metric"], env=WIDE)
    assert result.exit_code == 0, result.output
    assert "a_22 = I2 + Ia2 + lc2**2*m2" in result.stdout
    assert "D_1 = dq1*fv1 + fc1*sign(dq1)" in result.stdout
    robot = load_dh_file(DATA / "geared_2r.yaml")
    for name in method_names():                       # each method's own step (explain prints them, simplified)
        method = get_method(name)
        (step,) = [s for s in method.steps(method.form(robot, "sympy")) if s.title == "Rotors and joint friction"]
        assert [q.label for q in step.quantities] == ["I_a1", "I_a2", "D_1", "D_2"], name
        assert str(step.quantities[2].value) == "dq1*fv1 + fc1*sign(dq1)", name


def test_a_mechanism_with_damping_loses_exactly_the_energy_its_damping_takes():
    fourbar = get_robot("fourbar")
    damped = with_dynamics(fourbar, damping=(0.3, 0.2, 0.1))
    state = consistent_states(damped, 1, seed=2)[0]
    formed = get_method("newton_euler").form(damped, "symengine")
    motion = simulate(formed.backend.graph(formed.residuals), damped, state)
    assert motion.energy_drift <= 1e-7 and motion.constraint_drift <= 1e-7


def test_the_joint_friction_helpers_give_nothing_without_friction():
    robot, b = get_robot("iiwa"), get_backend("sympy")
    assert joint_friction(robot, b, b.symbols("dq", 7)) == {} and rotor_inertias(robot, b) == {}
