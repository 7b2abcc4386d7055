"""The regressor ``Y = ∂τ/∂π`` of a formed result: read off its equations, and checked.

(10.9) is linear in the bodies' standard parameters ``π`` (:mod:`eombench.robots.inertial`): ``τ = Y(q, q̇, q̈) π``.
A method with a route of its own to ``Y`` (:attr:`~eombench.methods.base.Formed.regressor`: Newton–Euler's per-body
regressors) gives it; every other method's ``Y`` is read off its equations on its backend, formed on the robot
whose bodies carry ``m``, ``c``, ``J_C`` as symbols (the ``regressor`` target does that):
``τ = Y_m m + Y_h m c + Y_I (J_C + m [c]ₓ[c]ₓᵀ)``, so

.. math::

    Y_I = \\frac{\\partial\\tau}{\\partial J_C}, \\qquad
    Y_h = \\frac{\\partial\\tau}{\\partial c}\\Big|_{c = 0,\\, m = 1}, \\qquad
    Y_m = \\frac{\\partial\\tau}{\\partial m}\\Big|_{c = 0}

(each derivative taken at ``m = 1``, ``c = 0``, ``J_C = 0``, where it is free of the parameters), and the joints'
columns (armature, viscous and dry friction, :data:`~eombench.robots.inertial.JOINT_PARAMETERS`) ``∂τ/∂I_a``,
``∂τ/∂f_v``, ``∂τ/∂f_c`` — free of every parameter already (``q̈^γ``, ``q̇^γ``, ``sgn q̇^γ`` for a method that forms
them right).

The check (:func:`linearity_check`) is the identity itself, on the graph: ``τ − Y π ≡ 0`` with ``τ`` the method's
own equations (its ordinary formation, not the route that formed ``Y``) and ``π`` computed from random ``m``, ``c``,
``J_C`` — exactly, at rational states and rational parameters, on an exactly rigid robot
(:meth:`~eombench.robots.model.Robot.exact`) for the exact backends; in float64 within a tolerance for CasADi.
:func:`evaluate_regressor` gives ``Y`` at float states, to compare with Pinocchio's
``computeJointTorqueRegressor`` (:meth:`~eombench.benchmarks.engines.pinocchio_engine.PinocchioEngine.regressor`).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from eombench.benchmarks.harness.canonical import inverse_dynamics
from eombench.benchmarks.harness.reduction import Check
from eombench.graph import dag
from eombench.methods.base import Formed, Regressor
from eombench.notation import label
from eombench.robots.inertial import (
    JOINT_PARAMETERS,
    BodySymbols,
    carries_inertial_symbols,
    joint_blocks,
    joint_symbol,
    parameter_bodies,
    standard_parameters,
)

LINEARITY = "τ = Y π (the equations linear in the standard parameters)"
"""The name of :func:`linearity_check`."""

FLOAT_TOLERANCE = 1e-9
"""``τ − Y π`` relative to the largest ``|τ|`` at a state, in float64 (CasADi)."""


def regressor_terms(formed: Formed) -> Regressor:
    """``Y`` of a formed result: the method's own (:attr:`~eombench.methods.base.Formed.regressor`), or read off its
    inverse dynamics on its backend (the module docstring).  The formation must be the ``regressor`` target's, on
    the robot with inertial symbols."""
    if formed.regressor is not None:
        return formed.regressor
    robot, b = formed.robot, formed.backend
    if not carries_inertial_symbols(robot):
        raise ValueError(f"the regressor is read off a formation on the robot with inertial symbols; form "
                         f"'{robot.name}' with target='regressor'")
    symbols = [BodySymbols.of(i) for i in parameter_bodies(robot)]
    joints = joint_symbols(robot)
    variables = [b.constant(s) for body in symbols for s in body.all] + [b.constant(s) for s in joints]   # π's order
    at = {b.constant(s): b.zero for s in joints}
    for body in symbols:
        at[b.constant(body.m)] = b.constant(1)
        at.update({b.constant(s): b.zero for s in (*body.c, *body.J)})
    tau = inverse_dynamics(formed)
    with b.formation_context():
        derivatives = b.jacobian(tau, variables)                          # [γ][j]: ∂τ_γ/∂(m, c, J_C)
        Y = [[e if b.is_zero(e) else b.substitute(e, at) for e in row] for row in derivatives]
    return Regressor(Y)


def joint_symbols(robot) -> list:
    """The symbols of the joints' parameters of a robot with inertial symbols, in the order of ``π``'s joint
    columns (:func:`~eombench.robots.inertial.joint_blocks`)."""
    return [joint_symbol(head, block.index) for block in joint_blocks(robot)
            for head, name in JOINT_PARAMETERS if name in block.fields]


def regressor_expressions(Y: Regressor) -> list:
    """``Y`` row-major (``Y[γ][j]`` at ``γ p + j``): the order of the ``regressor`` target's graph and values."""
    return [e for row in Y.Y for e in row]


