"""Reduction of formed equations to form (10.9), and the identities every result must satisfy.

A method's result is a list of residuals ``E_γ(q, q̇, q̈, τ)``.  It has form
(10.9) iff, at every ``q``, ``E`` is affine in ``q̈``, has no ``q̇·q̈`` terms, no
term linear in ``q̇``, is quadratic in ``q̇``, and the drives enter as ``−τ``
(THEORY.md: ``∂²E/∂q̈² = 0``, ``∂²E/∂q̈∂q̇ = 0``, ``∂E/∂q̇|₀ = 0``,
``∂³E/∂q̇³ = 0``, ``∂E/∂τ = −I``).  Then

.. math:: a_{\\alpha\\gamma} = \\frac{\\partial E_\\gamma}{\\partial \\ddot q^\\alpha},\\quad
          \\Gamma^s_{\\alpha\\beta,\\gamma} = \\tfrac12
          \\frac{\\partial^2 E_\\gamma}{\\partial\\dot q^\\alpha\\partial\\dot q^\\beta},\\quad
          Q_\\gamma = -E_\\gamma(q, 0, 0, 0).

How it is decided, without ``simplify``: the residuals become one expression
graph (:mod:`eombench.graph.dag`) and are evaluated at *probes* — chosen
``(q̇, q̈, τ)`` at a fixed ``q``.  Since a polynomial of degree two is fixed by
a few values, each derivative test above is a finite difference that is
*exact* for the polynomial it tests (``E(2w) − 2E(w) + E(0) = 0`` for
affinity in ``q̈``, and so on), and ``a``, ``Γ^s``, ``Q`` are read off by
polarization (``Γ_αβ + Γ_βα = E(e_α + e_β) − E(e_α) − E(e_β) + E(0)``).  In
exact mode every number is a rational: ``q`` sits at a rational point of the
unit circle (``cos = (1 − t²)/(1 + t²)``, ``sin = 2t/(1 + t²)``), parameters and
probes are rationals, and a test passes only with exact equality — a false
"equal" has vanishing probability (Schwartz–Zippel).  Derivatives in ``q`` (for
the Christoffel identity (8.20) and ``Ṁ − 2C``) are exact too, by forward-mode
dual numbers on the same graph.

Joint friction.  A robot whose joints have friction (:attr:`~eombench.robots.model.Joint.damping`,
:attr:`~eombench.robots.model.Joint.friction`) has residuals with the non-potential generalized force
``−Q^f_γ = D_γ(q̇) = f_v q̇^γ + f_c sgn q̇^γ`` (10.10) of its own coordinate: linear in ``q̇`` and not polynomial,
so not of form (10.9) as it stands.  The harness forms ``D`` itself from the model
(:func:`~eombench.methods.kinematics.joint_friction`, on the method's backend), evaluates it at the same probes
and takes it off: every test above runs on ``E − D``, exactly, and ``a``, ``Γ^s``, ``Q`` are read off ``E − D``.
So what is checked exactly is that the method's friction is the model's to the last term — a method that
leaves it out, puts it on another coordinate or gets its sign wrong leaves a term linear in ``q̇`` (or not even
in ``q̇``) that the tests name — and what is read off is ``a`` (with the rotors' armature on its diagonal),
``Γ`` and ``Q`` of gravity.  ``sgn`` is exact at a rational and zero at 0, so ``Q = −E(q, 0, 0)`` and the dual
numbers in ``q`` never see the friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from itertools import combinations

import numpy as np

from eombench.graph import dag
from eombench.methods.base import Formed
from eombench.methods.kinematics import joint_friction
from eombench.notation import label
from eombench.robots.assembly import constraint_graph, numerics
from eombench.robots.constraints import row_labels

# ---------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------


@dataclass
class Check:
    """One structural test or identity on one method's result."""

    method: str
    name: str
    ok: bool
    detail: str = ""

    def __post_init__(self):
        self.ok = bool(self.ok)          # numpy's bool_ is no JSON

    def as_dict(self) -> dict:
        return {"method": self.method, "name": self.name, "ok": self.ok, "detail": self.detail}


@dataclass
class Canonical:
    """Values of ``a``, the symmetrized ``Γ`` and ``Q`` at a set of states.

    ``a[s, α, γ]``, ``gamma[s, α, β, γ]``, ``Q[s, γ]``; object arrays of exact
    rationals in exact mode, float64 otherwise.
    """

    a: np.ndarray
    gamma: np.ndarray
    Q: np.ndarray

    def engine_terms(self, qd) -> dict:
        """The engines' terms at each state: ``M[s, γ, α] = a_αγ``, ``C[s, γ, α] = Σ_β Γ_αβ,γ q̇^β``,
        ``h = C q̇`` and ``g = −Q``, for rates ``qd[s]``."""
        a, gamma, Q = (np.asarray(x, dtype=float) for x in (self.a, self.gamma, self.Q))
        qd = np.asarray(qd, dtype=float).reshape(Q.shape)
        C = np.einsum("sabg,sb->sga", gamma, qd)
        return {"M": np.transpose(a, (0, 2, 1)), "C": C, "h": np.einsum("sga,sa->sg", C, qd), "g": -Q}

    def entries(self):
        """``(label, values over states)`` for every entry, for comparisons; labelled from 1 (``a_12``, ``Γ_12,1``)."""
        S, n = self.Q.shape
        for al in range(n):
            for g in range(n):
                yield label("a", (al, g)), self.a[:, al, g]
        for al in range(n):
            for be in range(al, n):
                for g in range(n):
                    yield label("Γ", (al, be), (g,)), self.gamma[:, al, be, g]
        for g in range(n):
            yield label("Q", (g,)), self.Q[:, g]


