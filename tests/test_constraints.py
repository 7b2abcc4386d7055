"""Constrained systems, form (10.40): every method's multiplier term, the harness's checks of it, the
constrained dynamics against Pinocchio and MuJoCo, and the physical identities.

One mechanism per kind of constraint (:mod:`constrained_robots`: polynomial and linear joint couplings, a
spatial loop closure, a spatial weld, a tilted planar loop) and the catalogue's planar mechanisms.  The
exact checks run on the exact robot (rational parameters) with the symengine backend where sympy would
take long; sympy's own exact results are compared on the catalogue mechanisms.
"""

from __future__ import annotations

import constrained_robots
import numpy as np
import pytest
from plugins.wrong_methods import FlippedReaction

from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness import constrained, reduction
from eombench.benchmarks.harness.compare import relative_difference
from eombench.methods.registry import get_method
from eombench.robots.assembly import constraint_functions, constraint_graph, numerics
from eombench.robots.catalogue import get_robot
from eombench.robots.constraints import row_labels

METHODS = ("general_laws", "dalembert", "lagrange", "newton_euler")
MECHANISMS = {name: getattr(constrained_robots, name) for name in
              ("coupled_chain", "spatial_loop", "welded_chains", "tilted_fourbar")}
_BUILT: dict = {}


def mechanism(name: str):
    if name not in _BUILT:
        _BUILT[name] = get_robot(name) if name in ("fourbar", "slider_crank", "five_bar") else MECHANISMS[name]()
    return _BUILT[name]


def _reduce_all(robot, backend: str):
    points = reduction.exact_points(robot, 2, 0)
    reductions = {m: reduction.reduce_formed(get_method(m).form(robot.exact(), backend), points) for m in METHODS}
    return points, reductions


@pytest.mark.parametrize("name,backend", [("coupled_chain", "sympy"), ("spatial_loop", "symengine"),
                                          ("welded_chains", "symengine"), ("tilted_fourbar", "sympy"),
                                          ("fourbar", "sympy"), ("slider_crank", "sympy"), ("five_bar", "sympy")])
def test_every_method_forms_10_40_with_the_multiplier_terms_of_the_harness_and_they_agree_exactly(name, backend):
    """Each method's own route (Lagrangian, projection on T and Ω, virtual work, recursion) gives
    ∂E/∂λ = −∂f/∂q with f from the harness's own kinematics, exactly, and the same a, Γ, Q."""
    robot = mechanism(name)
    points, reductions = _reduce_all(robot, backend)
    for method, reduced in reductions.items():
        failed = [f"{c.name}: {c.detail}" for c in reduced.checks if not c.ok]
        assert not failed, (method, failed)
        names = {c.name for c in reduced.checks}
        assert reduction.MULTIPLIER_CHECK in names and "affine in λ (∂²E/∂λ² = 0)" in names
    for x in METHODS[1:]:
        pair = reduction.agreement(reductions[METHODS[0]], reductions[x], points)
        assert pair["equal"], pair["detail"]


def test_a_flipped_reaction_is_caught_by_the_multiplier_check_and_named():
    robot = mechanism("fourbar")
    points = reduction.exact_points(robot, 2, 0)
    reduced = reduction.reduce_formed(FlippedReaction().form(robot.exact()), points)
    failed = {c.name: c.detail for c in reduced.checks if not c.ok}
    assert set(failed) == {reduction.MULTIPLIER_CHECK}               # a, Γ, Q and the structure are untouched
    assert "∂E_1/∂λ_1 (cut.x)" in failed[reduction.MULTIPLIER_CHECK]


def test_a_method_that_ignores_the_constraints_fails_the_multiplier_check():
    """The open tree's equations (λ never enters) of a constrained robot are not (10.40)."""
    from dataclasses import replace

    robot = mechanism("coupled_chain")
    tree = replace(robot, constraints=())
    formed = get_method("newton_euler").form(tree.exact())
    formed = replace(formed, robot=robot.exact())                     # checked as if it were the coupled robot
    reduced = reduction.reduce_formed(formed, reduction.exact_points(robot, 1, 0))
    assert {c.name for c in reduced.checks if not c.ok} == {reduction.MULTIPLIER_CHECK}


def test_float_reduction_checks_the_multiplier_terms_on_casadi():
    robot = mechanism("welded_chains")
    states = constrained.consistent_states(robot, 2, 0)
    q = np.array([s.q for s in states])
    for method in METHODS:
        _, checks = reduction.float_reduction(get_method(method).form(robot, "casadi"), q)
        assert all(c.ok for c in checks), [(c.name, c.detail) for c in checks if not c.ok]
        assert reduction.MULTIPLIER_CHECK in {c.name for c in checks}


