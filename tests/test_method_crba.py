"""The composite-rigid-body method: form (10.9), the same a, Γ, Q as Newton–Euler exactly, its own a = ∂E/∂q̈,
its own Q = −E(q, 0, 0), the same numbers on every backend and as Pinocchio's crba, and a wrong twin that fails.
"""

from __future__ import annotations

import doctest

import numpy as np
import pytest
import sympy as sp
from constrained_robots import coupled_chain, welded_chains
from handmade_robots import branching_tree, random_inertia, spatial_chain

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.compare import relative_difference
from eombench.graph import dag
from eombench.methods.builtin import crba
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.model import PRISMATIC, REVOLUTE, Joint, Link, Robot, rotation_rpy

EXACT_ROBOTS = {
    "planar_2r": lambda: get_robot("planar_2r"),                 # parametric: sympy symbols m1, l1, ...
    "double_pendulum": lambda: get_robot("double_pendulum"),
    "puma560": lambda: get_robot("puma560"),
    "stanford": lambda: get_robot("stanford"),                   # a prismatic joint
    "spatial_chain": spatial_chain,                              # general axes, RPR
    "branching_tree": branching_tree,                            # a fork, numbered breadth-first
    "fourbar": lambda: get_robot("fourbar"),                     # (10.40): a loop closure
    "slider_crank": lambda: get_robot("slider_crank"),
    "coupled_chain": coupled_chain,                              # (10.40): joint couplings, one polynomial
    "welded_chains": welded_chains,                              # (10.40): a weld, with its couple
}


# ---------------------------------------------------------------------------
# Helpers: exact values of the method's own expressions at the exact points
# ---------------------------------------------------------------------------


def own_values(formed, exprs, points: reduction.ExactPoints) -> np.ndarray:
    """``exprs`` (functions of ``q`` and the parameters) exactly at the exact points: ``[state, expr]``."""
    robot = formed.robot
    values, cos_sin = {}, {}
    for i, joint in enumerate(robot.joints):
        name = f"q{i + 1}"
        if joint.is_revolute:
            pairs = [dag.rational_angle(t) for t in points.t[:, i]]
            cos_sin[name] = tuple(np.array(column, dtype=object) for column in zip(*pairs))
            values[name] = points.angle[:, i]
        else:
            values[name] = points.t[:, i]
    for name in points.parameters[0] if points.parameters else ():
        values[name] = np.array([p[name] for p in points.parameters], dtype=object)
    out = formed.backend.graph(exprs).evaluate(values, "exact", cos_sin=cos_sin)
    return np.array([np.broadcast_to(np.asarray(o, dtype=object), (points.count,)) for o in out], dtype=object).T


# ---------------------------------------------------------------------------
# Exact: form (10.9), the same as Newton–Euler, and its own a and Q
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", EXACT_ROBOTS)
def test_reduces_to_form_10_9_and_equals_newton_euler_exactly(name):
    robot = EXACT_ROBOTS[name]().exact()
    points = reduction.exact_points(robot, 1, seed=2)
    formed = crba.Method().form(robot, "sympy")
    x = reduction.reduce_formed(formed, points)
    y = reduction.reduce_formed(get_method("newton_euler").form(robot, "sympy"), points)
    assert x.ok, [c for c in x.checks if not c.ok]                       # incl. (10.40) multiplier terms
    assert reduction.agreement(x, y, points)["equal"], reduction.agreement(x, y, points)["detail"]

    # its own metric tensor is ∂E/∂q̈ (read off the residuals by the reduction), and its Q is −E(q, 0, 0)
    n = robot.dof
    a = own_values(formed, [formed.metric_tensor[al][g] for al in range(n) for g in range(n)], points)
    assert (a.reshape(points.count, n, n) == x.canonical.a).all()
    Q = own_values(formed, formed.generalized_forces, points)
    assert (Q == x.canonical.Q).all()


