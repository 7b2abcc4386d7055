"""The Gibbs–Appell method: form (10.9) or (10.40), and the same a, Γ, Q as Newton–Euler.

Exact identities at rational points of the unit circle (:mod:`eombench.benchmarks.harness.reduction`): the
residuals ``∂S/∂q̈ − Q − τ`` reduce to form (10.9) — for a constrained robot to (10.40), with the
multiplier terms ``−λ_ν ∂f^ν/∂q^γ`` of the harness's own constraint Jacobian — and their ``a``,
symmetrized ``Γ`` and ``Q`` equal those read off the recursive Newton–Euler residuals, exactly.  In
float64 on the backends without sympy (symengine, casadi).  A Gibbs function with the factor 2 of its
gyroscopic term dropped must fail.
"""

from __future__ import annotations

import dataclasses
import doctest
import functools

import constrained_robots
import handmade_robots
import numpy as np
import pytest
import sympy as sp

from eombench.benchmarks.harness import constrained, reduction
from eombench.benchmarks.harness.compare import relative_difference
from eombench.methods.builtin import gibbs_appell
from eombench.methods.builtin.gibbs_appell import Method as GibbsAppell
from eombench.methods.kinematics import forward_kinematics
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.model import PRISMATIC, REVOLUTE, Link, Robot


def floating_arm() -> Robot:
    """A floating base as the future one will be: six single-coordinate joints (slides x, y, z, then three
    hinges) with massless bodies (mass 0, inertia 0) between them, the base body on the sixth and one arm
    link on a seventh joint; general axes and placements."""
    robot = handmade_robots.random_tree(list(range(7)), [PRISMATIC] * 3 + [REVOLUTE] * 4, seed=11,
                                        name="floating_arm")
    links = list(robot.links)
    for k in range(1, 6):
        links[k] = Link(f"virtual{k}")                 # mass 0, inertia 0 (validate() refuses them, on purpose)
    return dataclasses.replace(robot, links=tuple(links))


EXACT_ROBOTS = {
    "planar_2r": lambda: get_robot("planar_2r"),                 # parametric: sympy symbols m1, l1, …
    "double_pendulum": lambda: get_robot("double_pendulum"),
    "puma560": lambda: get_robot("puma560"),
    "stanford": lambda: get_robot("stanford"),                   # a prismatic joint
    "spatial_rpr": handmade_robots.spatial_chain,               # R-P-R, general axes, full inertias
    "branching_tree": handmade_robots.branching_tree,
    "floating_arm": floating_arm,                                # massless links
    "fourbar": lambda: get_robot("fourbar"),                     # (10.40): a loop closure
    "slider_crank": lambda: get_robot("slider_crank"),
    "coupled_chain": constrained_robots.coupled_chain,           # (10.40): joint couplings
}


@functools.cache
def exact_robot(name: str) -> Robot:
    return EXACT_ROBOTS[name]().exact()


def _reduce(method, robot, points, backend="sympy"):
    return reduction.reduce_formed(method.form(robot, backend), points)


@pytest.mark.parametrize("name", EXACT_ROBOTS)
def test_reduces_to_form_10_9_and_equals_newton_euler_exactly(name):
    robot = exact_robot(name)
    points = reduction.exact_points(robot, 1, seed=2)
    x = _reduce(GibbsAppell(), robot, points)
    failed = [(c.name, c.detail) for c in x.checks if not c.ok]
    assert not failed, failed
    checked = {c.name for c in x.checks}
    assert "Γ = Christoffel symbols of a (8.20)" in checked
    if robot.constraints:                                        # (10.40): ∂E/∂λ = −∂f/∂q, exactly
        assert reduction.MULTIPLIER_CHECK in checked
    y = _reduce(get_method("newton_euler"), robot, points)
    pair = reduction.agreement(x, y, points)
    assert pair["equal"], pair["detail"]


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_puma560_agrees_with_newton_euler_in_float_on_another_backend(backend):
    robot = get_robot("puma560").numeric()
    q = np.random.default_rng(4).uniform(-2, 2, (3, robot.dof))
    ours, checks = reduction.float_reduction(GibbsAppell().form(robot, backend), q)
    assert all(c.ok for c in checks), [(c.name, c.detail) for c in checks if not c.ok]
    reference = reduction.float_canonical(get_method("newton_euler").form(robot, "casadi"), q)
    for part in ("a", "gamma", "Q"):
        assert relative_difference(getattr(ours, part), getattr(reference, part)) < 1e-12, part


