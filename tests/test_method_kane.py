"""Kane's dynamical equations (``kane``): form (10.9) and the same a, Γ, Q as Newton–Euler, exactly."""

from __future__ import annotations

import dataclasses
import doctest

import numpy as np
import pytest
from constrained_robots import coupled_chain, welded_chains
from handmade_robots import branching_tree, random_joint, random_link, spatial_chain

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.compare import relative_difference
from eombench.methods.builtin import kane
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.model import PRISMATIC, REVOLUTE, Joint, Link, Robot

ZERO_INERTIA = ((0, 0, 0), (0, 0, 0), (0, 0, 0))


def free_body() -> Robot:
    """A free rigid body as six single-coordinate joints (x, y, z slides, then Z–Y–X turns) with five
    massless, inertialess bodies between them: the floating base to come.  Built without ``validate``,
    which refuses a moving link without mass."""
    rng = np.random.default_rng(11)
    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1), (0, 1, 0), (1, 0, 0)]
    kinds = [PRISMATIC] * 3 + [REVOLUTE] * 3
    links = [Link("world")] + [Link(f"virtual{k + 1}") for k in range(5)] + [random_link("body", rng)]
    joints = [Joint(f"free{k + 1}", kind, k, k + 1, axis=axis) for k, (kind, axis) in enumerate(zip(kinds, axes))]
    return Robot("free_body", tuple(links), tuple(joints))


def massless_middle() -> Robot:
    """A spatial revolute-prismatic-revolute-revolute chain whose second and third bodies are massless."""
    rng = np.random.default_rng(12)
    kinds = [REVOLUTE, PRISMATIC, REVOLUTE, REVOLUTE]
    links = [Link("base")] + [random_link(f"link{k + 1}", rng) for k in range(4)]
    links[2] = Link("link2")
    links[3] = Link("link3")
    joints = [random_joint(f"joint{k + 1}", kind, k, k + 1, rng) for k, kind in enumerate(kinds)]
    return Robot("massless_middle", tuple(links), tuple(joints))


ROBOTS = {
    "planar_2r": lambda: get_robot("planar_2r"),              # parametric: sympy-symbol masses and lengths
    "double_pendulum": lambda: get_robot("double_pendulum"),
    "puma560": lambda: get_robot("puma560"),
    "stanford": lambda: get_robot("stanford"),                # a prismatic joint
    "spatial_chain": spatial_chain,                           # general axes, full inertias, R-P-R
    "branching_tree": branching_tree,
    "free_body": free_body,                                   # massless links
    "massless_middle": massless_middle,
}
CONSTRAINED = {
    "fourbar": lambda: get_robot("fourbar"),
    "slider_crank": lambda: get_robot("slider_crank"),
    "coupled_chain": coupled_chain,
}
_REFERENCE: dict = {}


def _exact(robot, method, backend="sympy", points=None):
    points = points or reduction.exact_points(robot, 1, seed=2)
    formed = method.form(robot.exact(), backend)
    return points, reduction.reduce_formed(formed, points)


def _newton_euler(name, robot, points):
    """Newton–Euler's reduction at the same points, once per robot."""
    if name not in _REFERENCE:
        _REFERENCE[name] = _exact(robot, get_method("newton_euler"), points=points)[1]
    return _REFERENCE[name]


def _failed(reduced):
    return [f"{c.name}: {c.detail}" for c in reduced.checks if not c.ok]


@pytest.mark.parametrize("name", ROBOTS)
def test_kane_reduces_to_form_10_9_and_equals_newton_euler_exactly(name):
    robot = ROBOTS[name]()
    points, ours = _exact(robot, kane.Method())
    assert not _failed(ours)
    pair = reduction.agreement(ours, _newton_euler(name, robot, points), points)
    assert pair["equal"], pair["detail"]


@pytest.mark.parametrize("name", CONSTRAINED)
def test_kane_forms_10_40_with_the_multiplier_terms_of_the_harness_and_equals_newton_euler(name):
    """The cuts' reactions projected on the partial velocities of their points are −λ_ν ∂f^ν/∂q^γ."""
    robot = CONSTRAINED[name]()
    points, ours = _exact(robot, kane.Method())
    assert not _failed(ours)
    assert reduction.MULTIPLIER_CHECK in {c.name for c in ours.checks}
    pair = reduction.agreement(ours, _newton_euler(name, robot, points), points)
    assert pair["equal"], pair["detail"]


def test_a_weld_s_couple_is_projected_on_the_partial_angular_velocities_exactly_on_symengine():
    robot = welded_chains()                       # 8 coordinates, 6 rows: the cut's force and its couple
    points = reduction.exact_points(robot, 1, seed=0)
    _, ours = _exact(robot, kane.Method(), "symengine", points)
    _, reference = _exact(robot, get_method("newton_euler"), "symengine", points)
    assert not _failed(ours)
    assert reduction.agreement(ours, reference, points)["equal"]


