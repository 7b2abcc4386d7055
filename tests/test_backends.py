"""The three symbolic backends and the peers: same a, Γ, Q as sympy, the same operation counts for
the same expression, and limitations said plainly."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from handmade_robots import spatial_chain

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.canonical import canonical_form
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.peers import get_peer
from eombench.benchmarks.runner.bench_cell import evaluate_form
from eombench.graph import dag
from eombench.methods.algebra import BackendLimitation
from eombench.methods.backends import BACKENDS, get_backend
from eombench.methods.registry import get_method, method_names
from eombench.robots.catalogue import get_robot

ROBOTS = {"planar_2r": lambda: get_robot("planar_2r"), "spatial_rpr": spatial_chain}
Q_STATES = np.random.default_rng(4).uniform(-2, 2, (3, 3))


def _values(robot, method, backend):
    form = canonical_form(get_method(method).form(robot, backend))
    return evaluate_form(form, Q_STATES[:, :robot.dof])


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("method", method_names())
@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_every_backend_forms_the_canonical_form_sympy_forms(robot_name, method, backend):
    robot = ROBOTS[robot_name]().numeric()
    ours, reference = _values(robot, method, backend), _values(robot, method, "sympy")
    for name in ("a", "gamma", "Q"):
        assert relative_difference(getattr(ours, name), getattr(reference, name)) < 1e-12, name


@pytest.mark.parametrize("method", method_names())
def test_symengine_is_exact_its_reduction_equals_sympys_exactly(method):
    robot = spatial_chain().exact()
    points = reduction.exact_points(robot, 2, seed=1)
    x = reduction.reduce_formed(get_method(method).form(robot, "symengine"), points)
    y = reduction.reduce_formed(get_method(method).form(robot, "sympy"), points)
    assert x.ok, [c for c in x.checks if not c.ok]
    assert reduction.agreement(x, y, points)["equal"]


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_a_backend_that_cannot_simplify_says_so(backend):
    b = get_backend(backend)
    q = b.symbols("q", 1)[0]
    with pytest.raises(BackendLimitation, match=backend):
        b.simplify(b.sin(q) ** 2 + b.cos(q) ** 2)


def _same_expression(b):
    """x y + sin x cos y − 2x; s = sin(x y) used by two outputs, s + x and s·y; −x; x − y."""
    x, y = b.symbols("x", 2)
    s = b.sin(x * y)
    return [x * y + b.sin(x) * b.cos(y) - 2 * x, s + x, s * y, -x, x - y]


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_operation_counts_are_the_same_for_the_same_expression_on_every_backend(backend):
    b = get_backend(backend)
    # by hand: x·y, sin·cos, 2·x (the −1 of the subtraction is a sign), 2 adds, 2 trig = 7;
    # s + x and s·y: 3 each written out, and x·y, sin, +, · = 4 after CSE (x·y is shared with the first);
    # −x: 0; x − y: 1 add
    assert [dag.count_operations(b.graph([e])) for e in _same_expression(b)] == [(7, 7), (3, 3), (3, 3), (0, 0), (1, 1)]
    assert dag.count_operations(b.graph(_same_expression(b))) == (14, 7 + 3 + 0 + 1)


def test_counts_differ_where_a_backend_rewrites_the_expression():
    """sympy writes (sin(x)·y)² as sin(x)²·y² (two powers and a product), CasADi keeps s·s:
    the counts measure what each backend built."""
    counts = {}
    for name in ("sympy", "casadi"):
        b = get_backend(name)
        x, y = b.symbols("x", 2)
        s = b.sin(x) * y
        counts[name] = dag.count_operations(b.graph([s * s]))
    assert counts == {"sympy": (4, 4), "casadi": (3, 3)}


def test_a_casadi_structural_zero_is_an_entry_of_its_graph():
    b = get_backend("casadi")
    x, y = b.symbols("x", 2)
    J = b.jacobian([x * x, y], [x, y])     # J[0][1] and J[1][0] are structural zeros
    out = b.graph([J[0][0], J[0][1], J[1][0], J[1][1]]).evaluate({"x1": 3.0, "x2": 5.0})
    assert [float(v) for v in out] == [6.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_parametric_robot_parameters_become_backend_symbols(backend):
    robot = get_robot("planar_2r")                         # symbols m1, l1, ... with defaults
    formed = get_method("newton_euler").form(robot, backend)
    names = formed.backend.graph(formed.residuals).symbol_names()
    by_sympy = get_backend("sympy").graph(get_method("newton_euler").form(robot, "sympy").residuals).symbol_names()
    assert names == by_sympy and {"m1", "m2", "l1"} <= names
    numeric = reduction.float_canonical(formed, Q_STATES[:, :2])
    reference = reduction.float_canonical(get_method("newton_euler").form(robot.numeric(), "sympy"), Q_STATES[:, :2])
    assert relative_difference(numeric.a, reference.a) < 1e-12


# ---------------------------------------------------------------------------
# Peers: sympy.physics.mechanics from the same model, through the same exact reduction
# ---------------------------------------------------------------------------


def _peer_agrees_exactly(peer: str, robot) -> None:
    points = reduction.exact_points(robot, 1, seed=2)
    x = reduction.reduce_formed(get_peer(peer).form(robot), points)
    y = reduction.reduce_formed(get_method("newton_euler").form(robot, "sympy"), points)
    assert x.ok, [c for c in x.checks if not c.ok]
    assert reduction.agreement(x, y, points)["equal"]


@pytest.mark.parametrize("peer", ["sympy_kane", "sympy_lagrange"])      # exact rationals: the sympy peers
def test_peers_reduce_to_form_10_9_and_equal_newton_euler_exactly_on_planar_2r(peer):
    _peer_agrees_exactly(peer, get_robot("planar_2r").exact())


@pytest.mark.slow
def test_kane_with_a_prismatic_joint_equals_newton_euler_exactly():       # ~40 s
    _peer_agrees_exactly("sympy_kane", spatial_chain().exact())      # revolute-prismatic-revolute, general axes


@pytest.mark.parametrize("peer", ["sympy_kane", pytest.param("sympy_lagrange", marks=pytest.mark.slow)])  # ~2 min
def test_peers_on_a_tree_with_a_prismatic_joint_agree_in_float(peer):
    from handmade_robots import random_tree

    from eombench.robots.model import PRISMATIC, REVOLUTE

    robot = random_tree([0, 1, 1], [REVOLUTE, PRISMATIC, REVOLUTE], seed=8, name="fork_rpr")
    q = Q_STATES[:, :3]
    x, checks = reduction.float_reduction(get_peer(peer).form(robot), q)
    y = reduction.float_canonical(get_method("newton_euler").form(robot, "casadi"), q)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    for name in ("a", "gamma", "Q"):
        assert relative_difference(getattr(x, name), getattr(y, name)) < 1e-12, name


@pytest.mark.slow
def test_lagrange_peer_with_a_prismatic_joint_equals_newton_euler_exactly():
    _peer_agrees_exactly("sympy_lagrange", spatial_chain().exact())   # ~6 min: sympy with long exact rationals


def test_a_peer_on_another_backend_is_an_error_that_says_why():
    with pytest.raises(ValueError, match="sympy only"):
        get_peer("sympy_kane").form(get_robot("planar_2r").numeric(), "casadi")


def test_peer_residuals_use_the_method_symbols_and_time_only_m_and_forcing():
    formed = get_peer("sympy_kane").form(get_robot("planar_2r").numeric())
    free = {str(s) for s in set().union(*(sp.sympify(e).free_symbols for e in formed.residuals))}
    assert {"q2", "dq1", "dq2", "ddq1", "ddq2", "tau1", "tau2"} <= free <= {"q1", "q2", "dq1", "dq2", "ddq1", "ddq2",
                                                                           "tau1", "tau2"}
    assert not any(e.atoms(sp.Function) - e.atoms(sp.sin, sp.cos) for e in map(sp.sympify, formed.residuals))
    assert 0 < formed.seconds


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
def test_derive_prints_the_canonical_form_formed_on_another_backend(backend):
    from typer.testing import CliRunner

    from eombench.benchmarks.cli.app import app

    result = CliRunner().invoke(app, ["derive", "planar_2r", "--method", "newton_euler", "--backend", backend])
    assert result.exit_code == 0, result.output
    assert "a_11 = " in result.output and "Q_2 = " in result.output
    refused = CliRunner().invoke(app, ["derive", "planar_2r", "--method", "newton_euler", "--backend", backend,
                                       "--simplify"])
    assert refused.exit_code == 2 and f"the {backend} backend cannot simplify" in refused.output


@pytest.mark.parametrize("name", BACKENDS)
def test_a_float_of_integer_value_is_folded_like_the_integer(name):
    """A URDF writes its axes and rotations in floats: ``1.0·x`` must be ``x`` and ``0.0·x`` zero on every
    backend (sympy and SymEngine keep a float factor ``1.0`` as a node of its own), other floats stay."""
    b = get_backend(name)
    x, y = b.symbols("x", 2)
    assert b.count_ops([b.constant(1.0) * x + b.constant(0.0) * y])[1] == 0
    assert b.count_ops([b.constant(-1.0) * x + y])[1] == 1
    assert b.count_ops([b.constant(0.5) * x])[1] == 1
    c = b.cos(x)
    assert b.count_ops([c + (1 - c) * b.constant(1.0)]) == b.count_ops([c + (1 - c) * b.constant(1)])

