"""The reduction harness (``benchmarks/harness/reduction.py``) and the expression graphs under it
(``core/graph/dag.py``).

The harness must *reject* residuals that are not of form (10.9), naming the
property, the residual and the state; read ``a``, ``Γ^s``, ``Q`` off the
residuals exactly; and test the identities (a symmetric, Γ the Christoffel
symbols of a, ``Ṁ − 2C`` skew).  Residuals are built by hand: the Newton–Euler
residuals of a small robot plus one known defect, so every expectation below
follows from the defect alone (e.g. ``E(2w) − 2E(w) + E(0) = 2 w₁²`` for an
added ``q̈₁²``), never from an output of the code under test.  Independent
sources: the textbook equations of the planar elbow arm (``textbook_2r``), a
Cartesian gantry whose ``a``, ``Γ``, ``Q`` are read off by inspection, and
sympy's own ``subs``/``diff`` for the graph evaluator.
"""

from __future__ import annotations

import dataclasses
import math
import re
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from plugins.wrong_methods import FlippedGravity
from textbook_2r import planar_2r_textbook

from eombench.benchmarks.harness import reduction
from eombench.graph import dag, sympy_reader
from eombench.methods.backends import SympyBackend
from eombench.methods.builtin.newton_euler import Method as NewtonEuler
from eombench.robots.catalogue import get_robot
from eombench.robots.model import PRISMATIC, Joint, Link, Robot, validate

# The structural tests of form (10.9), by the start of their names.
AFFINE = "affine in q̈"
NO_QD_QDD = "no q̇·q̈ terms"
NO_LINEAR = "no term linear in q̇"
QUADRATIC = "quadratic in q̇"
DRIVES = "drives enter as −τ"
REBUILDS = "form (10.9) rebuilds E"
STRUCTURE = (AFFINE, NO_QD_QDD, NO_LINEAR, QUADRATIC, DRIVES, REBUILDS)
SYMMETRIC = "a symmetric"
CHRISTOFFEL = "Γ = Christoffel symbols of a"
SKEW = "Ṁ − 2C skew-symmetric"
OWN_VALUES = "own a, Γ, Q equal the reduction"
EXACTLY_EVALUABLE = "exactly evaluable"

Rational = type(dag.rational_angle(0)[0])   # the exact rationals of the harness (gmpy2.mpq or Fraction)


# ---------------------------------------------------------------------------
# Robots, results, helpers
# ---------------------------------------------------------------------------

def gantry() -> Robot:
    """Three prismatic joints along x, y, z, masses 1, 2, 3, gravity (1, −2, −10).

    By inspection (body ``i`` translates with coordinates ``0..i``):
    ``a = diag(6, 5, 3)``, ``Γ = 0``, ``Q = (6·1, 5·(−2), 3·(−10))``.
    """
    def box(name, mass):
        r = sp.Rational
        return Link(name, mass=mass, com=(r(1, 10), r(-1, 5), r(1, 20)),
                    inertia=((r(1, 10), 0, 0), (0, r(1, 5), 0), (0, 0, r(1, 4))))

    links = (Link("base"), box("carriage", 1), box("bridge", 2), box("head", 3))
    joints = tuple(Joint(f"slide_{axis}", PRISMATIC, k, k + 1, axis=tuple(int(i == k) for i in range(3)))
                   for k, axis in enumerate("xyz"))
    return validate(Robot("gantry", links, joints, gravity=(1, -2, -10)))


@dataclasses.dataclass
class Case:
    formed: object          # Formed
    points: reduction.ExactPoints

    @property
    def x(self):
        return self.formed.coordinates

    def with_extra(self, gamma: int, extra):
        """The formed result with ``extra`` added to residual ``gamma``."""
        residuals = list(self.formed.residuals)
        residuals[gamma] = residuals[gamma] + extra
        return dataclasses.replace(self.formed, residuals=residuals)

    def reduce(self, formed=None, seed: int = 0) -> reduction.Reduction:
        return reduction.reduce_formed(formed or self.formed, self.points, seed)