@dataclass
class ExactPoints:
    """States for the exact check: rational ``t`` per revolute coordinate
    (``q = 2 atan t``), rational ``q`` per prismatic one, rational parameters."""

    t: np.ndarray            # (S, n) of rationals (for prismatic joints: q itself)
    revolute: list[bool]
    parameters: list[dict]   # per state: parameter symbol name -> rational
    angle: np.ndarray | None = None
    """(S, n) rationals for a revolute ``q`` outside ``sin``/``cos`` (a polynomial coupling's ``q_i²``):
    ``q``, ``cos q``, ``sin q`` are algebraically independent functions apart from ``cos² + sin² = 1``,
    so an identity in them holds iff it holds with ``q`` at an independent rational — chosen within
    1e-6 of ``2 atan t`` so that messages stay readable."""

    @property
    def count(self) -> int:
        return self.t.shape[0]

    def describe(self, s: int) -> str:
        q = [2 * math.atan(float(t)) if rev else float(t) for t, rev in zip(self.t[s], self.revolute)]
        return f"state {s} (q = {np.array2string(np.array(q), precision=4, separator=', ')})"


@dataclass
class Reduction:
    """The reduction of one method's result: checks, and ``a``, ``Γ^s``, ``Q`` at the exact points."""

    method: str
    checks: list[Check] = field(default_factory=list)
    canonical: Canonical | None = None

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)


# ---------------------------------------------------------------------------
# Probes
# ---------------------------------------------------------------------------


def _rational(x):
    return dag._rational(x)


def exact_points(robot, count: int, seed: int) -> ExactPoints:
    """Seeded exact states: small rationals for ``t``, prismatic ``q`` and parameters.

    Parameters are drawn around their defaults (a random rational within ±30 %),
    so that a coincidence of the defaults cannot hide a disagreement.
    """
    rng = np.random.default_rng(seed)
    n = robot.dof

    def small_rational(low, high):
        den = int(rng.integers(2, 12))
        return _rational(Fraction(int(rng.integers(int(low * den), int(high * den) + 1)), den))

    def generic_rational(low, high):
        # t = 0 or ±1 (q = 0, ±π/2) zeroes sin or cos and could hide a term; q = 0 a prismatic term
        while True:
            x = small_rational(low, high)
            if x not in (0, 1, -1):
                return x

    revolute = [j.is_revolute for j in robot.joints]
    t = np.empty((count, n), dtype=object)
    angle = np.empty((count, n), dtype=object)
    for s in range(count):
        for i in range(n):
            t[s, i] = generic_rational(-2, 2) if revolute[i] else generic_rational(-0.5, 0.5)
            angle[s, i] = (_rational(Fraction(2 * math.atan(float(t[s, i]))).limit_denominator(10 ** 6))
                           if revolute[i] else t[s, i])
    params = []
    for _ in range(count):
        values = {}
        for sym, default in robot.parameters.items():
            base = Fraction(float(default)).limit_denominator(1000)
            factor = Fraction(int(rng.integers(70, 131)), 100)
            values[str(sym)] = _rational(base * factor)
        params.append(values)
    return ExactPoints(t, revolute, params, angle)


@dataclass
class _ProbeSet:
    """``(q̇, q̈, τ)`` probes evaluated at each state, and where each one sits."""

    qd: np.ndarray   # (K, n)
    qdd: np.ndarray
    tau: np.ndarray
    index: dict
    lam: np.ndarray | None = None   # (K, m) multipliers λ_ν; None: no constraints

    @property
    def count(self) -> int:
        return self.qd.shape[0]


def _probe_set(n: int, rng: np.random.Generator, zero, make, polarization: bool = True, m: int = 0) -> _ProbeSet:
    """The probes: zero; ``q̈ = e_α``; ``q̇ = e_α``; ``q̇ = e_α + e_β`` (the polarization that
    reads off ``a`` and ``Γ^s``, about n²/2 probes); random directions for the structure tests; and,
    with ``m`` multipliers, ``λ = e_ν`` and random ``λ`` alone and with ``q̇``, ``q̈`` (10.40)."""
    rows: list[tuple] = []
    index: dict = {}

    def add(key, qd=None, qdd=None, tau=None, lam=None):
        index[key] = len(rows)
        rows.append((qd, qdd, tau, lam))

    def unit(k):
        v = [zero] * n
        v[k] = make(1)
        return v

    def rand():
        # No zero component: a zero would make a test blind to every term of that coordinate.
        return [make(Fraction(int(rng.choice((-1, 1)) * rng.integers(1, 10)), int(rng.integers(1, 6))))
                for _ in range(n)]

    add("0")
    for al in range(n if polarization else 0):
        add(("qdd", al), qdd=unit(al))
    for al in range(n if polarization else 0):
        add(("qd", al), qd=unit(al))
    for al, be in combinations(range(n if polarization else 0), 2):
        add(("qd", al, be), qd=[u + v for u, v in zip(unit(al), unit(be))])
    v, w, u = rand(), rand(), rand()
    add("w", qdd=w)
    add("2w", qdd=[2 * x for x in w])
    add("v", qd=v)
    add("-v", qd=[-x for x in v])
    add("2v", qd=[2 * x for x in v])
    add("v,w", qd=v, qdd=w)
    add("u", tau=u)
    v2, w2, u2 = rand(), rand(), rand()
    add("full", qd=v2, qdd=w2, tau=u2)
    if m:
        def unit_lam(k):
            return [make(1) if j == k else zero for j in range(m)]

        ell = [make(Fraction(int(rng.choice((-1, 1)) * rng.integers(1, 10)), int(rng.integers(1, 6))))
               for _ in range(m)]
        for nu in range(m):
            add(("lam", nu), lam=unit_lam(nu))
        add("l", lam=ell)
        add("2l", lam=[2 * x for x in ell])
        add("v,l", qd=v, lam=ell)
        add("w,l", qdd=w, lam=ell)

    def column(k, size=n):
        return np.array([[x if x is not None else zero for x in (r[k] if r[k] is not None else [zero] * size)]
                         for r in rows], dtype=object).reshape(len(rows), size)

    return _ProbeSet(column(0), column(1), column(2), index, column(3, m) if m else None)


