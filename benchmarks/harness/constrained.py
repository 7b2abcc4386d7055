"""Constrained dynamics (10.40): consistent states, forward dynamics by the KKT system, and its identities.

With ``J = ∂f/∂q`` (m × n, the kept rows, full row rank) the motion follows from (10.40) and the
acceleration-level constraint ``f̈ = J q̈ + J̇ q̇ = 0``:

.. math::

    \\begin{bmatrix} a & -J^T \\\\ J & 0 \\end{bmatrix}
    \\begin{bmatrix} \\ddot q \\\\ \\lambda \\end{bmatrix} =
    \\begin{bmatrix} Q + \\tau - \\Gamma\\dot q\\dot q \\\\ -\\dot J\\dot q \\end{bmatrix}

(``a`` here is the engines' ``M``, ``Γ q̇ q̇ = h``, ``Q = −g``).  ``J`` and ``J̇ q̇`` come from the harness's
own kinematics of the constraints (:mod:`eombench.robots.constraints`), ``M``, ``h``, ``g`` from the method
being checked.  States are *consistent*: ``q`` on the constraint manifold (Gauss–Newton to machine
precision from a perturbed assembly), ``q̇`` in its tangent space (``q̇ = S ṗ``, ``S`` an orthonormal basis
of the null space of ``J``).

Checks on top of the exact ones of :mod:`eombench.benchmarks.harness.reduction`:

* the reactions do no work on admissible velocities: ``q̇ᵀ Q^r = 0`` with ``Q^r = a q̈ + Γ q̇ q̇ − Q − τ``;
* the reduced form in independent coordinates ``p`` (``q = q(p)`` on the manifold, ``S = ∂q/∂p``) is again
  form (10.9): ``a* = Sᵀ a S`` symmetric and positive definite, ``Γ*`` (``Sᵀ(a ∂S/∂p + Γ(S, S))``,
  symmetrized) the Christoffel symbols of ``a*`` — by central differences in ``p``, so within
  :data:`CHRISTOFFEL_TOLERANCE`;
* along a short motion under gravity with no drives (:func:`simulate`), energy and constraint drift stay
  within :data:`ENERGY_BOUND` and :data:`DRIFT_BOUND` — with joint damping, the energy plus the work the
  damping took out, ``∫ q̇·f_v q̇ dt``, integrated with the motion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import symengine as se

from eombench.benchmarks.harness.reduction import Check
from eombench.robots.assembly import length_scale, link_placements, numerics

CHRISTOFFEL_TOLERANCE = 1e-6
"""Relative tolerance of ``Γ* = Christoffel(a*)``: central differences with step 1e-5 (error ~1e-10 of the
entries' scale) on values read off at projected states."""
WORK_TOLERANCE = 1e-9
"""``|q̇ᵀ Q^r|`` relative to ``|q̇| |Q^r|``."""
ENERGY_BOUND = 1e-7
"""Energy drift over :data:`SIMULATED_SECONDS`, relative to the energy's scale (kinetic plus the range of
the potential), integrating with DOP853 at ``rtol = 1e-11``."""
DRIFT_BOUND = 1e-7
"""``max |f(q(t))|`` over the motion, relative to the model's length scale (no stabilization)."""
SIMULATED_SECONDS = 0.5


@dataclass(frozen=True)
class ConsistentState:
    """``q`` on the constraint manifold, ``q̇`` admissible, and the drives ``τ``."""

    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray


def consistent_states(robot, count: int, seed: int = 0, *, spread: float = 0.3) -> list[ConsistentState]:
    """Seeded consistent states near the robot's assembly: the assembly moved by ``spread`` (radians or
    metres × 0.1) in admissible directions, projected back onto ``f = 0``; rates admissible, drives random."""
    numeric = robot.numeric() if robot.is_parametric else robot
    N = numerics(numeric)
    rng = np.random.default_rng(seed + 7)
    q0 = np.asarray(numeric.assembly, dtype=float)
    scale = np.array([1.0 if j.is_revolute else 0.1 for j in numeric.joints])
    states: list[ConsistentState] = []
    for _ in range(count * 20):
        if len(states) == count:
            break
        S = N.tangent_basis(q0)
        q, residual = N.project(q0 + scale * (S @ rng.normal(scale=spread, size=S.shape[1])))
        if residual > 1e-13 or not _well_conditioned(N.J(q)):
            continue
        S = N.tangent_basis(q)
        qd = S @ rng.normal(size=S.shape[1])
        states.append(ConsistentState(q, qd, rng.normal(size=numeric.dof)))
    if len(states) < count:
        raise RuntimeError(f"{robot.name}: found only {len(states)} of {count} well-conditioned consistent states")
    return states


def _well_conditioned(J: np.ndarray) -> bool:
    sigma = np.linalg.svd(J, compute_uv=False)
    return bool(sigma.size == 0 or sigma[-1] > 1e-6 * max(1.0, sigma[0]))


def kkt_forward_dynamics(M, h, g, J, Jdot_qd, tau, reaction_jacobian=None) -> tuple[np.ndarray, np.ndarray]:
    """``q̈`` and ``λ`` of (10.40) with ``J q̈ + J̇ q̇ = 0``: ``M q̈ + h + g = τ + J_rᵀ λ``, ``J_r`` the
    multiplier terms' Jacobian (``reaction_jacobian``, a method's own; ``J`` by default)."""
    n, m = M.shape[0], J.shape[0]
    J_r = J if reaction_jacobian is None else reaction_jacobian
    K = np.block([[M, -J_r.T], [J, np.zeros((m, m))]])
    solution = np.linalg.solve(K, np.concatenate([tau - h - g, -Jdot_qd]))
    return solution[:n], solution[n:]


def multipliers_from_reaction(J: np.ndarray, reaction: np.ndarray) -> np.ndarray:
    """Our ``λ`` (kept rows) from a generalized reaction ``Q^r = Jᵀ λ`` an engine gives in its own rows."""
    return np.linalg.lstsq(J.T, reaction, rcond=None)[0]


def engine_dynamics(engine, states: list[ConsistentState]) -> tuple[np.ndarray, np.ndarray, str]:
    """An open engine's constrained ``q̈[s]`` and ``λ[s]`` at the states, ``λ`` in eombench's rows (from its
    generalized reaction, :func:`multipliers_from_reaction`), and how it solved them; raises
    :class:`~eombench.benchmarks.engines.base.ConstraintsUnsupported` for an engine without constraints."""
    N = numerics(engine.robot)
    results = [engine.constrained_dynamics(s.q, s.qd, s.tau) for s in states]
    lam = np.array([multipliers_from_reaction(N.J(s.q), r.reaction) for s, r in zip(states, results)])
    return np.array([r.qdd for r in results]), lam, results[0].method


# ---------------------------------------------------------------------------
# A formed result's own terms at given states
# ---------------------------------------------------------------------------


@dataclass
class Terms:
    """``M``, ``h = C q̇``, ``g`` and the multiplier terms ``J`` of one formed result at states (from its
    residual graph)."""

    M: np.ndarray   # (S, n, n)
    h: np.ndarray   # (S, n)
    g: np.ndarray   # (S, n)
    J: np.ndarray   # (S, m, n): the method's own J[ν, γ] = −∂E_γ/∂λ_ν


def formed_terms(graph, robot, q: np.ndarray, qd: np.ndarray) -> Terms:
    """``M``, ``h``, ``g`` and ``J`` at ``(q[s], q̇[s])`` from the residual graph ``E(q, q̇, q̈, τ, λ)``:
    ``E(q, q̇, e_α) − E(q, q̇, 0)`` are the columns of ``M``, ``E(q, q̇, 0) = h + g``, ``E(q, 0, 0) = g`` and
    ``E(q, 0, 0, λ = e_ν) − g = −J[ν]`` (τ = 0; λ = 0 but in the last probes)."""
    n, m = robot.dof, robot.constraint_rows
    S = q.shape[0]
    K = n + 2 + m                               # q̈ = e_α (n), q̈ = 0, q̇ = 0, and λ = e_ν (m) at rest
    values = {}
    rest = np.zeros(K, dtype=bool)
    rest[n + 1:] = True
    for i in range(n):
        values[f"q{i + 1}"] = np.repeat(q[:, i], K)
        rates = np.repeat(qd[:, i], K).reshape(S, K)
        rates[:, rest] = 0.0
        values[f"dq{i + 1}"] = rates.ravel()
        acc = np.zeros((S, K))
        acc[:, i] = 1.0
        values[f"ddq{i + 1}"] = acc.ravel()
        values[f"tau{i + 1}"] = 0.0
    for k in range(m):
        multiplier = np.zeros((S, K))
        multiplier[:, n + 2 + k] = 1.0
        values[f"lam{k + 1}"] = multiplier.ravel()
    values.update({str(k): float(v) for k, v in robot.parameters.items()})
    out = graph.evaluate(values, "float")
    E = np.array([np.broadcast_to(np.asarray(o, dtype=float), (S * K,)).reshape(S, K) for o in out])  # (n, S, K)
    base = E[:, :, n]                                                       # h + g
    M = np.transpose(E[:, :, :n] - base[:, :, None], (1, 0, 2))             # M[s, γ, α]
    g = E[:, :, n + 1].T
    J = -np.transpose(E[:, :, n + 2:] - E[:, :, n + 1:n + 2], (1, 2, 0))  # J[s, ν, γ]
    return Terms(M=M, h=base.T - g, g=g, J=J)


def method_dynamics(graph, robot, states: list[ConsistentState]) -> tuple[np.ndarray, np.ndarray, Terms]:
    """``q̈[s]``, ``λ[s]`` of a formed result at consistent states: the KKT system of its own (10.40) —
    its ``M``, ``h``, ``g`` and its own multiplier terms ``J_m`` — with the constraint at acceleration level
    from the harness (``J q̈ = −J̇ q̇``): ``M q̈ + h + g = τ + J_mᵀ λ``.  A method whose multiplier terms are
    wrong gets accelerations and multipliers that the engines refute."""
    N = numerics(robot)
    q = np.array([s.q for s in states])
    qd = np.array([s.qd for s in states])
    terms = formed_terms(graph, robot, q, qd)
    qdd, lam = [], []
    for k, s in enumerate(states):
        a, l_ = kkt_forward_dynamics(terms.M[k], terms.h[k], terms.g[k], N.J(s.q), N.Jdot_qd(s.q, s.qd), s.tau,
                                     reaction_jacobian=terms.J[k])
        qdd.append(a)
        lam.append(l_)
    return np.array(qdd), np.array(lam), terms


# ---------------------------------------------------------------------------
# Physical identities
# ---------------------------------------------------------------------------


def reactions_do_no_work(name: str, robot, states, qdd, terms: Terms) -> Check:
    """``q̇ᵀ Q^r = 0``: the generalized reaction ``Q^r = M q̈ + h + g − τ`` is orthogonal to admissible rates."""
    worst = 0.0
    for k, s in enumerate(states):
        reaction = terms.M[k] @ qdd[k] + terms.h[k] + terms.g[k] - s.tau
        scale = max(np.linalg.norm(s.qd) * np.linalg.norm(reaction), 1e-300)
        worst = max(worst, abs(float(s.qd @ reaction)) / scale)
    ok = worst <= WORK_TOLERANCE
    return Check(name, "reactions do no work on admissible velocities (q̇ᵀ Q^r = 0)", ok,
                 f"largest |q̇ᵀ Q^r| / (|q̇| |Q^r|) = {worst:.3g}" + ("" if ok else f" > {WORK_TOLERANCE:g}"))


def _independent_split(J: np.ndarray) -> tuple[list[int], list[int]]:
    """Independent and dependent coordinates: the dependent ones are the pivot columns of ``J``
    (QR with column pivoting), whose block is then the best-conditioned to solve for."""
    import scipy.linalg  # 0.22 s, only in the checks that use it

    _, _, pivots = scipy.linalg.qr(J, pivoting=True)
    m = J.shape[0]
    return sorted(pivots[m:].tolist()), sorted(pivots[:m].tolist())


def reduced_form_checks(name: str, robot, canonical_at: Callable, states: list[ConsistentState],
                        step: float = 1e-5) -> list[Check]:
    """The reduced form in independent coordinates is form (10.9): ``a*`` symmetric positive definite
    and ``Γ*`` its Christoffel symbols.  ``canonical_at(q[S, n])`` gives the method's ``a``, ``Γ^s``, ``Q``."""
    N = numerics(robot)
    worst_sym, smallest, worst_christoffel = 0.0, math.inf, 0.0
    for s in states[:3]:
        independent, dependent = _independent_split(N.J(s.q))
        k = len(independent)

        def on_manifold(p):
            """``q(p)``: the independent coordinates set to ``p``, the dependent ones solved for."""
            q = s.q.copy()
            q[independent] = p
            for _ in range(50):
                residual = N.f(q)
                if np.max(np.abs(residual), initial=0.0) < 1e-15:
                    break
                q[dependent] -= np.linalg.solve(N.J(q)[:, dependent], residual)
            return q

        def basis(q):
            """``S = ∂q/∂p = [I; −J_d⁻¹ J_i]`` in the coordinates' order."""
            J = N.J(q)
            S = np.zeros((robot.dof, k))
            S[independent, :] = np.eye(k)
            S[dependent, :] = -np.linalg.solve(J[:, dependent], J[:, independent])
            return S

        p0 = s.q[independent]
        # points p0 ± h e_β, and p0, in one call to the method's values
        points = [p0] + [p0 + sign * step * np.eye(k)[b] for b in range(k) for sign in (1, -1)]
        qs = np.array([on_manifold(p) for p in points])
        canonical = canonical_at(qs)
        a = np.transpose(np.asarray(canonical.a, dtype=float), (0, 2, 1))          # M[s, γ, α]
        G = np.asarray(canonical.gamma, dtype=float)                                # Γ[s, α, β, γ]
        Ss = [basis(q) for q in qs]
        a_star = [S.T @ M @ S for S, M in zip(Ss, a)]
        A = a_star[0]
        worst_sym = max(worst_sym, float(np.max(np.abs(A - A.T))) / max(float(np.max(np.abs(A))), 1e-300))
        smallest = min(smallest, float(np.linalg.eigvalsh(0.5 * (A + A.T))[0]))
        dS = [(Ss[1 + 2 * b] - Ss[2 + 2 * b]) / (2 * step) for b in range(k)]        # ∂S/∂p^β
        da = [(a_star[1 + 2 * b] - a_star[2 + 2 * b]) / (2 * step) for b in range(k)]  # ∂a*/∂p^β
        S0, M0, G0 = Ss[0], a[0], G[0]
        gamma_star = np.zeros((k, k, k))                         # Γ*[α, β, γ]
        for al in range(k):
            for be in range(k):
                inertial = S0.T @ M0 @ dS[be][:, al]
                quadratic = np.einsum("abg,a,b->g", G0, S0[:, al], S0[:, be]) @ S0
                gamma_star[al, be] = inertial + quadratic
        gamma_star = 0.5 * (gamma_star + np.transpose(gamma_star, (1, 0, 2)))
        christoffel = np.zeros((k, k, k))
        for al in range(k):
            for be in range(k):
                for g in range(k):
                    christoffel[al, be, g] = 0.5 * (da[be][al, g] + da[al][be, g] - da[g][al, be])
        scale = max(float(np.max(np.abs(gamma_star))), float(np.max(np.abs(A))), 1e-300)
        worst_christoffel = max(worst_christoffel, float(np.max(np.abs(gamma_star - christoffel))) / scale)
    return [
        Check(name, "reduced a* = Sᵀ a S symmetric", worst_sym <= 1e-12, f"largest relative asymmetry {worst_sym:.3g}"),
        Check(name, "reduced a* positive definite", smallest > 0, f"smallest eigenvalue {smallest:.6g}"),
        Check(name, "reduced Γ* = Christoffel symbols of a*", worst_christoffel <= CHRISTOFFEL_TOLERANCE,
              f"largest difference {worst_christoffel:.3g} of the entries' scale (central differences, "
              f"tolerance {CHRISTOFFEL_TOLERANCE:g})"),
    ]


def potential_energy(robot) -> Callable:
    """``Π(q) = −Σ m_i g·r_Ci``, from the harness's own kinematics, compiled (``Π(q)`` of a float array).

    In SymEngine (as :func:`~eombench.robots.assembly.constraint_graph`): sympy's placements of a long
    chain swell with every joint."""

    q = [se.Symbol(f"q{k + 1}") for k in range(robot.dof)]
    frames = link_placements(robot, q, se)
    g = se.Matrix(robot.gravity)
    Pi = se.Integer(0)
    for k, link in enumerate(robot.links[1:], start=1):
        R, p = frames[k]
        Pi -= se.sympify(link.mass) * (g.T * (p + R * se.Matrix(link.com)))[0]
    compiled = se.Lambdify(q, [Pi], cse=True)
    return lambda qv: float(compiled(np.asarray(qv, dtype=float).reshape(len(q)))[0])


@dataclass
class Motion:
    """A simulated motion: energy drift and constraint drift, relative, and the path for pictures."""

    t: np.ndarray
    q: np.ndarray
    energy_drift: float
    constraint_drift: float


def simulate(graph, robot, state: ConsistentState, seconds: float = SIMULATED_SECONDS, frames: int = 25) -> Motion:
    """Integrate (10.40) under gravity with no drives from ``state`` (DOP853, ``rtol = 1e-11``); the KKT
    accelerations of :func:`method_dynamics` (the formed result's ``M``, ``h``, ``g`` and multiplier terms,
    the harness's ``J`` at acceleration level), no stabilization.

    Joint friction: the viscous part stays in the motion, and the work it does, ``W = ∫ q̇·f_v q̇ dt``, is
    integrated beside it, so that ``E + W`` is what must stay constant; the dry part ``f_c sgn q̇`` is taken out
    of ``h`` (the model's, :meth:`~eombench.robots.model.Robot.friction_forces`) — its sign makes a joint stick,
    which an integrator of (10.40) does not resolve, and the check is of the bodies' dynamics."""
    from scipy.integrate import solve_ivp  # 0.36 s, only for a simulated motion

    numeric = robot.numeric() if robot.is_parametric else robot     # the graph keeps robot's parameters
    N = numerics(numeric)
    n = robot.dof
    Pi = potential_energy(numeric)
    zero = np.zeros(n)
    dry = numeric.has_joint_dynamics("friction")

    def rhs(_, x):
        q, qd = x[:n], x[n:2 * n]
        terms = formed_terms(graph, robot, q[None, :], qd[None, :])
        h = terms.h[0] - numeric.friction_forces(qd, viscous=False) if dry else terms.h[0]
        qdd, _ = kkt_forward_dynamics(terms.M[0], h, terms.g[0], N.J(q), N.Jdot_qd(q, qd), zero,
                                      reaction_jacobian=terms.J[0])
        return np.concatenate([qd, qdd, [qd @ numeric.friction_forces(qd, dry=False)]])      # dW/dt = q̇·f_v q̇

    def energy(q, qd):
        M = formed_terms(graph, robot, q[None, :], qd[None, :]).M[0]
        return 0.5 * qd @ M @ qd + float(Pi(q))

    t_eval = np.linspace(0.0, seconds, frames)
    solution = solve_ivp(rhs, (0.0, seconds), np.concatenate([state.q, state.qd, [0.0]]), method="DOP853",
                         rtol=1e-11, atol=1e-12, t_eval=t_eval)
    qs, qds, work = solution.y[:n].T, solution.y[n:2 * n].T, solution.y[2 * n]
    energies = np.array([energy(q, qd) for q, qd in zip(qs, qds)]) + work         # E + the damping's work
    potentials = np.array([float(Pi(q)) for q in qs])
    kinetic = energies - work - potentials
    scale = max(float(np.max(np.abs(kinetic))) + float(np.ptp(potentials)), 1e-300)
    drift = max(float(np.max(np.abs(N.f(q)), initial=0.0)) for q in qs) / length_scale(numeric)
    return Motion(solution.t, qs, float(np.max(np.abs(energies - energies[0]))) / scale, drift)


def motion_checks(name: str, motion: Motion) -> list[Check]:
    return [
        Check(name, f"energy conserved along {SIMULATED_SECONDS:g} s under gravity",
              motion.energy_drift <= ENERGY_BOUND,
              f"relative energy drift {motion.energy_drift:.3g} (bound {ENERGY_BOUND:g})"),
        Check(name, f"constraints kept along {SIMULATED_SECONDS:g} s under gravity",
              motion.constraint_drift <= DRIFT_BOUND,
              f"largest |f| {motion.constraint_drift:.3g} of the length scale (bound {DRIFT_BOUND:g})"),
    ]