@pytest.mark.parametrize("name", ["spatial_chain", "branching_tree", "stanford", "welded_chains"])
def test_the_world_axes_route_of_the_metric_tensor_is_the_same_a(monkeypatch, name):
    """Deep trees take the columns of ``a`` to world axes once (mean path above ``WORLD_AXES_DEPTH``); forced on
    these short ones, that route must reduce to the same (10.9) exactly, its own ``a`` included."""
    robot = EXACT_ROBOTS[name]().exact()
    points = reduction.exact_points(robot, 1, seed=2)
    climbing = crba.Method().form(robot, "sympy")
    monkeypatch.setattr(crba, "WORLD_AXES_DEPTH", 0)
    world = crba.Method().form(robot, "sympy")
    assert world.intermediates["a in world axes"] and not climbing.intermediates["a in world axes"]
    x, y = reduction.reduce_formed(world, points), reduction.reduce_formed(climbing, points)
    assert x.ok, [c for c in x.checks if not c.ok]
    assert reduction.agreement(x, y, points)["equal"]


def test_the_route_is_chosen_by_the_mean_path_length():
    deep, short = get_robot("chain:12").numeric(), get_robot("iiwa")          # mean paths 6.5 and 4
    assert crba.Method().form(deep, "casadi").intermediates["a in world axes"]
    assert not crba.Method().form(short, "casadi").intermediates["a in world axes"]


def test_the_coriolis_matrix_is_formed_only_when_asked_for():
    formed = crba.Method().form(get_robot("puma560"), "symengine")
    assert "C" in formed.own_terms and "coriolis_matrix" not in vars(formed)   # the targets that do not use C
    C = formed.coriolis_matrix
    assert len(C) == 6 and all(len(row) == 6 for row in C) and formed.coriolis_matrix is C


def _without_momentum(s, x, f):
    """``S ×* H^c`` dropped: the part of ``B`` that makes ``C`` the Christoffel one (``Ṁ − 2C`` stays skew)."""
    return s.zero_vec, s.zero_vec


def test_a_coriolis_matrix_without_its_momentum_term_fails_the_exact_check(monkeypatch):
    robot = spatial_chain().exact()
    points = reduction.exact_points(robot, 1, seed=2)
    monkeypatch.setattr(crba, "force_cross", _without_momentum)
    x = reduction.reduce_formed(crba.Method().form(robot, "sympy"), points)
    check = next(c for c in x.checks if c.name == "own C = Γ q̇ (10.6)")
    assert not check.ok and check.detail.startswith("C_")
    assert all(c.ok for c in x.checks if c is not check)                 # only its own C is wrong


def test_the_metric_tensor_is_formed_once_per_pair_and_zero_off_the_paths():
    robot = branching_tree()                                      # parents 0, 0, 1, 2, 1 (bodies 1..5)
    formed = crba.Method().form(robot.exact(), "sympy")
    a, n = formed.metric_tensor, robot.dof
    assert all(a[i][j] is a[j][i] for i in range(n) for j in range(n))   # upper triangle, mirrored
    on_a_path = {frozenset((i, j)) for i in range(n) for j in robot.ancestors(i)}
    for i in range(n):
        for j in range(n):
            assert (a[i][j] != 0) == (frozenset((i, j)) in on_a_path), (i, j)
    assert formed.christoffel is None and not formed.forms_canonical
    assert {"I^c(i)", "I(i)", "bias"} <= set(formed.intermediates)


def test_metric_tensor_is_the_derivative_of_the_residuals_on_every_backend():
    robot = get_robot("puma560")
    q = np.random.default_rng(3).uniform(-2, 2, (2, robot.dof))
    for backend in ("symengine", "casadi"):
        formed = crba.Method().form(robot, backend)
        b, x, n = formed.backend, formed.coordinates, robot.dof
        J = b.jacobian(formed.residuals, x.qdd)                    # [γ][α]
        exprs = [formed.metric_tensor[al][g] for al in range(n) for g in range(n)]
        exprs += [J[g][al] for al in range(n) for g in range(n)]
        graph = b.graph(exprs)
        for state in q:
            out = np.array([float(v) for v in graph.evaluate({f"q{k + 1}": float(state[k]) for k in range(n)})])
            assert relative_difference(out[: n * n], out[n * n:]) < 1e-14, backend