def test_symengine_is_exact_and_equals_sympy_exactly():
    robot = spatial_chain()
    points = reduction.exact_points(robot, 2, seed=1)
    _, x = _exact(robot, kane.Method(), "symengine", points)
    _, y = _exact(robot, kane.Method(), "sympy", points)
    assert not _failed(x)
    assert reduction.agreement(x, y, points)["equal"]


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_kane_on_puma560_agrees_with_newton_euler_in_float(backend):
    robot = get_robot("puma560")
    q = np.random.default_rng(4).uniform(-2, 2, (3, robot.dof))
    ours, checks = reduction.float_reduction(kane.Method().form(robot, backend), q)
    reference = reduction.float_canonical(get_method("newton_euler").form(robot, "casadi"), q)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    for part in ("a", "gamma", "Q"):
        assert relative_difference(getattr(ours, part), getattr(reference, part)) < 1e-12, part


@pytest.mark.parametrize("backend", ["sympy", "symengine", "casadi"])
def test_a_massless_body_has_no_inertia_force_weight_or_partial_velocity_of_its_centre(backend):
    formed = kane.Method().form(free_body(), backend)
    massless = range(5)
    assert all(formed.intermediates["v(C_i)"][i] is None for i in massless)
    assert all(all(backend_zero(formed, c) for c in formed.intermediates["R*(i)"][i]) for i in massless)
    assert all(all(backend_zero(formed, c) for c in formed.intermediates["T*(i)"][i]) for i in massless)
    assert not all(backend_zero(formed, c) for c in formed.intermediates["R*(i)"][5])


def backend_zero(formed, expr) -> bool:
    return formed.backend.is_zero(expr)


def test_partial_velocities_are_the_tangent_vectors_and_zero_where_a_joint_does_not_move_the_body():
    """v_r^Ci = T_r(i) in body axes: rotated to world axes, ∂r_i/∂q^r of the shared kinematics."""
    from eombench.methods.kinematics import forward_kinematics

    robot = branching_tree()                      # bodies 2 and 4 do not hang below joint 1
    formed = kane.Method().form(robot, "sympy")
    b, x = formed.backend, formed.coordinates
    bodies = forward_kinematics(robot, b, x.q)
    pairs = [(i, r) for i in range(robot.dof) for r in range(robot.dof)]
    differences = [vk - Tk for i, r in pairs
                   for vk, Tk in zip(bodies[i].R @ formed.intermediates["v_r(C_i)"][i][r],
                                     bodies[i].com.map(lambda e: b.diff(e, x.q[r])))]
    values = b.graph(differences).evaluate({f"q{k + 1}": v for k, v in enumerate((0.3, -1.1, 0.2, 0.7, 1.4))})
    assert np.max(np.abs(np.asarray(values, dtype=float))) < 1e-12
    assert all(c == 0 for c in formed.intermediates["v_r(C_i)"][1][0])          # joint 1 does not move body 2


# ---------------------------------------------------------------------------
# Deliberately wrong variants: the comparison must catch them
# ---------------------------------------------------------------------------


class FlippedInertiaForces(kane.Method):
    """Kane's equations written F_r − F_r* = 0: a, Γ change sign together, so form (10.9), the
    symmetry of a, the Christoffel identity (8.20) and Ṁ − 2C skew all still hold."""

    name = "kane_flipped_inertia_forces"

    def _form(self, robot, backend):
        formed = super()._form(robot, backend)
        F, F_star = formed.intermediates["F_r"], formed.intermediates["F_r*"]
        return dataclasses.replace(formed, method=self.name, residuals=[-(f - s) for f, s in zip(F, F_star)])


def test_a_flipped_sign_in_the_generalized_inertia_forces_fails_the_agreement_alone():
    robot = get_robot("planar_2r")
    points, wrong = _exact(robot, FlippedInertiaForces())
    assert not _failed(wrong)                                                     # every identity holds
    pair = reduction.agreement(wrong, _newton_euler("planar_2r", robot, points), points)
    assert not pair["equal"] and pair["detail"].startswith("a_11")


def test_a_flipped_gyroscopic_term_fails_the_agreement_and_the_christoffel_identity(monkeypatch):
    monkeypatch.setattr(kane, "inertia_torque", lambda J, alpha, omega: -(J @ alpha - omega.cross(J @ omega)))
    robot = spatial_chain()
    points, wrong = _exact(robot, kane.Method())
    assert "Γ = Christoffel symbols of a (8.20)" in {c.name for c in wrong.checks if not c.ok}
    assert not reduction.agreement(wrong, _newton_euler("spatial_chain", robot, points), points)["equal"]


def test_the_docstring_example_runs():
    result = doctest.testmod(kane, verbose=False)
    assert result.attempted >= 1 and result.failed == 0


def test_explain_shows_kanes_own_steps_on_a_parametric_robot():
    from eombench.reports import explain

    derivation = explain.derive(get_robot("planar_2r"), "kane")
    titles = [step.title for step in derivation.steps]
    assert titles[2] == "Partial angular velocities and partial velocities" and titles[-1] == "The form (10.9)"
    assert "v_2(C2)" in explain.render(derivation, "text")


def test_the_plugin_describes_itself():
    described = kane.Method().describe()
    assert described["name"] == "kane" and {"10.9", "10.10", "10.40"} <= set(described["equations"])
