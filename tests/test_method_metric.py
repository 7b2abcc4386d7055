"""The metric route (``metric``): a by (10.8), Γ by differentiating a (8.20), Q = −∂Π/∂q, and with
constraints λ_ν ∂f^ν/∂q^γ (10.40) — it reduces to form (10.9) and equals Newton–Euler exactly.
"""

from __future__ import annotations

import ast
import dataclasses
import doctest
import inspect

import constrained_robots
import numpy as np
import pytest
from handmade_robots import branching_tree, random_link, spatial_chain

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.canonical import canonical_form
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.runner.bench_cell import evaluate_form
from eombench.methods.builtin import metric
from eombench.methods.builtin.metric import Method
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.model import PRISMATIC, REVOLUTE, Joint, Link, Robot

ZERO_INERTIA = ((0, 0, 0), (0, 0, 0), (0, 0, 0))


def massless_middle() -> Robot:
    """The spatial revolute-prismatic-revolute chain with its middle (prismatic) link massless, inertia-free
    (not validated: :func:`~eombench.robots.model.validate` asks every moving link for a mass)."""
    robot = spatial_chain()
    links = list(robot.links)
    links[2] = dataclasses.replace(links[2], mass=0, inertia=ZERO_INERTIA)
    return dataclasses.replace(robot, name="spatial_rpr_massless_middle", links=tuple(links))


def floating_arm() -> Robot:
    """A floating base as the six single-coordinate joints of the future (x, y, z slides, then z-y-x
    hinges) with massless bodies between them, the base body at the sixth, and one arm link on it."""
    rng = np.random.default_rng(11)
    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1), (0, 1, 0), (1, 0, 0)]
    kinds = [PRISMATIC] * 3 + [REVOLUTE] * 3
    links = [Link("world"), *(Link(f"virtual{k}") for k in range(1, 6)), random_link("base", rng),
             random_link("arm", rng)]
    joints = [Joint(f"free{k + 1}", kinds[k], k, k + 1, axis=axes[k]) for k in range(6)]
    joints.append(Joint("shoulder", REVOLUTE, 6, 7, axis=(0.0, 0.6, 0.8), origin_xyz=(0.1, 0.2, 0.3)))
    return Robot("floating_arm", tuple(links), tuple(joints))


ROBOTS = {
    "planar_2r": lambda: get_robot("planar_2r"),                # parametric: sympy symbols m1, l1, ...
    "double_pendulum": lambda: get_robot("double_pendulum"),
    "puma560": lambda: get_robot("puma560"),
    "stanford": lambda: get_robot("stanford"),                  # a prismatic joint
    "spatial_chain": spatial_chain,                             # general axes, rotated frames, full inertias
    "branching_tree": branching_tree,
    "fourbar": lambda: get_robot("fourbar"),                    # (10.40): a loop closure
    "slider_crank": lambda: get_robot("slider_crank"),
    "coupled_chain": constrained_robots.coupled_chain,          # (10.40): polynomial and linear couplings
    "massless_middle": massless_middle,
    "floating_arm": floating_arm,
}
_REDUCED: dict = {}


def reduced(name: str, method: str):
    """The exact reduction of ``method`` on robot ``name`` (sympy), at one exact state, formed once."""
    if (name, method) not in _REDUCED:
        robot = ROBOTS[name]().exact()
        points = reduction.exact_points(robot, 1, seed=2)
        formed = (Method() if method == "metric" else get_method(method)).form(robot, "sympy")
        _REDUCED[name, method] = formed, points, reduction.reduce_formed(formed, points)
    return _REDUCED[name, method]


def failed(result: reduction.Reduction) -> list[str]:
    return [f"{c.name}: {c.detail}" for c in result.checks if not c.ok]


# ---------------------------------------------------------------------------
# Exact: form (10.9), its own a, Γ, Q, and Newton–Euler's
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ROBOTS)
def test_reduces_to_10_9_and_equals_newton_euler_exactly(name):
    formed, points, ours = reduced(name, "metric")
    _, _, theirs = reduced(name, "newton_euler")
    assert ours.ok, failed(ours)
    names = {c.name for c in ours.checks}
    assert {"form (10.9) rebuilds E", "Γ = Christoffel symbols of a (8.20)", "Ṁ − 2C skew-symmetric"} <= names
    if formed.robot.constraints:                          # the multiplier terms are −λ_ν ∂f^ν/∂q^γ, exactly
        assert reduction.MULTIPLIER_CHECK in names
    pair = reduction.agreement(ours, theirs, points)
    assert pair["equal"], pair["detail"]


@pytest.mark.parametrize("name", ["planar_2r", "puma560", "branching_tree", "fourbar"])
def test_its_own_a_gamma_q_are_what_the_reduction_reads_off(name):
    formed, points, ours = reduced(name, "metric")
    assert formed.forms_canonical
    own = [c for c in ours.checks if c.name == "own a, Γ, Q equal the reduction"]
    assert len(own) == 1 and own[0].ok, own
    n = formed.robot.dof
    values = reduction._own_values(formed, points, n, ours.canonical)      # the same, entry by entry
    for what in ("a", "gamma", "Q"):
        assert (getattr(values, what) == getattr(ours.canonical, what)).all(), what
    # its Γ is symmetric in (α, β) as formed, not only after the harness symmetrizes it
    G = formed.christoffel
    assert all(G[al][be][g] is G[be][al][g] for al in range(n) for be in range(n) for g in range(n))