# ---------------------------------------------------------------------------
# Evaluation of a graph at exact states and probes
# ---------------------------------------------------------------------------


def _exact_inputs(points: ExactPoints, probes: _ProbeSet, n: int, tangent: int | None = None):
    """Values, (cos, sin) pairs and tangents for all states × probes, flattened."""
    S, K = points.count, probes.count
    values: dict = {}
    cos_sin: dict = {}
    tangents: dict = {}
    for i in range(n):
        name = f"q{i + 1}"
        ts = np.repeat(points.t[:, i], K)
        if points.revolute[i]:
            pairs = [dag.rational_angle(t) for t in points.t[:, i]]
            c = np.repeat(np.array([p[0] for p in pairs], dtype=object), K)
            s = np.repeat(np.array([p[1] for p in pairs], dtype=object), K)
            cos_sin[name] = (c, s)
            values[name] = np.repeat(points.angle[:, i], K)
        else:
            values[name] = ts
        if tangent is not None:
            tangents[name] = _rational(1) if i == tangent else _rational(0)
        values[f"dq{i + 1}"] = np.tile(probes.qd[:, i], S)
        values[f"ddq{i + 1}"] = np.tile(probes.qdd[:, i], S)
        values[f"tau{i + 1}"] = np.tile(probes.tau[:, i], S)
    for k in range(probes.lam.shape[1] if probes.lam is not None else 0):
        values[f"lam{k + 1}"] = np.tile(probes.lam[:, k], S)
    for name in points.parameters[0] if points.parameters else ():
        values[name] = np.repeat(np.array([p[name] for p in points.parameters], dtype=object), K)
    return values, cos_sin, (tangents if tangent is not None else None)


def _evaluate_exact(graph: dag.Graph, points: ExactPoints, probes: _ProbeSet, n: int, tangent: int | None = None):
    """Outputs as an array ``[output, state, probe]`` (and its tangent, if asked)."""
    values, cos_sin, tangents = _exact_inputs(points, probes, n, tangent)
    out = graph.evaluate(values, "exact", cos_sin=cos_sin, tangents=tangents)
    S, K = points.count, probes.count

    def shape(x):
        return np.broadcast_to(np.asarray(x, dtype=object), (S * K,)).reshape(S, K)

    if tangents is None:
        return np.array([shape(o) for o in out], dtype=object)
    return (np.array([shape(v) for v, _ in out], dtype=object), np.array([shape(d) for _, d in out], dtype=object))


# ---------------------------------------------------------------------------
# The reduction
# ---------------------------------------------------------------------------


def _read_off(E: np.ndarray, probes: _ProbeSet, n: int) -> Canonical:
    """``a``, ``Γ^s``, ``Q`` from residual values ``E[γ, state, probe]`` by polarization."""
    ix = probes.index
    S = E.shape[1]
    E0 = E[:, :, ix["0"]]                          # (n, S)
    a = np.empty((S, n, n), dtype=E.dtype)
    gamma = np.empty((S, n, n, n), dtype=E.dtype)
    for al in range(n):
        a[:, al, :] = (E[:, :, ix[("qdd", al)]] - E0).T
        gamma[:, al, al, :] = (E[:, :, ix[("qd", al)]] - E0).T
    for al, be in combinations(range(n), 2):
        both = E[:, :, ix[("qd", al, be)]] - E[:, :, ix[("qd", al)]] - E[:, :, ix[("qd", be)]] + E0
        half = both.T / 2 if E.dtype != object else np.array(
            [[x / 2 for x in row] for row in both.T], dtype=object)
        gamma[:, al, be, :] = half
        gamma[:, be, al, :] = half
    return Canonical(a=a, gamma=gamma, Q=-E0.T)


FRICTION_TAKEN_OFF = " besides the joints' friction D = f_v q̇ + f_c sgn q̇ (10.10)"
"""What the names of the tests in ``q̇`` say for a robot with joint friction: the tests ran on ``E − D``."""


