"""The regressor ``τ = Y(q, q̇, q̈) π`` of the bodies' standard parameters (issue 36): the parameters' convention
against Pinocchio's, every method's ``Y`` exactly linear (``τ − Y π ≡ 0`` at rational states and parameters) and
equal to Pinocchio's ``computeJointTorqueRegressor`` on open chains, trees, prismatic joints, massless links (MJCF
bodies of several joints), cut loops and floating bases; Newton–Euler's own route; a wrong ``Y`` fails, naming the
entry; the bench cell of the target."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from handmade_robots import branching_tree, spatial_chain

from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness.regressor import (
    LINEARITY,
    evaluate_regressor,
    linearity_check,
    regressor_expressions,
    regressor_terms,
)
from eombench.benchmarks.harness.states import random_states
from eombench.benchmarks.harness.verdict import judge
from eombench.benchmarks.results.load import load_results
from eombench.benchmarks.runner.bench_cell import check_cell, form_cell, run_reference
from eombench.methods.base import Regressor
from eombench.methods.builtin import newton_euler
from eombench.methods.registry import get_method, method_names
from eombench.reports.site import write_report
from eombench.robots.catalogue import get_robot
from eombench.robots.inertial import (
    PARAMETERS,
    carries_inertial_symbols,
    inertial_parameters,
    parameter_bodies,
    standard_parameters,
    with_inertial_symbols,
)
from eombench.robots.mjcf import load_mjcf

TWO_JOINT_BODY = """<mujoco model="two_joint_body">
  <worldbody>
    <body name="upper" pos="0 0 0.1">
      <joint name="shoulder_yaw" type="hinge" axis="0 0 1"/>
      <joint name="shoulder_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0.05 0.01 -0.2" mass="1.3" fullinertia="0.03 0.025 0.011 0.001 -0.002 0.0005"/>
      <body name="lower" pos="0.02 0 -0.4">
        <joint name="elbow" type="hinge" axis="0.6 0 0.8"/>
        <joint name="slide" type="slide" axis="1 0 0"/>
        <inertial pos="0 0.03 -0.15" mass="0.7" diaginertia="0.01 0.012 0.004"/>
      </body>
    </body>
  </worldbody>