def test_redundant_rows_are_dropped_exactly():
    """A planar loop as a point coincidence: the out-of-plane row vanishes identically and is dropped; in a
    tilted plane no row vanishes, and still exactly one of the three is dropped (rank 2)."""
    assert mechanism("fourbar").constraints[0].rows == (0, 1)
    tilted = mechanism("tilted_fourbar")
    assert len(tilted.constraints[0].rows) == 2 and tilted.mobility == 1
    f = constraint_functions(tilted.numeric() if tilted.is_parametric else tilted, all_rows=True)
    assert all(e != 0 for e in f)                                     # no identically zero row to drop
    welded = mechanism("welded_chains")
    assert welded.constraints[0].rows == (0, 1, 2, 3, 4, 5) and welded.mobility == 2


@pytest.mark.parametrize("name", ["coupled_chain", "spatial_loop", "welded_chains", "fourbar", "slider_crank",
                                  "five_bar"])
def test_consistent_states_are_on_the_manifold_with_admissible_rates(name):
    robot = mechanism(name)
    N = numerics(robot.numeric() if robot.is_parametric else robot)
    for s in constrained.consistent_states(robot, 4, 3):
        assert np.max(np.abs(N.f(s.q))) < 1e-13
        assert np.max(np.abs(N.J(s.q) @ s.qd)) < 1e-12 * max(1.0, np.max(np.abs(s.qd)))


def _newton_euler_dynamics(robot, states):
    formed = get_method("newton_euler").form(robot, "symengine")
    return constrained.method_dynamics(formed.backend.graph(formed.residuals), robot, states)


@pytest.mark.parametrize("name", ["coupled_chain", "spatial_loop", "welded_chains", "fourbar", "slider_crank",
                                  "five_bar"])
def test_kkt_dynamics_agree_with_pinocchio_to_1e_9(name):
    """Pinocchio's own constraint models (loops, welds) or its KKT dynamics with the same J (couplings)."""
    robot = mechanism(name)
    numeric = robot.numeric() if robot.is_parametric else robot
    states = constrained.consistent_states(numeric, 4, 1)
    qdd, lam, _ = _newton_euler_dynamics(numeric, states)
    N = numerics(numeric)
    with get_engine("pinocchio")(numeric) as engine:
        for k, s in enumerate(states):
            theirs = engine.constrained_dynamics(s.q, s.qd, s.tau)
            assert relative_difference(qdd[k], theirs.qdd) <= 1e-9
            assert relative_difference(lam[k], constrained.multipliers_from_reaction(N.J(s.q), theirs.reaction)) <= 1e-9


@pytest.mark.parametrize("name", ["spatial_loop", "welded_chains", "fourbar", "five_bar"])
def test_kkt_dynamics_agree_with_mujoco_within_its_soft_constraints(name):
    from eombench.benchmarks.harness.verify import MUJOCO_CONSTRAINED_TOL

    robot = mechanism(name)
    numeric = robot.numeric() if robot.is_parametric else robot
    states = constrained.consistent_states(numeric, 3, 2)
    qdd, _, _ = _newton_euler_dynamics(numeric, states)
    with get_engine("mujoco")(numeric) as engine:
        worst = max(relative_difference(qdd[k], engine.constrained_dynamics(s.q, s.qd, s.tau).qdd)
                    for k, s in enumerate(states))
    assert 0 < worst <= MUJOCO_CONSTRAINED_TOL      # soft: never exact, and within the stated tolerance


def test_mujoco_leaves_out_the_curvature_of_a_nonlinear_coupling():
    """MuJoCo's joint equality omits p''(q_i) q̇_i²: at rest it agrees, in motion it does not (which is
    why verify compares it at rest for nonlinear couplings)."""
    robot = mechanism("coupled_chain")
    states = constrained.consistent_states(robot, 3, 0)
    rest = [constrained.ConsistentState(s.q, 0 * s.qd, s.tau) for s in states]
    with get_engine("mujoco")(robot) as engine:
        moving = max(relative_difference(a, engine.constrained_dynamics(s.q, s.qd, s.tau).qdd)
                     for a, s in zip(_newton_euler_dynamics(robot, states)[0], states))
        still = max(relative_difference(a, engine.constrained_dynamics(s.q, s.qd, s.tau).qdd)
                    for a, s in zip(_newton_euler_dynamics(robot, rest)[0], rest))
    assert still <= 1e-2 < moving


@pytest.mark.parametrize("name", ["coupled_chain", "spatial_loop", "fourbar", "slider_crank"])
def test_reactions_do_no_work_and_the_reduced_form_is_again_10_9(name):
    robot = mechanism(name)
    numeric = robot.numeric() if robot.is_parametric else robot
    states = constrained.consistent_states(numeric, 3, 4)
    formed = get_method("lagrange").form(numeric, "symengine")
    qdd, _, terms = constrained.method_dynamics(formed.backend.graph(formed.residuals), numeric, states)
    checks = [constrained.reactions_do_no_work("lagrange", numeric, states, qdd, terms)]
    checks += constrained.reduced_form_checks("lagrange", numeric, lambda qs: reduction.float_canonical(formed, qs),
                                              states)
    assert all(c.ok for c in checks), [(c.name, c.detail) for c in checks if not c.ok]