def _structure_checks(name: str, E: np.ndarray, probes: _ProbeSet, canonical: Canonical, points,
                      n: int, tolerance: float | None = None, friction: bool = False) -> list[Check]:
    """The derivative tests of form (10.9) on residual values ``E[γ, state, probe]``: exact
    equality in exact mode; in float mode (``tolerance``) each test quantity must be below
    ``tolerance`` times the largest ``|E|`` at that state.  ``friction``: ``E`` is ``E − D`` of a robot with joint
    friction (:func:`friction_graph`), and the tests in ``q̇`` say so."""
    ix = probes.index
    besides = FRICTION_TAKEN_OFF if friction else ""
    P = lambda key: E[:, :, ix[key]]  # noqa: E731
    E0 = P("0")
    tests = [
        ("affine in q̈ (∂²E/∂q̈² = 0)", P("2w") - 2 * P("w") + E0),
        ("no q̇·q̈ terms (∂²E/∂q̈∂q̇ = 0)", P("v,w") - P("v") - P("w") + E0),
        ("no term linear in q̇ (∂E/∂q̇ = 0 at q̇ = 0)" + besides, P("v") - P("-v")),
        ("quadratic in q̇ (∂³E/∂q̇³ = 0)" + besides, P("2v") - 4 * P("v") + 3 * E0),
        ("drives enter as −τ (∂E/∂τ = −I)", P("u") - E0 + probes.tau[ix["u"]][:, None].astype(object)),
    ]
    if canonical is not None:
        tests.append(("form (10.9) rebuilds E", P("full") - _rebuilt(canonical, probes, n)))
    if probes.lam is not None:
        tests += [
            ("affine in λ (∂²E/∂λ² = 0)", P("2l") - 2 * P("l") + E0),
            ("no λ·q̇ terms (∂²E/∂λ∂q̇ = 0)", P("v,l") - P("v") - P("l") + E0),
            ("no λ·q̈ terms (∂²E/∂λ∂q̈ = 0)", P("w,l") - P("w") - P("l") + E0),
        ]
    checks = []
    if tolerance is None:
        failing = lambda residue: residue != 0  # noqa: E731
    else:
        scale = np.maximum(np.max(np.abs(E.astype(float)), axis=(0, 2)), 1e-300)     # per state
        failing = lambda residue: ~(np.abs(residue.astype(float)) <= tolerance * scale[None, :])  # noqa: E731
    for title, residue in tests:
        mask = failing(residue)
        bad = [(g, s) for g in range(n) for s in range(residue.shape[1]) if mask[g, s]]
        if bad:
            g, s = bad[0]
            detail = (f"{label('E', (g,))} at {points.describe(s)}: the test quantity is "
                      f"{float(residue[g, s]):.6g}, not 0 "
                      f"({len(bad)} of {residue.size} entries fail)")
            checks.append(Check(name, title, False, detail))
        else:
            checks.append(Check(name, title, True))
    return checks


MULTIPLIER_CHECK = "multiplier terms are −λ_ν ∂f^ν/∂q^γ (10.40)"


def _multiplier_check(name: str, E: np.ndarray, probes: _ProbeSet, jacobian: np.ndarray, points, labels,
                      tolerance: float | None = None) -> Check:
    """(10.40): the coefficient of ``λ_ν`` in ``E_γ`` is ``−∂f^ν/∂q^γ``, with ``J = ∂f/∂q`` (``jacobian[s, ν, γ]``)
    from the harness's own kinematics of the constraints (:func:`eombench.robots.assembly.constraint_functions`):
    exactly, or within ``tolerance`` of the largest ``|J|`` at the state."""
    E0 = E[:, :, probes.index["0"]]
    S, m, n = jacobian.shape
    bad = []
    for nu in range(m):
        coefficient = E[:, :, probes.index[("lam", nu)]] - E0            # (n, S): ∂E_γ/∂λ_ν
        for s in range(S):
            scale = max(float(np.max(np.abs(jacobian[s].astype(float)))), 1e-300)
            for g in range(n):
                residue = coefficient[g, s] + jacobian[s, nu, g]
                if (residue != 0) if tolerance is None else not abs(float(residue)) <= tolerance * scale:
                    bad.append((nu, g, s, coefficient[g, s], -jacobian[s, nu, g]))
    if not bad:
        return Check(name, MULTIPLIER_CHECK, True)
    nu, g, s, got, want = bad[0]
    return Check(name, MULTIPLIER_CHECK, False,
                 f"∂{label('E', (g,))}/∂{label('λ', (nu,))} ({labels[nu]}) at {points.describe(s)} is "
                 f"{float(got):.17g}, but −∂f/∂q from "
                 f"the constraint is {float(want):.17g} ({len(bad)} of {m * n * S} entries fail)")


def constraint_jacobian_exact(robot, points: ExactPoints) -> np.ndarray:
    """``J[s, ν, γ] = ∂f^ν/∂q^γ`` exactly at the exact points, by dual numbers on the graph of the
    harness's own ``f`` (object array of rationals)."""

    n, m = robot.dof, robot.constraint_rows
    graph = constraint_graph(robot)
    zero = np.zeros((1, n), dtype=object) + _rational(0)
    single = _ProbeSet(zero, zero, zero, {"0": 0})
    J = np.empty((points.count, m, n), dtype=object)
    for beta in range(n):
        _, dF = _evaluate_exact(graph, points, single, n, tangent=beta)     # (m, S, 1)
        J[:, :, beta] = dF[:, :, 0].T
    return J


def constraint_jacobian_float(robot, q_states: np.ndarray) -> np.ndarray:
    """``J[s, ν, γ]`` in float64 at the states (the harness's ``f``, compiled once per robot)."""

    N = numerics(robot)
    return np.array([N.J(q) for q in np.asarray(q_states, dtype=float)]).reshape(len(q_states), N.m, N.n)


def _rebuilt(canonical: Canonical, probes: _ProbeSet, n: int) -> np.ndarray:
    """The whole form (10.9) at the probe ``full``: what ``E`` must be there, from ``a``, ``Γ^s``, ``Q``."""
    k = probes.index["full"]
    v, w, u = probes.qd[k], probes.qdd[k], probes.tau[k]
    S = canonical.Q.shape[0]
    rebuilt = np.empty((n, S), dtype=canonical.Q.dtype)
    for s in range(S):
        for g in range(n):
            total = -canonical.Q[s, g] - u[g]
            for al in range(n):
                total = total + canonical.a[s, al, g] * w[al]
                for be in range(n):
                    total = total + canonical.gamma[s, al, be, g] * v[al] * v[be]
            rebuilt[g, s] = total
    return rebuilt