def newton_euler_case(robot: Robot, states: int = 2, seed: int = 0) -> Case:
    exact = robot.exact()
    return Case(NewtonEuler().form(exact, SympyBackend()), reduction.exact_points(exact, states, seed))


@pytest.fixture(scope="module")
def planar():
    return newton_euler_case(get_robot("planar_2r"))


@pytest.fixture(scope="module")
def gantry_case():
    return newton_euler_case(gantry())


def checks_by_name(result: reduction.Reduction) -> dict[str, reduction.Check]:
    return {c.name: c for c in result.checks}


def check(result: reduction.Reduction, start: str) -> reduction.Check:
    found = [c for c in result.checks if c.name.startswith(start)]
    assert len(found) == 1, f"no single check named '{start}...' in {[c.name for c in result.checks]}"
    return found[0]


def state_named(detail: str) -> int:
    found = re.search(r"at state (\d+) \(q = ", detail)
    assert found, detail
    return int(found.group(1))


def two_values(pattern: str, detail: str) -> tuple[float, float]:
    """The two numbers a detail reports, e.g. ``a_12 = 1.5 but a_21 = 2.5 at ...``."""
    found = re.match(pattern.replace("NUMBER", r"(-?[0-9.]+(?:e[+-]?[0-9]+)?)"), detail)
    assert found, detail
    return float(found.group(1)), float(found.group(2))


def cos_sin(t) -> tuple[Fraction, Fraction]:
    """``cos q`` and ``sin q`` of ``q = 2 atan t`` (tangent half-angle formulas)."""
    t = Fraction(int(t.numerator), int(t.denominator))
    return (1 - t * t) / (1 + t * t), 2 * t / (1 + t * t)


def to_sympy(x) -> sp.Rational:
    return sp.Rational(int(x.numerator), int(x.denominator))


def at_state(expr, robot: Robot, q, points: reduction.ExactPoints, s: int):
    """A sympy expression in ``q`` and the parameters, exactly at exact state ``s`` (by sympy, not by the graph)."""
    replace = {sym: to_sympy(points.parameters[s][str(sym)]) for sym in robot.parameters}
    for i, qi in enumerate(q):
        if points.revolute[i]:
            c, si = cos_sin(points.t[s, i])
            replace[sp.cos(qi)] = sp.Rational(c.numerator, c.denominator)
            replace[sp.sin(qi)] = sp.Rational(si.numerator, si.denominator)
        else:
            replace[qi] = to_sympy(points.t[s, i])
    value = sp.sympify(expr).xreplace(replace)
    assert value.is_Rational, value
    return value


# ---------------------------------------------------------------------------
# 1. The reduction rejects residuals that are not of form (10.9)
# ---------------------------------------------------------------------------

def test_newton_euler_residuals_pass_every_check(planar):
    result = planar.reduce()
    names = [c.name for c in result.checks]
    for start in (*STRUCTURE, SYMMETRIC, CHRISTOFFEL, SKEW):
        assert sum(n.startswith(start) for n in names) == 1, names
    assert [c for c in result.checks if not c.ok] == []
    assert result.ok and result.canonical is not None


# (defect added to E_γ, the checks it must fail, the checks it cannot fail), derived by hand at probes
# w (q̈), v (q̇), u (τ) with no zero component:
#   E(2w) − 2E(w) + E(0),  E(v, w) − E(v) − E(w) + E(0),  E(v) − E(−v),  E(2v) − 4E(v) + 3E(0),  E(u) − E(0) + u.
DEFECTS = {
    "q̈₁² (not affine)": (lambda x: x.qdd[0] ** 2, 1, {AFFINE}, {NO_QD_QDD, NO_LINEAR, QUADRATIC, DRIVES}),
    "q̇₁·q̈₂": (lambda x: x.qd[0] * x.qdd[1], 0, {NO_QD_QDD, REBUILDS}, {AFFINE, NO_LINEAR, QUADRATIC, DRIVES}),
    "q̇₁ (linear)": (lambda x: x.qd[0], 1, {NO_LINEAR, QUADRATIC}, {AFFINE, NO_QD_QDD, DRIVES}),
    "q̇₁³ (cubic)": (lambda x: x.qd[0] ** 3, 0, {NO_LINEAR, QUADRATIC}, {AFFINE, NO_QD_QDD, DRIVES}),
    "+τ instead of −τ": (lambda x: 2 * x.tau[1], 1, {DRIVES, REBUILDS}, {AFFINE, NO_QD_QDD, NO_LINEAR, QUADRATIC}),
    "q̇₁·τ₁ (only the rebuild sees it)": (lambda x: x.qd[0] * x.tau[0], 0, {REBUILDS},
                                          {AFFINE, NO_QD_QDD, NO_LINEAR, QUADRATIC, DRIVES}),
}