def evaluate_regressor(graph: dag.Graph, n: int, q, qd, qdd) -> np.ndarray:
    """``Y[s]`` (``S × n × p``) at float states, from the graph of :func:`regressor_expressions`."""
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    values = {}
    for i in range(n):
        values[f"q{i + 1}"], values[f"dq{i + 1}"], values[f"ddq{i + 1}"] = q[:, i], qd[:, i], qdd[:, i]
    S = q.shape[0]
    out = graph.evaluate(values, "float")
    flat = np.array([np.broadcast_to(np.asarray(v, dtype=float), (S,)) for v in out]).T      # (S, n p)
    return flat.reshape(S, n, -1)


def state_inputs(revolute, t, qd, qdd, exact: bool = True) -> tuple[dict, dict]:
    """The graph's inputs at states given as ``t``, ``q̇``, ``q̈`` (``S × n`` each): ``exact`` — rationals, a revolute
    ``q = 2 atan t`` at the rational point ``cos = (1 − t²)/(1 + t²)``, ``sin = 2t/(1 + t²)`` of the unit circle
    (and, outside ``sin`` and ``cos``, a rational within 1e-6 of ``2 atan t``), a prismatic ``q = t``; else float64,
    ``q = 2 atan t`` or ``t``.  ``(values, cos_sin)`` for :meth:`~eombench.graph.dag.Graph.evaluate`."""
    values, cos_sin = {}, {}
    kind = object if exact else float
    for i, turns in enumerate(revolute):
        name, column = f"q{i + 1}", t[:, i]
        if turns and exact:
            pairs = [dag.rational_angle(x) for x in column]
            cos_sin[name] = (np.array([c for c, _ in pairs], dtype=object),
                             np.array([s for _, s in pairs], dtype=object))
            values[name] = np.array([dag._rational(Fraction(2 * np.arctan(float(x))).limit_denominator(10 ** 6))
                                     for x in column], dtype=object)
        else:
            values[name] = np.array([2 * np.arctan(float(x)) for x in column] if turns else column, dtype=kind)
        values[f"dq{i + 1}"] = np.asarray(qd[:, i], dtype=kind)
        values[f"ddq{i + 1}"] = np.asarray(qdd[:, i], dtype=kind)
    return values, cos_sin


def _tau_graph(ordinary: Formed) -> dag.Graph:
    """``τ(q, q̇, q̈)`` of a formation's equations on the graph: the residuals at ``τ = 0``, ``λ = 0``."""
    x = ordinary.coordinates
    return dag.with_zeros(ordinary.backend.graph(ordinary.residuals), [str(s) for s in list(x.tau) + list(x.lam)])