</mujoco>"""

ROBOTS = {
    "spatial_chain": spatial_chain,                            # general axes, full inertias
    "branching_tree": branching_tree,                          # a fork
    "stanford": lambda: get_robot("stanford"),                 # a prismatic joint
    "mjcf_two_joint_bodies": lambda: load_mjcf(TWO_JOINT_BODY, name="two_joint_bodies"),  # massless links
    "fourbar": lambda: get_robot("fourbar"),                   # (10.40) a cut loop: the tree's Y
    "chain:2+floating": lambda: get_robot("chain:2+floating"),  # a free joint: five massless links, the trunk
}


def _pinocchio_difference(formed, Y: Regressor) -> float:
    robot = inertial_parameters(formed.robot).robot
    graph = formed.backend.graph(regressor_expressions(Y))
    states = random_states(robot, 3, seed=5)
    ours = evaluate_regressor(graph, robot.dof, *(np.array(x) for x in zip(*states)))
    parameters = inertial_parameters(robot)
    with get_engine("pinocchio")(robot) as engine:
        theirs = np.array([engine.regressor(q, qd, qdd, parameters) for q, qd, qdd in states])
    return float(np.max(np.abs(ours - theirs)) / np.max(np.abs(theirs)))


def test_the_standard_parameters_are_pinocchios_to_dynamic_parameters_of_each_body():
    robot = get_robot("iiwa").numeric()
    P = inertial_parameters(robot)
    assert P.names[:10] == ("m_1", "mc_1x", "mc_1y", "mc_1z", "I_1xx", "I_1xy", "I_1yy", "I_1xz", "I_1yz", "I_1zz")
    assert PARAMETERS[4:] == ("I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
    with get_engine("pinocchio")(robot) as engine:
        ids = engine.parameter_blocks(P.bodies)
        theirs = np.concatenate([engine.model.inertias[j].toDynamicParameters() for j in ids])
    assert np.allclose(P.values, theirs, rtol=1e-14, atol=1e-15)
    # a body of mass m at c with J_C about it: I = J_C + m (|c|² 1 − c cᵀ) about the origin, I_xy its (x, y) entry
    m, c, J = 2.0, (0.1, -0.2, 0.3), ((0.5, 0.01, 0.02), (0.01, 0.4, 0.03), (0.02, 0.03, 0.3))
    pi = standard_parameters(m, c, J)
    assert pi[:4] == (2.0, 0.2, -0.4, 0.6)
    assert pi[5] == pytest.approx(0.01 - m * c[0] * c[1]) and pi[9] == pytest.approx(0.3 + m * (0.01 + 0.04))


def test_the_robot_with_inertial_symbols_keeps_its_numbers_as_defaults_and_leaves_massless_links_out():
    robot = get_robot("chain:2+floating")
    symbolic = with_inertial_symbols(robot)
    assert carries_inertial_symbols(symbolic) and not carries_inertial_symbols(robot)
    assert with_inertial_symbols(symbolic) is symbolic
    assert parameter_bodies(robot) == (5, 6, 7)              # the trunk (after the free joint's five links), 2 links
    assert symbolic.numeric() == robot.numeric()
    mjcf = load_mjcf(TWO_JOINT_BODY, name="two_joint_bodies")
    assert parameter_bodies(mjcf) == (1, 3)                   # the second joint of each body carries its mass
    parametric = get_robot("planar_2r")                       # symbolic lengths: the geometry becomes numeric
    assert {str(s) for s in with_inertial_symbols(parametric).symbols} == \
        {f"{p}_{k}{a}" for k in (1, 2) for p, a in [("m", "")] + [("c", x) for x in "xyz"]
         + [("J", xy) for xy in ("xx", "xy", "yy", "xz", "yz", "zz")]}


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("method", ["newton_euler", "kane", "crba"])
def test_y_is_exactly_linear_and_equals_pinocchios_regressor(method, robot):
    exact = with_inertial_symbols(ROBOTS[robot]().numeric().exact())
    formation = get_method(method)
    routed = formation.form(exact, "symengine", target="regressor")
    Y = regressor_terms(routed)
    ordinary = formation.form(exact, "symengine") if "regressor" in formation.own_routes else routed
    check = linearity_check(ordinary, Y)
    assert check.ok and check.detail.startswith("exactly"), check.detail
    assert _pinocchio_difference(routed, Y) < 1e-12


@pytest.mark.parametrize("method", sorted(set(method_names()) - {"newton_euler", "kane", "crba"}))
def test_every_methods_y_read_off_its_equations_is_exact_on_a_spatial_chain(method):
    exact = with_inertial_symbols(spatial_chain().exact())
    formed = get_method(method).form(exact, "sympy", target="regressor")
    Y = regressor_terms(formed)
    assert linearity_check(formed, Y).ok
    assert _pinocchio_difference(formed, Y) < 1e-12


def test_on_casadi_the_check_is_in_float64_and_y_equals_pinocchios():
    robot = get_robot("puma560")
    for method in ("newton_euler", "lagrange"):
        formed = get_method(method).form(robot.numeric(), "casadi", target="regressor")
        Y = regressor_terms(formed)
        ordinary = get_method(method).form(formed.robot, "casadi")
        check = linearity_check(ordinary, Y)
        assert check.ok and "float64" in check.detail
        assert _pinocchio_difference(formed, Y) < 1e-12


def test_newton_euler_forms_y_by_its_own_route_and_its_equations_are_y_pi():
    formed = get_method("newton_euler").form(get_robot("puma560").numeric(), "symengine", target="regressor")
    assert formed.regressor is not None and "Y" in formed.intermediates
    assert get_method("newton_euler").own_routes == ("mhg", "regressor")
    assert get_method("lagrange").form(get_robot("planar_2r"), "symengine", target="regressor").regressor is None


class _WrongColumn(newton_euler.Method):
    """Newton–Euler whose own route forms the column of m_2 (0-based 10) twice too large."""

    name = "newton_euler_wrong_regressor"

    def _form_for(self, robot, backend, target):
        formed = super()._form_for(robot, backend, target)
        if target == "regressor":
            Y = [list(row) for row in formed.regressor.Y]
            for row in Y:
                row[10] = row[10] * 2
            formed.regressor = Regressor(Y)
        return formed


def test_a_wrong_regressor_fails_the_check_with_the_entry_named():
    exact = with_inertial_symbols(get_robot("double_pendulum").exact())
    wrong = _WrongColumn()
    routed = wrong.form(exact, "sympy", target="regressor")
    check = linearity_check(wrong.form(exact, "sympy"), regressor_terms(routed))
    assert check.name == LINEARITY and not check.ok and "τ_" in check.detail and "(Y π)_" in check.detail


def test_the_bench_cell_of_the_regressor_target_checks_and_equals_pinocchio():
    spec = {"robot": "scara", "method": "kane", "backend": "symengine", "target": "regressor", "floor": False}
    cell = form_cell(spec)
    assert cell.out["regressor_s"] >= cell.out["equations_s"] > 0 and cell.out["parameters"] == 40
    result = {**cell.out, "status": "ok", **check_cell(cell)}
    assert result["linear"] and result["reduced"] and result["ops_after_cse"] > 0
    reference = {**run_reference(spec), "status": "ok"}
    verdict = judge(result, reference, 1e-8)
    assert verdict["equivalent"] is True and verdict["vs_pinocchio"] < 1e-12, verdict
    wrong = {**result, "values": {"regressor": (np.array(result["values"]["regressor"]) * 1.001).tolist()}}
    verdict = judge(wrong, reference, 1e-8)
    assert verdict["equivalent"] is False and "Y_" in verdict["check"] and "regressor" in verdict["check"]
    assert judge({**result, "linear": False, "check": "τ_1 …"}, reference, 1e-8)["equivalent"] is False


def test_bench_of_the_regressor_target_writes_rows_the_report_shows(tmp_path):
    script = str(Path(sys.executable).parent / "eombench")
    done = subprocess.run([script, "bench", "--robots", "planar_2r", "--methods", "newton_euler,lagrange,sympy_kane",
                           "--backends", "symengine,sympy", "--target", "regressor", "--repeat", "1", "--no-floor",
                           "--out", str(tmp_path), "--quiet"], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    frame = load_results([tmp_path])
    ours = frame[~frame.peer]
    assert set(ours.target) == {"regressor"} and (ours.status == "ok").all() and ours.equivalent.all()
    assert (ours.regressor_s > 0).all() and (ours.parameters == 20).all() and (ours.vs_pinocchio < 1e-12).all()
    peer = frame[frame.peer]
    assert (peer.status == "not applicable").all() and "regressor" in peer.error.iloc[0]
    text = write_report(frame, tmp_path / "report", ("md",))["md"].read_text()
    assert "## The regressor Y(q, q̇, q̈) = ∂τ/∂π of the standard parameters" in text
    assert "Fastest formation of the regressor Y" in text


# ---------------------------------------------------------------------------
# The joints' parameters: armature and friction have columns of their own
# ---------------------------------------------------------------------------

GEARED_2R = Path(__file__).resolve().parents[1] / "robots" / "data" / "geared_2r.yaml"


def _engines_torques_are_y_pi(model, robot, seed: int) -> float:
    """The largest ``|τ − Y π|`` over five float states, relative to the largest ``|τ|``: ``τ`` Pinocchio's inverse
    dynamics with the robot's armature and friction (``model.armature``, its friction torques), ``π`` the file's."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    with get_engine("pinocchio")(robot) as engine:
        for _ in range(5):
            q, qd, qdd = (rng.uniform(-2, 2, robot.dof) for _ in range(3))
            tau = engine.inverse_dynamics(q, qd, qdd)
            worst = max(worst, float(np.max(np.abs(tau - model.Y(q, qd, qdd) @ model.pi)) / np.max(np.abs(tau))))
    return worst