def test_the_reduced_christoffel_check_can_fail():
    """Γ* against the Christoffel symbols of a*: a result with Γ doubled (a, Q kept) fails it."""
    robot = mechanism("fourbar").numeric()
    states = constrained.consistent_states(robot, 2, 0)
    formed = get_method("newton_euler").form(robot, "symengine")

    def doubled(qs):
        values = reduction.float_canonical(formed, qs)
        return reduction.Canonical(values.a, 2 * values.gamma, values.Q)

    checks = {c.name: c for c in constrained.reduced_form_checks("newton_euler", robot, doubled, states)}
    assert not checks["reduced Γ* = Christoffel symbols of a*"].ok


@pytest.mark.parametrize("name", [*MECHANISMS, "fourbar", "slider_crank", "five_bar"])
def test_the_constraint_graph_built_in_symengine_gives_the_harness_rows_in_sympy(name):
    """Every row, kept or dropped, at random states: the fast graph is the same ``f`` as the sympy rows."""
    import sympy as sp

    robot = mechanism(name)
    numeric = robot.numeric() if robot.is_parametric else robot
    q = np.random.default_rng(11).uniform(-2.0, 2.0, (5, numeric.dof))
    symbols = sp.symbols(f"q1:{numeric.dof + 1}")
    rows = sp.lambdify([symbols], constraint_functions(numeric, symbols, all_rows=True), "numpy")
    graph = constraint_graph(numeric, all_rows=True)
    def stacked(values):                         # a row that is a constant (a planar loop's z) is a scalar
        return np.array([np.broadcast_to(np.asarray(v, dtype=float), (len(q),)) for v in values])

    got = stacked(graph.evaluate({f"q{k + 1}": q[:, k] for k in range(numeric.dof)}))
    want = stacked(rows(q.T))
    assert got.shape == want.shape == (sum(c.size for c in numeric.constraints), len(q))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_a_loop_of_two_ten_joint_chains_is_prepared_and_its_energy_is_the_harness_kinematics():
    """Long chains: the rows are found, the loop closes, and the potential energy (built in SymEngine)
    equals one summed from the sympy placements."""
    import sympy as sp

    from eombench.robots.assembly import link_placements

    robot = constrained_robots.spatial_loop(joints_per_chain=10)
    assert robot.dof == 20 and robot.constraint_rows == 3
    assert np.max(np.abs(numerics(robot).f(np.array(robot.assembly)))) < 1e-11
    q = np.random.default_rng(3).uniform(-1.0, 1.0, robot.dof)
    frames = link_placements(robot, [sp.Float(x, 17) for x in q])
    g = sp.Matrix(robot.gravity)
    want = -sum(float(link.mass) * float((g.T * (p + R * sp.Matrix(link.com)))[0])
                for link, (R, p) in zip(robot.links[1:], frames[1:]))
    assert constrained.potential_energy(robot)(q) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("name", ["fourbar", "welded_chains"])
def test_a_motion_under_gravity_keeps_energy_and_constraints(name):
    robot = mechanism(name)
    numeric = robot.numeric() if robot.is_parametric else robot
    formed = get_method("newton_euler").form(numeric, "symengine")
    state = constrained.consistent_states(numeric, 1, 5)[0]
    motion = constrained.simulate(formed.backend.graph(formed.residuals), numeric, state, seconds=0.3, frames=5)
    assert motion.q.shape == (5, numeric.dof)
    assert np.ptp(motion.q[:, 0]) > 1e-3                            # it moved
    assert all(c.ok for c in constrained.motion_checks(name, motion))


def test_multiplier_labels_follow_the_kept_rows():
    assert row_labels(mechanism("fourbar")) == ["cut.x", "cut.y"]
    assert row_labels(mechanism("coupled_chain")) == ["gear", "rack"]
    assert row_labels(mechanism("welded_chains")) == ["tips.x", "tips.y", "tips.z", "tips.rx", "tips.ry", "tips.rz"]


def test_verify_refutes_a_flipped_reaction_twice(monkeypatch):
    """The exact multiplier check names it, and its own (10.40) — KKT with its own multiplier terms — gives
    accelerations and multipliers that Pinocchio refutes."""
    from plugins import use_entry_points

    from eombench.benchmarks.harness.verify import failures, verify

    use_entry_points(monkeypatch, flipped_reaction="plugins.wrong_methods:FlippedReaction")
    report = verify(get_robot("fourbar"), ["newton_euler", "flipped_reaction"], states=3, exact_states=1)
    assert not report["ok"]
    text = "\n".join(failures(report))
    assert "method 'flipped_reaction': multiplier terms are −λ_ν ∂f^ν/∂q^γ (10.40) fails" in text
    assert "method 'flipped_reaction' and pinocchio differ" in text
    assert "method 'newton_euler' and pinocchio differ" not in text
