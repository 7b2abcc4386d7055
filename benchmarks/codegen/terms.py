"""The four functions a user evaluates, read off a formed (10.9) on the method's own backend.

In robotics notation (10.9) is ``M(q) q̈ + C(q, q̇) q̇ + g(q) = τ`` with

=====================  =================================================================  ============
function               from the formed result                                             output
=====================  =================================================================  ============
``inverse_dynamics``   ``τ_γ = E_γ(q, q̇, q̈, τ = 0) = Σ a_αγ q̈^α + ΣΣ Γ_αβ,γ q̇^α q̇^β − Q_γ``  ``tau[γ]``
``mass_matrix``        ``M[γ][α] = a_αγ = ∂E_γ/∂q̈^α`` (10.8)                               ``M[γ*n+α]``
``coriolis``           ``C[γ][α] = Σ_β Γ_αβ,γ q̇^β = ½ ∂E_γ/∂q̇^α`` (10.6)                    ``C[γ*n+α]``
``gravity``            ``g_γ = −Q_γ = E_γ(q, 0, 0, 0)`` (10.10)                               ``g[γ]``
=====================  =================================================================  ============

The inverse dynamics is the method's own residual, so each method's route shows in what
it costs to evaluate (Newton–Euler's recursion is linear in ``n`` before any CSE, the
Lagrangian's derivatives are not).  What a method forms itself is used for the other three —
``a`` for the mass matrix (the general laws, the metric route, the composite rigid bodies'
recursion), ``Γ`` or its own ``C = Γ q̇`` for the Coriolis matrix, ``Q`` for gravity; the rest
are the derivatives of its residuals on its backend.  ``E`` has passed the reduction to form (10.9) wherever the
harness generates code from it, so ``½ ∂E/∂q̇`` is linear in ``q̇`` and equals ``Γ^s q̇``
with the symmetric ``Γ^s`` — the Christoffel symbols — which makes ``Ṁ − 2C``
skew-symmetric.  ``M`` is symmetric (checked by the reduction): its entries below the
diagonal are the same expressions as those above, so each is evaluated once.

A constrained robot (10.40) gives the functions of its tree: ``λ = 0``.

Armature and joint friction.  The rotors' armature is on the diagonal of ``mass_matrix`` (it is in ``a``).  The
joints' friction ``D_γ = f_v q̇^γ + f_c sgn q̇^γ`` (:func:`~eombench.methods.kinematics.joint_friction`, the
model's, which the reduction checked the residuals carry) is in ``inverse_dynamics`` — the method's own
residual — and nowhere else: ``τ = M q̈ + C q̇ + g + D(q̇)``.  ``coriolis`` is read off ``τ − D``
(``½ ∂D/∂q̇ = ½ f_v`` is no Christoffel symbol), ``gravity`` is friction-free (``sgn 0 = 0``).

With the base parameters (:func:`with_base_regressor`, ``codegen --regressor``, ``evaluate --regressor``) a fifth
function: ``base_regressor(q, qd, qdd, Yb)``, ``Y_b`` of ``τ = Y_b π_b`` (``n × b``, row-major: the columns of ``Y``
of the base set, :mod:`~eombench.benchmarks.harness.base_parameters`), from the method's regressor on the same
backend — its own route, or read off its equations (:mod:`~eombench.benchmarks.harness.regressor`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from eombench.benchmarks.harness.canonical import inverse_dynamics, mass_and_gravity
from eombench.methods.base import Formed, Regressor
from eombench.methods.kinematics import joint_friction

FUNCTIONS = ("inverse_dynamics", "mass_matrix", "coriolis", "gravity")
"""The generated functions of (10.9), in the order of the header."""

BASE_REGRESSOR = "base_regressor"
"""The fifth function, ``Y_b`` of the base parameters, where it is asked for (:func:`with_base_regressor`)."""

SIGNATURES = {
    "inverse_dynamics": (("q", "qd", "qdd"), "tau"),
    "mass_matrix": (("q",), "M"),
    "coriolis": (("q", "qd"), "C"),
    "gravity": (("q",), "g"),
    BASE_REGRESSOR: (("q", "qd", "qdd"), "Yb"),
}
"""Inputs (arrays of ``n`` doubles) and output array of each function."""


@dataclass
class Function:
    """One function: its inputs, its output array and the expressions of the output, row-major."""

    name: str
    inputs: tuple[str, ...]
    output: str
    shape: tuple[int, ...]
    expressions: list


@dataclass
class Terms:
    """The four functions of one formed result, and the symbols their inputs bind."""

    formed: Formed
    functions: dict[str, Function]
    symbols: dict[str, list]
    """Input array name (``q``, ``qd``, ``qdd``) -> the backend symbols of its entries."""
    seconds: float
    eliminated: dict = field(default_factory=dict, repr=False)
    """A printer's CSE of each function, kept so that the C and the Python target share one."""

    @property
    def n(self) -> int:
        return self.formed.robot.dof

    @property
    def names(self) -> tuple[str, ...]:
        """The functions, in the order of the header: the four of (10.9), then ``base_regressor`` if there is one."""
        return tuple(self.functions)

    @property
    def base_parameters(self) -> int | None:
        """``b``, the width of ``base_regressor``; ``None`` without it."""
        f = self.functions.get(BASE_REGRESSOR)
        return None if f is None else f.shape[1]

    @property
    def backend(self):
        return self.formed.backend