def linearity_check(ordinary: Formed, Y: Regressor, *, states: int = 2, seed: int = 0, exact: bool | None = None,
                    name: str | None = None) -> Check:
    """``τ − Y π ≡ 0``: the method's own equations ``ordinary`` (formed on the robot with inertial symbols, exact
    numbers for the exact check) against ``Y`` at ``states`` random states and random parameters, ``π`` from the
    parameters' ``m``, ``c``, ``J_C`` (:func:`~eombench.robots.inertial.standard_parameters`).

    ``exact`` (default: the backend's :attr:`~eombench.methods.algebra.Backend.exact`): rational ``q`` on the unit
    circle (``cos = (1 − t²)/(1 + t²)``, ``sin = 2t/(1 + t²)``), rational rates and parameters, equality; else
    float64, each ``|τ − Y π|`` within :data:`FLOAT_TOLERANCE` of the largest ``|τ|`` at its state."""
    robot, b = ordinary.robot, ordinary.backend
    name = name or ordinary.method
    exact = b.exact if exact is None else exact
    n = robot.dof
    rng = np.random.default_rng(seed + 104729)
    tau_graph = _tau_graph(ordinary)
    Y_graph = b.graph(regressor_expressions(Y))
    p = len(Y.Y[0]) if Y.Y else 0
    symbols = [BodySymbols.of(i) for i in parameter_bodies(robot)]
    joints = joint_symbols(robot)
    if p != 10 * len(symbols) + len(joints):
        joint_text = f", and {len(joints)} of the joints' armature and friction" if joints else ""
        return Check(name, LINEARITY, False, f"Y has {p} columns; the robot's standard parameters are "
                                             f"{10 * len(symbols) + len(joints)} (ten per body with mass{joint_text})")

    def draw(low, high, nonzero=True):
        while True:
            value = Fraction(int(rng.integers(int(low * 8), int(high * 8) + 1)), int(rng.integers(1, 9)))
            if not nonzero or value not in (0, 1, -1):
                return dag._rational(value) if exact else float(value)

    def drawn_array(low, high):
        return np.array([[draw(low, high) for _ in range(n)] for _ in range(states)], dtype=object)

    t, qd, qdd = drawn_array(-2, 2), drawn_array(-3, 3), drawn_array(-3, 3)
    values, cos_sin = state_inputs([j.is_revolute for j in robot.joints], t, qd, qdd, exact)
    pi = []
    for body in symbols:
        drawn = {s: np.array([draw(-3, 3) for _ in range(states)], dtype=object if exact else float) for s in body.all}
        values.update({str(s): v for s, v in drawn.items()})
        J = body.tensor()
        pi += standard_parameters(drawn[body.m], [drawn[s] for s in body.c], [[drawn[s] for s in row] for row in J])
    for s in joints:                                      # a joint's parameter is its own column's coefficient
        pi.append(np.array([draw(0, 3) for _ in range(states)], dtype=object if exact else float))
        values[str(s)] = pi[-1]
    number = "exact" if exact else "float"
    try:
        tau = [np.broadcast_to(np.asarray(v, dtype=object if exact else float), (states,))
               for v in tau_graph.evaluate(values, number, cos_sin=cos_sin or None)]
        Yv = [np.broadcast_to(np.asarray(v, dtype=object if exact else float), (states,))
              for v in Y_graph.evaluate(values, number, cos_sin=cos_sin or None)]
    except dag.NotExact as error:
        return Check(name, LINEARITY, False, f"the equations or Y cannot be evaluated exactly ({error}); form the "
                                             "exactly rigid robot (Robot.exact()) on sympy or symengine")
    bad = []
    for s in range(states):
        scale = max(abs(float(t[s])) for t in tau) or 1.0
        for g in range(n):
            Ypi = sum((Yv[g * p + j][s] * pi[j][s] for j in range(p)), 0)
            residue = tau[g][s] - Ypi
            if (residue != 0) if exact else not abs(float(residue)) <= FLOAT_TOLERANCE * scale:
                bad.append((g, s, tau[g][s], Ypi))
    if not bad:
        return Check(name, LINEARITY, True, "exactly, at rational states and parameters" if exact else
                     f"float64, within {FLOAT_TOLERANCE:g} of the largest |τ|")
    g, s, t, ypi = bad[0]
    return Check(name, LINEARITY, False,
                 f"{label('τ', (g,))} of the equations is {float(t):.17g} but (Y π)_{g + 1} is {float(ypi):.17g} at "
                 f"random state {s} ({len(bad)} of {states * n} entries differ"
                 f"{'' if exact else f' beyond {FLOAT_TOLERANCE:g} relative'})")


__all__ = ["FLOAT_TOLERANCE", "LINEARITY", "evaluate_regressor", "joint_symbols", "linearity_check",
           "regressor_expressions",
           "regressor_terms", "state_inputs"]