@pytest.mark.parametrize("defect", DEFECTS)
def test_a_defect_fails_its_check_naming_the_residual_and_the_state(planar, defect):
    make, gamma, must_fail, cannot_fail = DEFECTS[defect]
    result = planar.reduce(planar.with_extra(gamma, make(planar.x)))
    assert not result.ok
    for start in must_fail:
        failed = check(result, start)
        assert failed.ok is False, start
        assert failed.detail.startswith(f"E_{gamma + 1} at state "), failed.detail
        assert 0 <= state_named(failed.detail) < planar.points.count
    for start in cannot_fail:
        assert check(result, start).ok, (start, check(result, start).detail)


def test_the_message_counts_the_failing_entries(planar):
    """For an added ``q̈₁²`` the affinity test is ``E(2w) − 2E(w) + E(0) = 2 w₁² > 0`` at every state, in
    residual 1 only: so it fails at every state of one of the two residuals."""
    failed = check(planar.reduce(planar.with_extra(1, planar.x.qdd[0] ** 2)), AFFINE)
    quantity = float(re.search(r"the test quantity is (\S+), not 0", failed.detail).group(1))
    assert quantity > 0
    assert f"({planar.points.count} of {2 * planar.points.count} entries fail)" in failed.detail


def test_a_function_of_a_velocity_is_rejected_naming_the_residual(planar):
    result = planar.reduce(planar.with_extra(1, sp.sin(planar.x.qd[0])))
    assert not result.ok
    assert result.canonical is None
    (failed,) = result.checks
    assert failed.name.startswith(EXACTLY_EVALUABLE) and failed.ok is False
    assert failed.detail.startswith("E_2 at state 0 (q = "), failed.detail
    assert "trigonometric" in failed.detail


def test_every_structural_test_sees_its_defect_in_every_coordinate_at_every_probe_seed(gantry_case):
    """The probes are random; a zero component would make a test blind to one coordinate's terms."""
    x, n = gantry_case.x, 3
    for seed in range(12):
        for k in range(n):
            j = (k + 1) % n
            for start, extra in ((AFFINE, x.qdd[k] ** 2), (NO_QD_QDD, x.qd[j] * x.qdd[k]),
                                 (NO_LINEAR, x.qd[k]), (QUADRATIC, x.qd[k] ** 3), (DRIVES, 2 * x.tau[k])):
                failed = check(gantry_case.reduce(gantry_case.with_extra(k, extra), seed=seed), start)
                assert not failed.ok, (seed, k, start)
                assert failed.detail.startswith(f"E_{k + 1} at state "), failed.detail


# ---------------------------------------------------------------------------
# Reading off a, Γ^s, Q, and the method's own a, Γ, Q
# ---------------------------------------------------------------------------

def test_read_off_equals_the_textbook_planar_elbow_arm_exactly(planar):
    canonical = planar.reduce().canonical
    robot, q = planar.formed.robot, planar.x.q
    a, G, Q = planar_2r_textbook(robot, q)
    for s in range(planar.points.count):
        for al in range(2):
            assert to_sympy(canonical.Q[s, al]) == at_state(Q[al], robot, q, planar.points, s)
            for g in range(2):
                assert to_sympy(canonical.a[s, al, g]) == at_state(a[al][g], robot, q, planar.points, s)
                for be in range(2):
                    symmetrized = (G[al][be][g] + G[be][al][g]) / 2
                    assert to_sympy(canonical.gamma[s, al, be, g]) == at_state(symmetrized, robot, q, planar.points, s)