def _own_values(formed: Formed, points: ExactPoints, n: int, reduced: Canonical):
    """The method's own ``a``, symmetrized ``Γ`` and ``Q`` at the exact points; a term it does not form is taken
    from ``reduced`` (so only its own terms are compared)."""
    backend = formed.backend
    zero = backend.zero
    a_rows = formed.metric_tensor or [[zero] * n for _ in range(n)]
    G_own = formed.christoffel or [[[zero] * n for _ in range(n)] for _ in range(n)]
    exprs = [a_rows[al][g] for al in range(n) for g in range(n)]
    exprs += [G_own[al][be][g] for al in range(n) for be in range(n) for g in range(n)]
    exprs += list(formed.generalized_forces or [zero] * n)
    graph = backend.graph(exprs)
    single = _ProbeSet(np.zeros((1, n), dtype=object) + _rational(0), np.zeros((1, n), dtype=object) + _rational(0),
                       np.zeros((1, n), dtype=object) + _rational(0), {"0": 0})
    out = _evaluate_exact(graph, points, single, n)[:, :, 0]     # (outputs, S)
    S = points.count
    a = out[: n * n].T.reshape(S, n, n)
    G = out[n * n: n * n + n ** 3].T.reshape(S, n, n, n)
    Gs = np.empty_like(G)
    for al in range(n):
        for be in range(n):
            Gs[:, al, be, :] = [[(x + y) / 2 for x, y in zip(r1, r2)]
                                for r1, r2 in zip(G[:, al, be, :], G[:, be, al, :])]
    Q = out[n * n + n ** 3:].T
    return Canonical(a=a if formed.metric_tensor is not None else reduced.a,
                     gamma=Gs if formed.christoffel is not None else reduced.gamma,
                     Q=Q if formed.generalized_forces is not None else reduced.Q)


def _own_coriolis_check(formed: Formed, points: ExactPoints, n: int, reduced: Canonical,
                        rng: np.random.Generator) -> Check:
    """The method's own ``C[γ][α]`` against ``Σ_β Γ^s_αβ,γ q̇^β`` of the reduction, exactly: at ``q̇ = e_β`` (one
    column of Γ each) and at one random ``q̇`` with no zero component (which a term of another degree in ``q̇``
    would not pass)."""
    zero = _rational(0)
    C = formed.coriolis_matrix
    graph = formed.backend.graph([C[g][al] for g in range(n) for al in range(n)])
    r = [_rational(Fraction(int(rng.choice((-1, 1)) * rng.integers(1, 10)), int(rng.integers(1, 6)))) for _ in range(n)]
    qd = np.array([[_rational(int(k == be)) for k in range(n)] for be in range(n)] + [r], dtype=object)
    rest = np.zeros((n + 1, n), dtype=object) + zero
    m = formed.robot.constraint_rows
    probes = _ProbeSet(qd, rest, rest.copy(), {}, np.zeros((n + 1, m), dtype=object) + zero if m else None)
    out = _evaluate_exact(graph, points, probes, n)                  # (n², S, n + 1)
    G = reduced.gamma
    for s in range(points.count):
        for g in range(n):
            for al in range(n):
                own = out[g * n + al, s]
                for be in range(n):
                    if own[be] != G[s, al, be, g]:
                        return Check(formed.method, "own C = Γ q̇ (10.6)", False,
                                     f"{label('C', (g, al))} at q̇ = {label('e', (be,))} is {float(own[be]):.17g}, "
                                     f"{label('Γ', (al, be), (g,))} of the "
                                     f"reduction {float(G[s, al, be, g]):.17g} at {points.describe(s)}")
                expected = sum((G[s, al, be, g] * r[be] for be in range(n)), zero)
                if own[n] != expected:
                    return Check(formed.method, "own C = Γ q̇ (10.6)", False,
                                 f"{label('C', (g, al))} at a random q̇ is {float(own[n]):.17g}, Σ Γ q̇ of the reduction "
                                 f"{float(expected):.17g} at {points.describe(s)}: not linear in q̇")
    return Check(formed.method, "own C = Γ q̇ (10.6)", True)


def own_mhg_check(formed: Formed, points: ExactPoints, n: int, reduced: Canonical, rng: np.random.Generator,
                  name: str = "own M, h, g equal the reduction") -> Check:
    """The method's own ``M``, ``h``, ``g`` (:attr:`Formed.mhg`) against the reduction ``reduced`` (of these
    equations, or of the same method's :meth:`~eombench.methods.base.FormationMethod._form` where ``formed`` came
    by another route), exactly: ``M_γα = a_αγ``, ``h_γ = ΣΣ Γ^s_αβ,γ q̇^α q̇^β`` at a random rational ``q̇``
    with no zero component, ``g_γ = −Q_γ``; with joint friction ``h_γ = ΣΣ Γ^s_αβ,γ q̇^α q̇^β + D_γ(q̇)``, the
    model's ``D`` (``h`` is every force that depends on ``q̇``: ``M q̈ + h + g = τ``)."""
    zero = _rational(0)
    terms = formed.mhg
    graph = formed.backend.graph([e for row in terms.M for e in row] + list(terms.h) + list(terms.g))
    r = [_rational(Fraction(int(rng.choice((-1, 1)) * rng.integers(1, 10)), int(rng.integers(1, 6)))) for _ in range(n)]
    rest = np.zeros((1, n), dtype=object) + zero
    m = formed.robot.constraint_rows
    probes = _ProbeSet(np.array([r], dtype=object), rest, rest.copy(), {},
                       np.zeros((1, m), dtype=object) + zero if m else None)
    out = _evaluate_exact(graph, points, probes, n)[:, :, 0]          # (n² + 2n, S)
    friction = friction_graph(formed)
    D = _evaluate_exact(friction, points, probes, n)[:, :, 0] if friction is not None else None     # (n, S)
    for s in range(points.count):
        for g in range(n):
            for al in range(n):
                if out[g * n + al, s] != reduced.a[s, al, g]:
                    return Check(formed.method, name, False,
                                 f"M[{g},{al}] is {float(out[g * n + al, s]):.17g}, a[{al},{g}] of the reduction "
                                 f"{float(reduced.a[s, al, g]):.17g} at {points.describe(s)}")
            expected = sum((reduced.gamma[s, al, be, g] * r[al] * r[be] for al in range(n) for be in range(n)), zero)
            if D is not None:
                expected = expected + D[g, s]
            if out[n * n + g, s] != expected:
                return Check(formed.method, name, False,
                             f"h[{g}] at a random q̇ is {float(out[n * n + g, s]):.17g}, ΣΣ Γ q̇ q̇ of the reduction "
                             f"{'(+ the joint friction D) ' if D is not None else ''}{float(expected):.17g} at "
                             f"{points.describe(s)}")
            if out[n * n + n + g, s] != -reduced.Q[s, g]:
                return Check(formed.method, name, False,
                             f"g[{g}] is {float(out[n * n + n + g, s]):.17g}, −Q[{g}] of the reduction "
                             f"{float(-reduced.Q[s, g]):.17g} at {points.describe(s)}")
    return Check(formed.method, name, True)