@pytest.mark.parametrize("method", method_names())
def test_the_joints_armature_and_friction_are_columns_of_y_by_every_method(method):
    """The geared planar arm (each joint's I_a, f_v, f_c): six joint columns after the bodies' twenty, τ = Y π
    exactly, Y against Pinocchio's regressor with the joints' columns, and Pinocchio's own torques — its rnea with
    ``model.armature`` plus its friction torques, which know nothing of eombench's columns — equal to Y π of the
    file's values."""
    import eombench

    model = eombench.regressor(str(GEARED_2R), method=method, backend="symengine")
    assert model.ok, model.checks.to_string()
    assert model.names[20:] == ("Ia_1", "fv_1", "fc_1", "Ia_2", "fv_2", "fc_2")
    assert list(model.pi[20:]) == [0.05, 0.4, 0.15, 0.02, 0.2, 0.05]
    robot = get_robot(str(GEARED_2R)).numeric()
    assert _engines_torques_are_y_pi(model, robot, seed=3) <= 1e-12


def test_the_first_joints_armature_regroups_into_its_bodys_inertia_and_the_second_stays():
    """Khalil & Dombre's regrouping of a rotor: the column of I_a1 is q̈¹ on row 1, the column of I_1zz's too, so
    I_a1 merges into I_1zzR = I_1zz + l_1² m_2 + I_a1; the second rotor's column (q̈² on row 2 alone) is nobody
    else's. Every friction column is a base parameter: 6 of the rigid arm + 5."""
    import eombench

    model = eombench.regressor(str(GEARED_2R), method="newton_euler", backend="symengine")
    assert len(model.base) == 11 and "Ia_1" not in model.base
    assert {"Ia_2", "fv_1", "fc_1", "fv_2", "fc_2"} <= set(model.base)
    zz = model.base.index("I_1zzR")                          # regrouped: I_1zz + l_1² m_2 + I_a1 (l_1 = 1)
    assert model.regrouping[zz] == "I_1zzR = I_1zz + m_2 + Ia_1"
    assert model.K_exact[zz, model.names.index("Ia_1")] == 1 and model.K_exact[zz, model.names.index("I_1zz")] == 1


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_an_mjcf_arms_rotors_and_damping_in_the_regressor(backend, tmp_path):
    """The MJCF arm of the joint-dynamics tests (armature and damping from defaults and classes, a slide): its Y by
    Newton–Euler's own route and by Lagrange's read-off, each against Pinocchio's torques with MuJoCo's compiled
    values, and its base parameters counted against Pinocchio's numeric rank with the joints' columns."""
    from test_joint_dynamics import GEARED_ARM

    import eombench

    path = tmp_path / "geared_arm.xml"
    path.write_text(GEARED_ARM)
    robot = load_mjcf(path)
    for method in ("newton_euler", "lagrange"):
        model = eombench.regressor(str(path), method=method, backend=backend)
        assert model.ok, model.checks.to_string()
        assert [n for n in model.names if not n.startswith(("m", "I_"))] == [
            "Ia_1", "fv_1", "Ia_2", "fv_2", "Ia_3", "fv_3", "Ia_4", "fv_4"]
        assert _engines_torques_are_y_pi(model, robot, seed=4) <= 1e-9