def evaluation_terms(formed: Formed) -> Terms:
    """The four functions of the module docstring, as expressions on ``formed``'s backend."""
    start = time.perf_counter()
    b, x, n = formed.backend, formed.coordinates, formed.robot.dof
    tau = inverse_dynamics(formed)
    mass, gravity = mass_and_gravity(formed, tau)                      # [γ][α], [γ]: its own a, Q where formed
    with b.formation_context():
        if formed.coriolis_matrix is not None:
            coriolis = formed.coriolis_matrix                          # [γ][α], its own C = Γ q̇
        elif formed.christoffel is not None:
            G = formed.christoffel
            coriolis = [[sum(((G[al][be][g] + G[be][al][g]) / 2 * x.qd[be] for be in range(n)), b.zero)
                         for al in range(n)] for g in range(n)]       # [γ][α]
        else:
            half = b.constant(1) / 2
            friction = joint_friction(formed.robot, b, x.qd)                # C = ½ ∂(τ − D)/∂q̇
            rigid = [t - friction[g] if g in friction else t for g, t in enumerate(tau)]
            coriolis = [[half * e for e in row] for row in b.jacobian(rigid, x.qd)]
    symmetric = [mass[min(g, al)][max(g, al)] for g in range(n) for al in range(n)]
    functions = {
        "inverse_dynamics": tau,
        "mass_matrix": symmetric,
        "coriolis": [e for row in coriolis for e in row],
        "gravity": gravity,
    }
    out = {name: Function(name, *SIGNATURES[name], (n, n) if name in ("mass_matrix", "coriolis") else (n,), exprs)
           for name, exprs in functions.items()}
    return Terms(formed, out, {"q": list(x.q), "qd": list(x.qd), "qdd": list(x.qdd)}, time.perf_counter() - start)


def with_base_regressor(terms: Terms, regressor: Regressor, base: tuple[int, ...]) -> Terms:
    """``terms`` and the fifth function ``base_regressor``: the columns ``base`` (the base set's pivots) of
    ``regressor``, formed on the same backend *instance* as ``terms`` (so that its coordinates are the same symbols:
    CasADi's are one instance's)."""
    start = time.perf_counter()
    n = terms.n
    expressions = [regressor.Y[g][j] for g in range(n) for j in base]
    functions = {**terms.functions,
                 BASE_REGRESSOR: Function(BASE_REGRESSOR, *SIGNATURES[BASE_REGRESSOR], (n, len(base)), expressions)}
    return Terms(terms.formed, functions, terms.symbols, terms.seconds + time.perf_counter() - start)