def _compare(label_a: str, label_b: str, x: Canonical, y: Canonical, points: ExactPoints) -> tuple[bool, float, str]:
    """Exact comparison entry by entry: ``(equal, max relative error, first difference)``."""
    worst, first = 0.0, ""
    for (entry, xs), (_, ys) in zip(x.entries(), y.entries()):
        for s, (p, r) in enumerate(zip(xs, ys)):
            if p != r:
                scale = max(abs(float(p)), abs(float(r)), 1e-300)
                worst = max(worst, abs(float(p - r)) / scale)
                if not first:
                    first = (f"{entry} at {points.describe(s)}: {label_a} gives {float(p):.17g}, "
                             f"{label_b} {float(r):.17g}")
    return (not first), worst, first


def has_friction(robot) -> bool:
    """Whether any joint of ``robot`` has viscous or dry friction (its residuals carry ``D(q̇)``)."""
    return robot.has_joint_dynamics("damping") or robot.has_joint_dynamics("friction")


def friction_graph(formed: Formed) -> dag.Graph | None:
    """The graph of the model's joint friction ``D_γ = f_v q̇^γ + f_c sgn q̇^γ``, one output per coordinate (zero
    where the joint has none), on ``formed``'s backend and in its symbols (:func:`~eombench.methods.kinematics.
    joint_friction`); ``None`` for a robot without friction."""
    robot, b = formed.robot, formed.backend
    if not has_friction(robot):
        return None
    D = joint_friction(robot, b, formed.coordinates.qd)
    return b.graph([D.get(g, b.zero) for g in range(robot.dof)])


EXACTLY_EVALUABLE = "exactly evaluable (polynomial in q̇, q̈, τ; revolute q only inside sin, cos)"


def _inexact_check(formed: Formed, points: ExactPoints, n: int) -> Check:
    """The failed check for residuals exact arithmetic cannot evaluate (e.g. ``sin(q̇)``), naming the first one."""
    zero = np.zeros((1, n), dtype=object) + _rational(0)
    m = formed.robot.constraint_rows
    at_rest = _ProbeSet(zero, zero, zero, {"0": 0}, np.zeros((1, m), dtype=object) + _rational(0) if m else None)
    for g, residual in enumerate(formed.residuals):
        try:
            _evaluate_exact(formed.backend.graph([residual]), points, at_rest, n)
        except dag.NotExact as error:
            return Check(formed.method, EXACTLY_EVALUABLE, False,
                         f"{label('E', (g,))} at {points.describe(0)}: {error}; the exact reduction needs a polynomial "
                         "in q̇, q̈, τ with the revolute coordinates inside sin and cos only")
    return Check(formed.method, EXACTLY_EVALUABLE, False, "the residuals cannot be evaluated exactly")


def reduce_formed(formed: Formed, points: ExactPoints, seed: int = 0) -> Reduction:
    """Check that ``formed`` has form (10.9) and read off ``a``, ``Γ^s``, ``Q`` exactly.

    Residuals that exact arithmetic cannot evaluate (a function other than
    ``sin``/``cos`` of a coordinate, e.g. ``sin(q̇)``) fail at once, with no
    ``canonical`` values.  Adds, when the method formed them itself, the check that its own ``a``,
    ``Γ``, ``Q`` equal the reduction; and the identities of :func:`identities`.
    """
    n = formed.robot.dof
    name = formed.method
    rng = np.random.default_rng(seed + 7919)
    probes = _probe_set(n, rng, _rational(0), _rational, m=formed.robot.constraint_rows)
    graph = formed.backend.graph(formed.residuals)
    try:
        E = _evaluate_exact(graph, points, probes, n)
    except dag.NotExact:
        return Reduction(name, [_inexact_check(formed, points, n)])
    friction = friction_graph(formed)
    if friction is not None:                     # E − D: the model's joint friction taken off (module docstring)
        E = E - _evaluate_exact(friction, points, probes, n)
    canonical = _read_off(E, probes, n)
    result = Reduction(name, _structure_checks(name, E, probes, canonical, points, n, friction=friction is not None),
                       canonical)
    if probes.lam is not None:
        result.checks.append(_multiplier_check(name, E, probes, constraint_jacobian_exact(formed.robot, points),
                                               points, row_labels(formed.robot)))
    canonical_terms = [term for term in formed.own_terms if term != "C"]
    if canonical_terms:
        own = _own_values(formed, points, n, canonical)
        terms = ", ".join(canonical_terms)
        equal, _, first = _compare(f"its own {terms}", "the reduction of its residuals", own, canonical, points)
        result.checks.append(Check(name, f"own {terms} equal the reduction", equal, first))
    if formed.coriolis_matrix is not None:
        result.checks.append(_own_coriolis_check(formed, points, n, canonical, rng))
    if formed.mhg is not None:
        result.checks.append(own_mhg_check(formed, points, n, canonical, rng))
    result.checks.extend(identities(name, formed, canonical, points))
    return result