# ---------------------------------------------------------------------------
# Massless bodies (a floating base is six joints with massless bodies between them)
# ---------------------------------------------------------------------------


def _massive(name, rng):
    return Link(name, mass=float(rng.uniform(0.5, 2.0)), com=tuple(float(v) for v in rng.normal(scale=0.1, size=3)),
                inertia=random_inertia(rng))


def floating_arm() -> Robot:
    """x, y, z slides and z, y, x hinges (the floating base), massless between them, then a trunk and an arm
    with a massless leaf.  Not validated: :func:`validate` wants every moving link to have mass."""
    rng = np.random.default_rng(11)
    links = [Link("world")] + [Link(f"virtual{k}") for k in range(5)]
    links += [_massive("trunk", rng), _massive("arm", rng), Link("tool")]
    axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1), (0, 1, 0), (1, 0, 0)]
    kinds = [PRISMATIC] * 3 + [REVOLUTE] * 3
    joints = [Joint(f"base{k}", kind, k, k + 1, axis=axis) for k, (kind, axis) in enumerate(zip(kinds, axes))]
    joints += [Joint("shoulder", REVOLUTE, 6, 7, axis=(0.0, 0.6, 0.8), origin_xyz=(0.1, -0.2, 0.3),
                     origin_rotation=rotation_rpy(0.3, -0.5, 1.1)),
               Joint("wrist", REVOLUTE, 7, 8, axis=(0.0, 0.0, 1.0), origin_xyz=(0.4, 0.0, 0.0))]
    return Robot("floating_arm", tuple(links), tuple(joints))


def test_massless_bodies_equal_newton_euler_exactly():
    robot = floating_arm().exact()
    points = reduction.exact_points(robot, 1, seed=4)
    formed = crba.Method().form(robot, "sympy")
    x = reduction.reduce_formed(formed, points)
    y = reduction.reduce_formed(get_method("newton_euler").form(robot, "sympy"), points)
    assert x.ok, [c for c in x.checks if not c.ok]
    assert reduction.agreement(x, y, points)["equal"], reduction.agreement(x, y, points)["detail"]
    n = robot.dof
    assert all(formed.metric_tensor[n - 1][j] == 0 for j in range(n))       # the massless tool moves nothing
    assert formed.metric_tensor[0][0] == formed.metric_tensor[1][1] == formed.metric_tensor[2][2] != 0  # total mass
    numeric = reduction.float_canonical(crba.Method().form(floating_arm(), "casadi"),
                                        np.random.default_rng(5).uniform(-1, 1, (3, n)))
    assert all(np.linalg.eigvalsh(a[: n - 1, : n - 1])[0] > 0 for a in numeric.a)   # the rest is positive definite


# ---------------------------------------------------------------------------
# Floats: symengine and casadi, and Pinocchio's crba
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_symengine_and_casadi_agree_with_newton_euler_on_puma560(backend):
    robot = get_robot("puma560")
    q = np.random.default_rng(7).uniform(-2, 2, (3, robot.dof))
    x, checks = reduction.float_reduction(crba.Method().form(robot, backend), q)
    y = reduction.float_canonical(get_method("newton_euler").form(robot, "sympy"), q)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    for name in ("a", "gamma", "Q"):
        assert relative_difference(getattr(x, name), getattr(y, name)) < 1e-12, name