def test_read_off_equals_the_gantry_by_inspection(gantry_case):
    canonical = gantry_case.reduce().canonical
    for s in range(gantry_case.points.count):
        assert [[to_sympy(v) for v in row] for row in canonical.a[s]] == [[6, 0, 0], [0, 5, 0], [0, 0, 3]]
        assert all(v == 0 for v in canonical.gamma[s].ravel())
        assert [to_sympy(v) for v in canonical.Q[s]] == [6, -10, -30]


def with_own(case: Case, a, G, Q):
    return dataclasses.replace(case.formed, metric_tensor=a, christoffel=G, generalized_forces=Q)


def perturbed(nested, index, delta):
    """A deep copy of a nested list with ``delta`` added at ``index``."""
    copy = [perturbed(item, (), 0) if isinstance(item, list) else item for item in nested]
    if index:
        head, *rest = index
        copy[head] = perturbed(copy[head], tuple(rest), delta) if rest else copy[head] + delta
    return copy


def test_own_textbook_values_equal_the_reduction(planar):
    a, G, Q = planar_2r_textbook(planar.formed.robot, planar.x.q)
    formed = with_own(planar, a, G, Q)
    assert formed.forms_canonical
    result = planar.reduce(formed)
    assert check(result, OWN_VALUES).ok, check(result, OWN_VALUES).detail
    assert result.ok


@pytest.mark.parametrize("where, delta_of, entry", [
    ("a", (1, 0), "a_21"),
    ("a", (0, 1), "a_12"),
    ("G", (0, 1, 0), "Γ_12,1"),
    ("G", (1, 1, 1), "Γ_22,2"),
    ("Q", (1,), "Q_2"),
])
def test_a_wrong_own_entry_is_named(planar, where, delta_of, entry):
    own = dict(zip("aGQ", planar_2r_textbook(planar.formed.robot, planar.x.q)))
    own[where] = perturbed(own[where], delta_of, sp.Rational(1, 7) * sp.cos(planar.x.q[0]) + 1)
    failed = check(planar.reduce(with_own(planar, own["a"], own["G"], own["Q"])), OWN_VALUES)
    assert failed.ok is False
    assert failed.detail.startswith(f"{entry} at state "), failed.detail
    assert "its own a, Γ, Q gives" in failed.detail


def test_only_the_symmetric_part_of_the_own_christoffel_symbols_counts(planar):
    a, G, Q = planar_2r_textbook(planar.formed.robot, planar.x.q)
    k = 3 * sp.sin(planar.x.q[1]) + 2
    G = perturbed(perturbed(G, (0, 1, 0), k), (1, 0, 0), -k)     # antisymmetric in (α, β)
    assert check(planar.reduce(with_own(planar, a, G, Q)), OWN_VALUES).ok


def test_forms_canonical_needs_all_three():
    formed = NewtonEuler().form(get_robot("planar_2r").exact())
    assert not formed.forms_canonical
    assert not dataclasses.replace(formed, metric_tensor=[[0]], christoffel=[[[0]]]).forms_canonical


# ---------------------------------------------------------------------------
# 2. Identities
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("spec", ["planar_2r", "chain:3:2", "chain:3:5"])
def test_identities_hold_for_newton_euler(spec):
    case = newton_euler_case(get_robot(spec))
    result = case.reduce()
    for start in (SYMMETRIC, CHRISTOFFEL, SKEW):
        assert check(result, start).ok, (spec, check(result, start).detail)
    assert result.ok


def test_a_velocity_term_that_is_not_christoffel_is_named(planar):
    """``q̇₁ q̇₂ cos q₁`` added to E_1 is still form (10.9) but adds ``cos q₁ / 2`` to Γ^s_12,1 only."""
    x = planar.x
    result = planar.reduce(planar.with_extra(0, x.qd[0] * x.qd[1] * sp.cos(x.q[0])))
    for start in (*STRUCTURE, SYMMETRIC):
        assert check(result, start).ok, start
    failed = check(result, CHRISTOFFEL)
    assert failed.ok is False
    assert failed.detail.startswith("Γ_12,1 = "), failed.detail
    s = state_named(failed.detail)
    found, christoffel = two_values(r"Γ_12,1 = NUMBER but the Christoffel symbol of a is NUMBER at", failed.detail)
    assert found - christoffel == pytest.approx(float(cos_sin(planar.points.t[s, 0])[0]) / 2, abs=1e-12)
    assert check(result, SKEW).ok is False
    assert check(result, SKEW).detail.startswith("(Ṁ − 2C)_")