def identities(name: str, formed: Formed, canonical: Canonical, points: ExactPoints) -> list[Check]:
    """Exact identities of a result of form (10.9):

    * ``a`` symmetric;
    * ``Γ`` equals the Christoffel symbols of ``a`` (8.20):
      ``Γ_αβ,γ = ½(∂a_αγ/∂q^β + ∂a_βγ/∂q^α − ∂a_αβ/∂q^γ)``;
    * ``Ṁ − 2C`` skew-symmetric, ``C_γα = Σ_β Γ_αβ,γ q̇^β``.

    (Positive definiteness is a numeric property of the physical parameters and
    is checked in float arithmetic by :func:`positive_definite`.)
    """
    n = formed.robot.dof
    a, G = canonical.a, canonical.gamma
    S = a.shape[0]
    checks = []
    asym = [(s, al, g) for s in range(S) for al in range(n) for g in range(al + 1, n) if a[s, al, g] != a[s, g, al]]
    if asym:
        s, al, g = asym[0]
        checks.append(Check(name, "a symmetric", False, f"{label('a', (al, g))} = {float(a[s, al, g]):.17g} but "
                                                        f"{label('a', (g, al))} = "
                                                        f"{float(a[s, g, al]):.17g} at {points.describe(s)}"))
    else:
        checks.append(Check(name, "a symmetric", True))

    # ∂a/∂q^β exactly: dual numbers on the graph of the residuals at q̈ = e_α.
    graph = formed.backend.graph(formed.residuals)
    probes = _probe_set(n, np.random.default_rng(1), _rational(0), _rational, m=formed.robot.constraint_rows)
    keep = [probes.index["0"]] + [probes.index[("qdd", al)] for al in range(n)]
    sub = _ProbeSet(probes.qd[keep], probes.qdd[keep], probes.tau[keep], {},
                    probes.lam[keep] if probes.lam is not None else None)
    da = np.empty((S, n, n, n), dtype=object)     # da[s, α, γ, β] = ∂a_αγ/∂q^β
    for be in range(n):
        _, dE = _evaluate_exact(graph, points, sub, n, tangent=be)   # (n, S, 1 + n)
        for al in range(n):
            da[:, al, :, be] = (dE[:, :, 1 + al] - dE[:, :, 0]).T
    bad = None
    for s in range(S):
        for al in range(n):
            for be in range(n):
                for g in range(n):
                    christoffel = (da[s, al, g, be] + da[s, be, g, al] - da[s, al, be, g]) / 2
                    if christoffel != G[s, al, be, g] and bad is None:
                        bad = (f"{label('Γ', (al, be), (g,))} = {float(G[s, al, be, g]):.17g} but the "
                               "Christoffel symbol of a is "
                               f"{float(christoffel):.17g} at {points.describe(s)}")
    checks.append(Check(name, "Γ = Christoffel symbols of a (8.20)", bad is None, bad or ""))

    rng = np.random.default_rng(2)
    qd = [_rational(Fraction(int(rng.integers(-9, 10)), 4)) for _ in range(n)]
    bad = None
    for s in range(S):
        Mdot = [[sum((da[s, al, g, be] * qd[be] for be in range(n)), _rational(0)) for g in range(n)]
                for al in range(n)]
        C = [[sum((G[s, al, be, g] * qd[be] for be in range(n)), _rational(0)) for al in range(n)] for g in range(n)]
        N = [[Mdot[g][al] - 2 * C[g][al] for al in range(n)] for g in range(n)]
        for g in range(n):
            for al in range(g, n):
                if N[g][al] + N[al][g] != 0 and bad is None:
                    bad = (f"{label('(Ṁ − 2C)', (g, al))} + {label('(Ṁ − 2C)', (al, g))} = "
                           f"{float(N[g][al] + N[al][g]):.6g} "
                           f"at {points.describe(s)}")
    checks.append(Check(name, "Ṁ − 2C skew-symmetric", bad is None, bad or ""))
    return checks


def agreement(x: Reduction, y: Reduction, points: ExactPoints) -> dict:
    """Exact agreement of two methods' ``a``, ``Γ^s`` and ``Q``."""
    equal, worst, first = _compare(x.method, y.method, x.canonical, y.canonical, points)
    return {"a": x.method, "b": y.method, "equal": equal, "max_rel_error": worst, "detail": first}


__all__ = ["Canonical", "Check", "ExactPoints", "Reduction", "agreement", "exact_points", "identities",
           "own_mhg_check", "reduce_formed"]


# ---------------------------------------------------------------------------
# Float evaluation at engine states (the fast check against the numeric engines)
# ---------------------------------------------------------------------------


@dataclass
class FloatStates:
    """Float coordinates ``q[s, i]`` at which a result is read off (for messages)."""

    q: np.ndarray

    def describe(self, s: int) -> str:
        return f"float state {s} (q = {np.array2string(self.q[s], precision=4, separator=', ')})"


def float_reduction(formed: Formed, q_states: np.ndarray, tolerance: float = 1e-9,
                    graph: dag.Graph | None = None) -> tuple[Canonical, list[Check]]:
    """The reduction in float64: ``a``, ``Γ^s``, ``Q`` read off at ``q_states`` and the
    structure tests of form (10.9) within ``tolerance`` (for backends without exact numbers)."""
    n = formed.robot.dof
    probes = _probe_set(n, np.random.default_rng(0), 0.0, float, m=formed.robot.constraint_rows)
    E = _float_residuals(formed, q_states, probes, graph=graph)
    canonical = _read_off(E, probes, n)
    checks = _structure_checks(formed.method, E, probes, canonical, FloatStates(np.asarray(q_states, dtype=float)),
                               n, tolerance=tolerance, friction=has_friction(formed.robot))
    checks += _float_multiplier_checks(formed, E, probes, q_states, tolerance)
    return canonical, checks