# ---------------------------------------------------------------------------
# Structure: the zeros found from the tree
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["puma560", "branching_tree", "floating_arm"])
def test_a_is_not_differentiated_where_a_rigid_motion_cannot_change_it(name):
    formed, _, _ = reduced(name, "metric")
    robot, b, da = formed.robot, formed.backend, formed.intermediates["da/dq"]
    n = robot.dof
    for al in range(n):
        for be in range(n):
            for g in range(n):
                # joint γ at or above the upper of α, β (or on another branch): ∂a_αβ/∂q^γ is a structural zero
                upper = al if al in robot.ancestors(be) else be
                if g in robot.ancestors(upper) or not any({al, be, g} <= set(robot.ancestors(i)) for i in range(n)):
                    assert b.is_zero(da[al][be][g]), (al, be, g)
    roots = [k for k, j in enumerate(robot.joints) if j.parent == 0]
    assert all(b.is_zero(da[al][be][g]) for g in roots for al in range(n) for be in range(n))


def test_puma_first_joint_is_vertical_so_its_generalized_force_is_a_structural_zero():
    formed, _, _ = reduced("puma560", "metric")
    assert formed.backend.is_zero(formed.generalized_forces[0])
    assert not formed.backend.is_zero(formed.generalized_forces[1])


def test_massless_bodies_add_nothing_to_a():
    """The floating arm's five massless bodies: the translations' block of a is the total mass times I."""
    formed, points, ours = reduced("floating_arm", "metric")
    a, b = formed.metric_tensor, formed.backend
    total = sum(link.mass for link in formed.robot.links)
    for al in range(3):
        for be in range(3):
            assert (al != be and b.is_zero(a[al][be])) or (al == be and b.to_sympy(a[al][be]) == total)


# ---------------------------------------------------------------------------
# The other backends, in float64
# ---------------------------------------------------------------------------

Q_STATES = np.random.default_rng(4).uniform(-2, 2, (3, 7))


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_puma560_on_symengine_and_casadi_agrees_with_newton_euler_in_float(backend):
    robot = get_robot("puma560")
    q = Q_STATES[:, :robot.dof]
    ours, checks = reduction.float_reduction(Method().form(robot, backend), q)
    reference = reduction.float_canonical(get_method("newton_euler").form(robot, "casadi"), q)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    for what in ("a", "gamma", "Q"):
        assert relative_difference(getattr(ours, what), getattr(reference, what)) < 1e-12, what


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_its_own_form_on_another_backend_is_its_reduction_in_float(backend):
    """Formed on casadi / symengine, the method's own a, Γ, Q are what its residuals reduce to."""
    robot = get_robot("slider_crank").numeric()              # (10.40) in float: the multiplier check too
    q = Q_STATES[:, :robot.dof]
    formed = Method().form(robot, backend)
    read_off, checks = reduction.float_reduction(formed, q)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    own = evaluate_form(canonical_form(formed), q)
    for what in ("a", "gamma", "Q"):
        assert relative_difference(getattr(own, what), getattr(read_off, what)) < 1e-12, what


# ---------------------------------------------------------------------------
# A wrong route must fail
# ---------------------------------------------------------------------------

class WrongSign(Method):
    """(8.20) with the sign of ∂a_αγ/∂q^β flipped (wrong on purpose)."""

    name = "metric_wrong_sign"

    @staticmethod
    def christoffel_terms(alpha, beta, gamma):
        (first, sign), *rest = Method.christoffel_terms(alpha, beta, gamma)
        return ((first, -sign), *rest)


def test_a_wrong_sign_in_8_20_is_caught():
    robot = spatial_chain().exact()
    points = reduction.exact_points(robot, 1, seed=2)
    wrong = reduction.reduce_formed(WrongSign().form(robot, "sympy"), points)
    assert "Γ = Christoffel symbols of a (8.20)" in {c.name for c in wrong.checks if not c.ok}
    _, _, right = reduced("spatial_chain", "newton_euler")
    pair = reduction.agreement(wrong, right, reduced("spatial_chain", "newton_euler")[1])
    assert not pair["equal"] and pair["detail"].startswith("Γ_")


# ---------------------------------------------------------------------------
# The plugin contract
# ---------------------------------------------------------------------------

def test_module_uses_no_computer_algebra_system_and_describes_itself():
    tree = ast.parse(inspect.getsource(metric))
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module and node.level == 0}
    assert not imported & {"sympy", "symengine", "casadi"}, imported
    assert Method.name == "metric" and {"8.20", "10.8", "10.40"} <= set(Method.equations) and Method.title


def test_docstring_example_runs():
    failures, attempted = doctest.testmod(metric)
    assert attempted and not failures
