"""A method's own route to M, h, g (the ``mhg`` target): Newton–Euler's n + 2 passes (Walker & Orin's first method)
and the composite rigid bodies' ``M = aᵀ``, ``h`` without gravity, ``g = −Q`` equal exactly what the harness reads
off the same method's equations, on every backend, for open chains, trees, prismatic joints, cut loops, couplings
and floating bases; the bench cell of the target uses the route; and a route that forms a wrong term fails
``verify`` with the entry named."""

from __future__ import annotations

import numpy as np
import pytest
from constrained_robots import coupled_chain
from handmade_robots import branching_tree, spatial_chain

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.verify import verify
from eombench.benchmarks.runner.bench_cell import form_cell
from eombench.methods.base import MHG
from eombench.methods.builtin import newton_euler
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

ROBOTS = {
    "planar_2r": lambda: get_robot("planar_2r"),          # parametric: the parameters are symbols
    "stanford": lambda: get_robot("stanford"),            # a prismatic joint
    "spatial_chain": spatial_chain,                       # general axes
    "branching_tree": branching_tree,                     # a fork
    "fourbar": lambda: get_robot("fourbar"),              # (10.40) a cut loop
    "coupled_chain": coupled_chain,                       # (10.40) joint couplings
    "chain:2+floating": lambda: get_robot("chain:2+floating"),
}


def _route_against_reduction(method: str, robot, backend: str) -> reduction.Check:
    exact = robot.exact()
    points = reduction.exact_points(exact, 2, seed=3)
    reduced = reduction.reduce_formed(get_method(method).form(exact, backend), points)
    assert reduced.ok, [c for c in reduced.checks if not c.ok]
    routed = get_method(method).form(exact, backend, target="mhg")
    assert routed.mhg is not None
    return reduction.own_mhg_check(routed, points, exact.dof, reduced.canonical, np.random.default_rng(1))


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("method", ["newton_euler", "crba"])
def test_the_own_route_to_m_h_g_equals_the_read_off_of_the_methods_equations(method, robot):
    check = _route_against_reduction(method, ROBOTS[robot](), "sympy")
    assert check.ok, check.detail


@pytest.mark.parametrize("backend", ["symengine", "casadi"])
@pytest.mark.parametrize("method", ["newton_euler", "crba"])
def test_the_own_route_holds_on_every_backend(method, backend):
    for name in ("spatial_chain", "fourbar"):
        robot = ROBOTS[name]()
        if backend == "casadi":                  # no exact arithmetic: the route against the read-off in float64
            numeric = robot.numeric()
            routed = get_method(method).form(numeric, backend, target="mhg")
            formed = get_method(method).form(numeric, backend)
            q = np.random.default_rng(2).uniform(-1.5, 1.5, (3, numeric.dof))
            read_off = reduction.float_canonical(formed, q)
            graph = routed.backend.graph([e for row in routed.mhg.M for e in row] + list(routed.mhg.h)
                                         + list(routed.mhg.g))
            qd = np.random.default_rng(3).uniform(-1.5, 1.5, (3, numeric.dof))
            columns = {f"q{i + 1}": q[:, i] for i in range(numeric.dof)} | \
                {f"dq{i + 1}": qd[:, i] for i in range(numeric.dof)}
            out = np.array([np.broadcast_to(np.asarray(v, dtype=float), (3,))
                            for v in graph.evaluate(columns, "float")]).T
            n = numeric.dof
            M, h, g = out[:, :n * n].reshape(3, n, n), out[:, n * n:n * n + n], out[:, n * n + n:]
            assert np.allclose(M, np.transpose(read_off.a, (0, 2, 1)), rtol=1e-12, atol=1e-12)
            assert np.allclose(h, np.einsum("sabg,sa,sb->sg", read_off.gamma, qd, qd), rtol=1e-11, atol=1e-11)
            assert np.allclose(g, -read_off.Q, rtol=1e-12, atol=1e-12)
        else:
            check = _route_against_reduction(method, robot, backend)
            assert check.ok, check.detail


def test_the_mhg_cell_forms_by_the_route_and_the_other_targets_by_the_equations():
    spec = {"robot": "puma560", "method": "newton_euler", "backend": "symengine", "target": "mhg"}
    cell = form_cell(spec)
    assert "M columns (α)" in cell.formed.intermediates and cell.form is cell.formed.mhg
    cell = form_cell({**spec, "target": "tau"})
    assert cell.formed.mhg is None and "tau" in cell.formed.intermediates
    crba = form_cell({**spec, "method": "crba"})
    assert crba.form is crba.formed.mhg and crba.formed.mhg.g == [-e for e in crba.formed.generalized_forces]
    assert get_method("newton_euler").describe()["own_routes"] == ["mhg", "regressor"]
    assert get_method("lagrange").own_routes == ()


class _WrongRoute(newton_euler.Method):
    """Newton–Euler whose route forms M[1,1] one unit too large (0-based [0][0])."""

    name = "newton_euler_wrong_route"

    def _form_for(self, robot, backend, target):
        formed = super()._form_for(robot, backend, target)
        M = [list(row) for row in formed.mhg.M]
        M[0][0] = M[0][0] + backend.constant(1)
        formed.mhg = MHG(M, formed.mhg.h, formed.mhg.g)
        return formed


def test_a_route_that_forms_a_wrong_term_fails_with_the_entry_named():
    robot = get_robot("double_pendulum").exact()
    points = reduction.exact_points(robot, 2, seed=3)
    reduced = reduction.reduce_formed(_WrongRoute().form(robot, "sympy"), points)
    routed = _WrongRoute().form(robot, "sympy", target="mhg")
    check = reduction.own_mhg_check(routed, points, robot.dof, reduced.canonical, np.random.default_rng(1))
    assert not check.ok and check.detail.startswith("M[0,0]")


def test_verify_checks_each_methods_route():
    report = verify(get_robot("double_pendulum"), ["newton_euler", "crba"], states=2)
    routes = [c for c in report["identities"] if "M, h, g" in c["name"]]
    assert {c["method"] for c in routes} == {"newton_euler", "crba"} and all(c["ok"] for c in routes)