def test_a_wrong_velocity_term_in_another_equation_is_named(planar):
    x = planar.x
    failed = check(planar.reduce(planar.with_extra(1, x.qd[1] ** 2 * sp.sin(x.q[0]))), CHRISTOFFEL)
    assert failed.detail.startswith("Γ_22,2 = "), failed.detail
    found, christoffel = two_values(r"Γ_22,2 = NUMBER but the Christoffel symbol of a is NUMBER at", failed.detail)
    s = state_named(failed.detail)
    assert found - christoffel == pytest.approx(float(cos_sin(planar.points.t[s, 0])[1]), abs=1e-12)


def test_an_asymmetric_metric_is_named(planar):
    """``(2 + cos q₂) q̈₂`` added to E_1 adds ``2 + cos q₂`` to a_21 (a_αγ = ∂E_γ/∂q̈^α) only."""
    x = planar.x
    failed = check(planar.reduce(planar.with_extra(0, (2 + sp.cos(x.q[1])) * x.qdd[1])), SYMMETRIC)
    assert failed.ok is False
    assert failed.detail.startswith("a_12 = ") and " but a_21 = " in failed.detail, failed.detail
    upper, lower = two_values(r"a_12 = NUMBER but a_21 = NUMBER at", failed.detail)
    s = state_named(failed.detail)
    assert lower - upper == pytest.approx(2 + float(cos_sin(planar.points.t[s, 1])[0]), abs=1e-12)


def test_positive_definiteness_is_checked_in_floats():
    def canonical(a):
        a = np.array([a], dtype=float)
        return reduction.Canonical(a=a, gamma=np.zeros((1, 2, 2, 2)), Q=np.zeros((1, 2)))

    assert reduction.positive_definite("m", canonical([[2.0, 1.0], [1.0, 2.0]])).ok
    failed = reduction.positive_definite("m", canonical([[1.0, 2.0], [2.0, 1.0]]))   # eigenvalues 3, −1
    assert failed.ok is False and failed.detail.startswith("smallest eigenvalue -1 ")