def _float_multiplier_checks(formed: Formed, E, probes: _ProbeSet, q_states, tolerance: float) -> list[Check]:
    if probes.lam is None:
        return []

    J = constraint_jacobian_float(formed.robot, q_states)
    return [_multiplier_check(formed.method, E, probes, J, FloatStates(np.asarray(q_states, dtype=float)),
                              row_labels(formed.robot), tolerance)]


def float_structure(formed: Formed, q_states: np.ndarray, tolerance: float = 1e-9,
                    graph: dag.Graph | None = None) -> list[Check]:
    """The structure tests of form (10.9) in float64 at ``q_states``, without reading off ``a`` and
    ``Γ^s`` (a dozen probes instead of n²/2: for results checked by their values elsewhere, e.g. the
    inverse dynamics against an engine)."""
    return float_structure_and_tau(formed, q_states, tolerance, graph)[0]


def float_structure_and_tau(formed: Formed, q_states: np.ndarray, tolerance: float = 1e-9,
                            graph: dag.Graph | None = None, rates: tuple[np.ndarray, np.ndarray] | None = None
                            ) -> tuple[list[Check], np.ndarray | None]:
    """:func:`float_structure`, and with ``rates = (q̇, q̈)`` (one row per state) the inverse dynamics
    ``τ[s, γ] = E_γ(q_s, q̇_s, q̈_s, τ = 0, λ = 0)`` at those states, from the same one evaluation of the residuals."""
    n = formed.robot.dof
    probes = _probe_set(n, np.random.default_rng(0), 0.0, float, polarization=False, m=formed.robot.constraint_rows)
    E, tau = (_float_residuals(formed, q_states, probes, graph=graph, rates=rates) if rates is not None else
              (_float_residuals(formed, q_states, probes, graph=graph), None))
    checks = (_structure_checks(formed.method, E, probes, None, FloatStates(np.asarray(q_states, dtype=float)), n,
                                tolerance=tolerance, friction=has_friction(formed.robot))
              + _float_multiplier_checks(formed, E, probes, q_states, tolerance))
    return checks, tau


def float_canonical(formed: Formed, q_states: np.ndarray, parameters: dict | None = None) -> Canonical:
    """``a``, ``Γ^s`` and ``Q`` in float64 at the coordinates ``q_states`` (S, n),
    read off the residuals by the same probes as the exact reduction."""
    n = formed.robot.dof
    probes = _probe_set(n, np.random.default_rng(0), 0.0, float, m=formed.robot.constraint_rows)
    return _read_off(_float_residuals(formed, q_states, probes, parameters), probes, n)


def _float_residuals(formed: Formed, q_states: np.ndarray, probes: _ProbeSet, parameters: dict | None = None,
                     graph: dag.Graph | None = None, rates: tuple[np.ndarray, np.ndarray] | None = None):
    """Residual values ``E[γ, state, probe]`` in float64, the model's joint friction taken off (``E − D``, the module
    docstring); with ``rates`` (:func:`float_structure_and_tau`) also ``(E, τ[s, γ])`` at the states' own ``q̇``,
    ``q̈`` with ``τ = λ = 0``, in the same evaluation (the whole inverse dynamics, friction included)."""
    n = formed.robot.dof
    graph = graph or formed.backend.graph(formed.residuals)
    S, K = q_states.shape[0], probes.count
    extra = S if rates is not None else 0
    values = {}
    for i in range(n):
        q = np.asarray(q_states[:, i], dtype=float)
        values[f"q{i + 1}"] = np.concatenate((np.repeat(q, K), q[:extra]))
        values[f"dq{i + 1}"] = np.concatenate((np.tile(probes.qd[:, i].astype(float), S),
                                               rates[0][:, i] if extra else ()))
        values[f"ddq{i + 1}"] = np.concatenate((np.tile(probes.qdd[:, i].astype(float), S),
                                                rates[1][:, i] if extra else ()))
        values[f"tau{i + 1}"] = np.concatenate((np.tile(probes.tau[:, i].astype(float), S), np.zeros(extra)))
    for k in range(probes.lam.shape[1] if probes.lam is not None else 0):
        values[f"lam{k + 1}"] = np.concatenate((np.tile(probes.lam[:, k].astype(float), S), np.zeros(extra)))
    defaults = {str(k): float(v) for k, v in formed.robot.parameters.items()}
    values.update({k: float(v) for k, v in {**defaults, **(parameters or {})}.items()})
    out = graph.evaluate(values, "float")
    both = np.array([np.broadcast_to(np.asarray(o, dtype=float), (S * K + extra,)) for o in out])
    E = both[:, :S * K].reshape(len(out), S, K)
    friction = friction_graph(formed)
    if friction is not None:
        D = friction.evaluate({k: v[:S * K] if np.ndim(v) else v for k, v in values.items()}, "float")
        E = E - np.array([np.broadcast_to(np.asarray(d, dtype=float), (S * K,)) for d in D]).reshape(n, S, K)
    if rates is None:
        return E
    return E, both[:, S * K:].T


def positive_definite(name: str, numeric: Canonical) -> Check:
    """``a`` positive definite at every float state (physical parameters)."""
    for s, a in enumerate(numeric.a):
        w = np.linalg.eigvalsh(0.5 * (a + a.T))
        if not w[0] > 0:
            return Check(name, "a positive definite", False,
                         f"smallest eigenvalue {w[0]:.6g} at float state {s}")
    return Check(name, "a positive definite", True)