def test_mass_matrix_gravity_bias_and_coriolis_matrix_equal_pinocchio_on_iiwa():
    import pinocchio as pin
    from pinocchio_reference import mass_matrix_and_gravity, pinocchio_model, random_configurations

    robot = get_robot("iiwa")
    model = pinocchio_model(robot)
    formed = crba.Method().form(robot, "casadi")
    b, n = formed.backend, robot.dof
    exprs = [formed.metric_tensor[al][g] for al in range(n) for g in range(n)]
    exprs += [-Q for Q in formed.generalized_forces] + list(formed.intermediates["bias"])
    graph = b.graph(exprs)
    C_graph = b.graph([e for row in formed.coriolis_matrix for e in row])
    rng = np.random.default_rng(9)
    for q in random_configurations(robot, 4, seed=1):
        qd = rng.uniform(-2, 2, n)
        values = {**{f"q{k + 1}": float(q[k]) for k in range(n)}, **{f"dq{k + 1}": float(qd[k]) for k in range(n)}}
        out = np.array([float(v) for v in graph.evaluate(values)])
        M, g = mass_matrix_and_gravity(model, q)
        assert relative_difference(out[: n * n].reshape(n, n).T, M) < 1e-12           # M[γ][α] = a_αγ
        assert relative_difference(out[n * n: n * n + n], g) < 1e-12
        bias = pin.nonLinearEffects(model, model.createData(), np.asarray(q, dtype=float), qd)   # C q̇ + g
        assert relative_difference(out[n * n + n:], bias) < 1e-12
        C = np.array([[float(v) for v in C_graph.evaluate(values)]]).reshape(n, n)             # C[γ][α]
        assert relative_difference(C, pin.computeCoriolisMatrix(model, model.createData(), np.asarray(q, dtype=float),
                                                                qd)) < 1e-12


# ---------------------------------------------------------------------------
# A wrong twin must fail; the docstring's example runs
# ---------------------------------------------------------------------------


def _without_moment_arm(s, joint, n, f):
    """The column climbs without the moment of its force about the parent's origin (``p × R f`` dropped)."""
    return s.apply(joint.R, n), s.apply(joint.R, f)


def _without_parallel_axes(s, inertia, joint):
    """The child's inertia rotated into the parent's frame but not moved to its origin."""
    RI = tuple(s.apply_T(inertia.rotational, row) for row in joint.R)
    return crba.Inertia(inertia.mass, s.apply(joint.R, inertia.first_moment),
                        crba.symmetric(lambda k, l: s.dot(RI[k], joint.R[l])))


@pytest.mark.parametrize("defect, wrong", [("to_parent", _without_moment_arm), ("in_parent", _without_parallel_axes)])
def test_a_broken_twin_fails(monkeypatch, defect, wrong):
    robot = spatial_chain().exact()
    points = reduction.exact_points(robot, 1, seed=2)
    y = reduction.reduce_formed(get_method("newton_euler").form(robot, "sympy"), points)
    monkeypatch.setattr(crba, defect, wrong)
    x = reduction.reduce_formed(crba.Method().form(robot, "sympy"), points)
    agreement = reduction.agreement(x, y, points)
    assert not agreement["equal"] and agreement["detail"].startswith("a_")
    assert not x.ok                                       # Γ read off E is no longer the Christoffel symbols of a
    assert not next(c for c in x.checks if c.name.startswith("Γ = Christoffel")).ok


def test_the_docstring_example_runs_and_the_plugin_describes_itself():
    assert doctest.testmod(crba).failed == 0
    assert crba.Method().describe() == {"name": "crba", "title": crba.Method.title,
                                        "backends": ["sympy", "symengine", "casadi"],
                                        "equations": ["10.8", "10.9", "10.10", "10.40"], "own_routes": ["mhg"]}


def test_a_parametric_robot_keeps_its_symbols():
    formed = crba.Method().form(get_robot("planar_2r"), "sympy")
    free = set().union(*(sp.sympify(e).free_symbols for row in formed.metric_tensor for e in row))
    assert {"m2", "l1", "lc2"} <= {str(s) for s in free} and "q1" not in {str(s) for s in free}