def test_float_read_off_equals_the_textbook(planar):
    robot, q = planar.formed.robot, planar.x.q
    rng = np.random.default_rng(4)
    q_states = rng.uniform(-3, 3, size=(4, 2))
    defaults = {sym: float(v) for sym, v in robot.parameters.items()}
    numeric = reduction.float_canonical(planar.formed, q_states)
    a, G, Q = planar_2r_textbook(robot, q)
    for s, qs in enumerate(q_states):
        values = {**defaults, q[0]: qs[0], q[1]: qs[1]}
        expect_a = np.array([[float(e.subs(values)) for e in row] for row in a])
        expect_Q = np.array([float(e.subs(values)) for e in Q])
        expect_G = np.array([[[float(((G[i][j][k] + G[j][i][k]) / 2).subs(values)) for k in range(2)]
                              for j in range(2)] for i in range(2)])
        np.testing.assert_allclose(numeric.a[s], expect_a, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(numeric.gamma[s], expect_G, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(numeric.Q[s], expect_Q, rtol=1e-13, atol=1e-12)


# ---------------------------------------------------------------------------
# Agreement, exact points
# ---------------------------------------------------------------------------

def test_agreement_of_a_method_with_itself_and_with_a_wrong_twin(planar):
    robot = planar.formed.robot
    honest = planar.reduce()
    again = reduction.reduce_formed(NewtonEuler().form(robot), planar.points)
    same = reduction.agreement(honest, again, planar.points)
    assert (same["a"], same["b"], same["equal"], same["max_rel_error"], same["detail"]) == (
        "newton_euler", "newton_euler", True, 0.0, "")
    wrong = reduction.reduce_formed(FlippedGravity().form(robot), planar.points)
    assert wrong.ok   # still form (10.9), every identity holds: only a comparison finds it
    differ = reduction.agreement(honest, wrong, planar.points)
    assert differ["equal"] is False
    assert differ["detail"].startswith("Q_1 at state "), differ["detail"]
    assert differ["max_rel_error"] == 2.0     # |Q − (−Q)| / |Q|
    mine, theirs = (float(v) for v in re.findall(r"gives (\S+), flipped_gravity (\S+)$", differ["detail"])[0])
    assert mine == -theirs != 0


def test_exact_points_are_seeded_rationals_near_the_defaults():
    robot = get_robot("planar_2r")
    points = reduction.exact_points(robot, 3, seed=5)
    assert points.count == 3 and points.revolute == [True, True]
    assert all(isinstance(t, Rational) and -2 <= t <= 2 for t in points.t.ravel())
    for values in points.parameters:
        assert set(values) == {str(s) for s in robot.parameters}
        for sym, default in robot.parameters.items():
            assert isinstance(values[str(sym)], Rational)
            assert 0.69 * default <= float(values[str(sym)]) <= 1.31 * default
    again = reduction.exact_points(robot, 3, seed=5)
    assert list(again.t.ravel()) == list(points.t.ravel()) and again.parameters == points.parameters
    assert list(reduction.exact_points(robot, 3, seed=6).t.ravel()) != list(points.t.ravel())


def test_a_state_is_described_by_its_coordinates():
    """Revolute: ``q = 2 atan t`` (t = 1: π/2); prismatic: ``q = t``."""
    points = reduction.ExactPoints(np.array([[Rational(1), Rational(-1, 4)]], dtype=object), [True, False], [{}])
    text = points.describe(0)
    assert text.startswith("state 0 (q = [")
    assert [float(v) for v in re.findall(r"-?[0-9]+\.[0-9]*", text)] == pytest.approx([math.pi / 2, -0.25], abs=1e-4)


# ---------------------------------------------------------------------------
# 7. Expression graphs: operation counts, hash-consing, exact evaluation, dual numbers
# ---------------------------------------------------------------------------

x, y, z, q = sp.symbols("x y z q", real=True)


@pytest.mark.parametrize("exprs, counts", [
    # x*y + x*y*z (sympy keeps x*y*z flat): 1 + 2 multiplies, 1 add; nothing shared
    ([x * y + x * y * z], (4, 4)),
    # (x*y + 1)(x*y + 2): x*y written twice; 2 adds, 1 multiply outside
    ([(x * y + 1) * (x * y + 2)], (5, 4)),
    # sin x shared by two outputs
    ([sp.sin(x) * y, sp.sin(x) + y], (4, 3)),
    # repeated squaring: x⁵ = x·(x²)², x⁸ = ((x²)²)², x⁷ = x·x²·(x²)²; x⁻² one square and one division
    ([x ** 5], (3, 3)), ([x ** 8], (3, 3)), ([x ** 7], (4, 4)), ([x ** -2], (2, 2)), ([1 / x], (1, 1)),
    # x − y is x + (−1)·y: a numeric coefficient is a factor, but −1 is a sign; 2x − y is one of each
    ([x - y], (1, 1)), ([-x], (0, 0)), ([2 * x - y], (2, 2)),
    ([x], (0, 0)), ([sp.Integer(3)], (0, 0)),
])
def test_operation_counts_by_hand(exprs, counts):
    assert dag.count_operations(sympy_reader.from_sympy(exprs)) == counts


def test_operation_counts_of_a_nested_product_and_of_unused_nodes():
    b = dag.GraphBuilder()
    ix, iy, iz = (b.node(dag.SYM, value=n) for n in "xyz")
    xy = b.node(dag.MUL, [ix, iy])
    xyz = b.node(dag.MUL, [xy, iz])              # (x*y)*z, as another backend may store it
    total = b.node(dag.ADD, [xy, xyz])
    b.node(dag.SIN, [iz])                         # made, never used by an output
    assert dag.count_operations(b.graph([total])) == (4, 3)
    assert dag.count_operations(b.graph([total, xy])) == (5, 3)


def _counts_by_walking(graph, outputs):
    """A plain reference: the cost of every node reachable from ``outputs`` (a set walk) and of
    the outputs written out as trees (a memoised recursion), by the same per-node rules."""
    reached, stack = set(), list(outputs)
    while stack:
        k = stack.pop()
        if k not in reached:
            reached.add(k)
            stack.extend(graph.args[k])
    kinds = [sum(dag._node_costs(graph, k)[i] for k in reached) for i in range(4)]
    tree: dict = {}

    def written(k):
        if k not in tree:
            tree[k] = sum(dag._node_costs(graph, k)) + sum(written(c) for c in graph.args[k])
        return tree[k]

    return sum(written(o) for o in outputs), sum(kinds), kinds


@pytest.mark.parametrize("robot, method", [("planar_2r", "lagrange"), ("chain:3", "newton_euler"),
                                           ("chain:3", "dalembert")])
def test_operation_counts_of_groups_in_one_pass_are_those_of_each_group(robot, method):
    """The cell counts a, Γ, Q and the whole canonical form in one pass over the graph: each group
    counts as if it were counted alone (shared nodes in every group that reaches them)."""
    from eombench.benchmarks.harness.canonical import canonical_form, form_entries
    from eombench.methods.registry import get_method
    from eombench.robots.catalogue import get_robot

    form = canonical_form(get_method(method).form(get_robot(robot).numeric(), "sympy"))
    graph = sympy_reader.from_sympy([e for _, e in form_entries(form)])
    n = form.formed.robot.dof
    na, ng = n * n, n * n * (n + 1) // 2
    out = graph.outputs
    groups = {"all": out, "a": out[:na], "gamma": out[na:na + ng], "Q": out[na + ng:], "a again": out[:na],
              "one": out[-1:], "none": []}
    counts = dag.count_operation_groups(graph, groups)
    for name, outputs in groups.items():
        before, after, kinds = _counts_by_walking(graph, outputs)
        got = counts[name]
        assert ((got.before_cse, got.after_cse, [got.adds, got.muls, got.divs, got.calls])
                == (before, after, kinds)), name
    assert counts["a"].after_cse + counts["gamma"].after_cse + counts["Q"].after_cse > counts["all"].after_cse > 0


def test_hash_consing_makes_one_node_of_equal_subexpressions():
    graph = sympy_reader.from_sympy([x + y, y + x, sp.sin(x) * y, sp.sin(x) + y])
    assert graph.outputs[0] == graph.outputs[1]
    assert graph.size == 6       # x, y, x + y, sin x, sin(x)*y, sin(x) + y
    b = dag.GraphBuilder()
    i, j = b.node(dag.SYM, value="a"), b.node(dag.SYM, value="b")
    assert b.node(dag.ADD, [i, j]) == b.node(dag.ADD, [j, i])
    assert b.node(dag.MUL, [i, j]) == b.node(dag.MUL, [j, i]) != b.node(dag.ADD, [i, j])
    assert b.node(dag.POW, [i], 2) != b.node(dag.POW, [i], 3)
    assert b.node(dag.CONST, value=1) != b.node(dag.CONST, value=1.0)
    assert b.node(dag.ADD, [i]) == i


EXPR = (3 * x ** 2 * y - z / 7) / (y + 2) + sp.cos(q) * sp.sin(q) ** 2 * x - sp.Rational(5, 3) * y ** 3 * sp.cos(q)
POINTS = [(Fraction(1, 2), Fraction(-3, 4), Fraction(5, 1), Fraction(1, 3)),
          (Fraction(-2, 1), Fraction(7, 5), Fraction(-1, 9), Fraction(-5, 2)),
          (Fraction(0), Fraction(1, 1), Fraction(2, 3), Fraction(0))]


def exact_inputs():
    """Arrays of exact rationals for x, y, z, and (cos q, sin q) of q = 2 atan t."""
    columns = list(zip(*POINTS))
    values = {name: np.array([Rational(v.numerator, v.denominator) for v in col], dtype=object)
              for name, col in zip("xyz", columns)}
    pairs = [dag.rational_angle(Rational(t.numerator, t.denominator)) for t in columns[3]]
    cos_sin_q = (np.array([c for c, _ in pairs], dtype=object), np.array([s for _, s in pairs], dtype=object))
    return values, {"q": cos_sin_q}


def by_sympy(expr, point):
    xv, yv, zv, t = (sp.Rational(v.numerator, v.denominator) for v in point)
    angle = 2 * sp.atan(t)
    return sp.expand_trig(expr.subs({x: xv, y: yv, z: zv, q: angle}))


def test_rational_angle_is_the_point_of_the_unit_circle_at_twice_atan_t():
    for t in (Fraction(1, 3), Fraction(-7, 2), Fraction(0), Fraction(5, 11)):
        c, s = dag.rational_angle(Rational(t.numerator, t.denominator))
        angle = 2 * sp.atan(sp.Rational(t.numerator, t.denominator))
        assert to_sympy(c) == sp.expand_trig(sp.cos(angle)) and to_sympy(s) == sp.expand_trig(sp.sin(angle))


def test_exact_evaluation_equals_sympy_subs():
    values, trig = exact_inputs()
    (out,) = sympy_reader.from_sympy([EXPR]).evaluate({**values, "q": None}, "exact", cos_sin=trig)
    for value, point in zip(out, POINTS):
        assert isinstance(value, Rational)
        assert to_sympy(value) == by_sympy(EXPR, point)


def test_float_evaluation_equals_sympy():
    rng = np.random.default_rng(0)
    values = {name: rng.uniform(-2, 2, 5) for name in "xyzq"}
    values["y"] = rng.uniform(0.5, 2, 5)
    (out,) = sympy_reader.from_sympy([EXPR]).evaluate(values, "float")
    f = sp.lambdify((x, y, z, q), EXPR, "math")
    expected = [f(*(values[n][k] for n in "xyzq")) for k in range(5)]
    np.testing.assert_allclose(out, expected, rtol=1e-13)


def test_dual_numbers_give_the_exact_directional_derivative():
    """Tangent (x, y, z, q) = (1, 0, −2, 3): the derivative is ∂f/∂x − 2 ∂f/∂z + 3 ∂f/∂q, by sympy's diff."""
    values, trig = exact_inputs()
    tangents = {"x": Rational(1), "z": Rational(-2), "q": Rational(3)}
    ((value, slope),) = sympy_reader.from_sympy([EXPR]).evaluate({**values, "q": None}, "exact", cos_sin=trig,
                                                        tangents=tangents)
    derivative = sp.diff(EXPR, x) - 2 * sp.diff(EXPR, z) + 3 * sp.diff(EXPR, q)
    for v, d, point in zip(value, slope, POINTS):
        assert to_sympy(v) == by_sympy(EXPR, point)
        assert to_sympy(d) == by_sympy(derivative, point)


def test_exact_evaluation_refuses_what_it_cannot_do_exactly():
    values, trig = exact_inputs()
    with pytest.raises(dag.NotExact):
        sympy_reader.from_sympy([x * sp.Float(0.5)]).evaluate(values, "exact")
    with pytest.raises(dag.NotExact):
        sympy_reader.from_sympy([sp.cos(x + y)]).evaluate(values, "exact", cos_sin=trig)
    with pytest.raises(ValueError, match="exp"):
        sympy_reader.from_sympy([sp.exp(x)])


def test_straight_line_program_computes_the_same_values():
    exprs = [EXPR, sp.sin(q) * (x * y + 1) + (x * y + 1) ** 2]
    graph = sympy_reader.from_sympy(exprs)
    lines = dag.to_program(graph, ["f", "g"])
    point = {"x": 0.3, "y": 1.7, "z": -0.4, "q": 0.9}
    scope = {"sin": math.sin, "cos": math.cos, **point}
    exec("\n".join(lines), scope)  # noqa: S102 - our own generated arithmetic
    expected = graph.evaluate(point, "float")
    assert scope["f"] == pytest.approx(expected[0], rel=1e-13)
    assert scope["g"] == pytest.approx(expected[1], rel=1e-13)
    assert any(re.match(r"x[0-9]+ = ", line) for line in lines)    # x*y + 1 is named once