def test_a_weld_couple_enters_by_its_power_on_the_angular_accelerations():
    """Two spatial chains welded at their tips (a cut force and a cut couple, 6 rows): exactly on symengine,
    with the multiplier check, and in float on casadi at consistent states."""
    robot = constrained_robots.welded_chains()
    points = reduction.exact_points(robot, 1, 0)
    x = _reduce(GibbsAppell(), robot.exact(), points, "symengine")
    assert x.ok and reduction.MULTIPLIER_CHECK in {c.name for c in x.checks}, [c for c in x.checks if not c.ok]
    y = _reduce(get_method("newton_euler"), robot.exact(), points, "symengine")
    pair = reduction.agreement(x, y, points)
    assert pair["equal"], pair["detail"]
    q = np.array([s.q for s in constrained.consistent_states(robot, 2, 0)])
    _, checks = reduction.float_reduction(GibbsAppell().form(robot, "casadi"), q)
    assert all(c.ok for c in checks) and reduction.MULTIPLIER_CHECK in {c.name for c in checks}


class HalfGyroscopic(GibbsAppell):
    """Gibbs–Appell with the factor 2 of the gyroscopic term dropped (wrong on purpose):
    ``S_i = ½ (m a·a + α·J α + α·(ω × J ω))``."""

    name = "gibbs_appell_half_gyroscopic"

    def body_gibbs_function(self, backend, body, a_C, alpha, omega):
        half = backend.constant(1) / 2
        J, alpha_b, omega_b = body.inertia_local, body.R.T @ alpha, body.R.T @ omega
        return half * (body.mass * a_C.dot(a_C) + alpha_b.dot(J @ alpha_b) + alpha_b.dot(omega_b.cross(J @ omega_b)))


def test_a_gibbs_function_without_the_factor_2_of_its_gyroscopic_term_fails():
    """Still form (10.9) (the term stays quadratic in q̇), but neither Newton–Euler's Γ nor the
    Christoffel symbols of its own a (8.20), so Ṁ − 2C is not skew either."""
    robot = exact_robot("spatial_rpr")
    points = reduction.exact_points(robot, 1, seed=2)
    x = _reduce(HalfGyroscopic(), robot, points)
    y = _reduce(get_method("newton_euler"), robot, points)
    pair = reduction.agreement(x, y, points)
    assert not pair["equal"] and pair["detail"].startswith("Γ_"), pair["detail"]
    failed = {c.name for c in x.checks if not c.ok}
    assert failed == {"Γ = Christoffel symbols of a (8.20)", "Ṁ − 2C skew-symmetric"}, failed


def test_a_massless_body_adds_nothing_to_the_gibbs_function():
    """The five massless bodies of the floating base carry accelerations to the base body, and give S no term."""
    formed = GibbsAppell().form(exact_robot("floating_arm"))
    it, backend = formed.intermediates, formed.backend
    frames = forward_kinematics(formed.robot, backend, formed.coordinates.q)
    for i in range(5):
        S_i = GibbsAppell().body_gibbs_function(backend, frames[i], it["a_C(i)"][i], it["alpha(i)"][i],
                                                it["omega(i)"][i])
        assert backend.is_zero(S_i), i
    assert not backend.is_zero(it["S"])


def test_only_the_coordinates_that_move_a_body_enter_its_accelerations():
    formed = GibbsAppell().form(exact_robot("branching_tree"))
    robot, x = formed.robot, formed.coordinates
    for i in range(robot.dof):
        moving = set(robot.ancestors(i))
        for quantity in ("a_C(i)", "alpha(i)", "omega(i)"):
            free = set().union(*(sp.sympify(e).free_symbols for e in formed.intermediates[quantity][i]))
            others = {s for k, s in enumerate(x.q + x.qd + x.qdd) if k % robot.dof not in moving}
            assert not free & others, (quantity, i, free & others)


def test_the_hessian_of_the_gibbs_function_is_the_textbook_metric_and_its_q_the_textbook_forces():
    """S is quadratic in q̈ with ∂²S/∂q̈^α∂q̈^γ = a_αγ (10.8), and Q = ∂W/∂q̈ is −∂Π/∂q: the planar
    elbow arm of Spong, Hutchinson & Vidyasagar, parametric, by sympy's simplify."""
    from textbook_2r import planar_2r_textbook

    formed = GibbsAppell().form(get_robot("planar_2r"))
    S, x = sp.sympify(formed.intermediates["S"]), formed.coordinates
    a, _, Q = planar_2r_textbook(formed.robot, x.q)
    for al in range(2):
        for g in range(2):
            assert sp.simplify(sp.diff(S, x.qdd[al], x.qdd[g]) - a[al][g]) == 0, (al, g)
        assert sp.simplify(sp.sympify(formed.generalized_forces[al]) - Q[al]) == 0, al


def test_the_plugin_describes_itself():
    described = GibbsAppell().describe()
    assert described["name"] == "gibbs_appell" and "Gibbs" in described["title"]
    assert {"10.9", "10.10", "10.40"} <= set(described["equations"])


def test_module_docstring_example_runs():
    failures, tried = doctest.testmod(gibbs_appell, verbose=False)
    assert tried >= 1 and failures == 0
