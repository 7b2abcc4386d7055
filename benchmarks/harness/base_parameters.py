"""The base parameters, found exactly: the identifiable combinations of the standard parameters ``π``.

Not every column of ``Y`` is identifiable (THEORY.md, "Linear in the inertial parameters"): some are zero for every
motion, some are linear combinations of others.  The base parameters are a maximal independent set of columns:
``Y π = Y_b π_b`` with ``π_b = K π``, their number the rank of ``Y`` stacked over generic states.

Found here exactly, as Gautier's QR route finds them numerically (Gautier 1990), but with no tolerance: ``Y`` is
evaluated at random rational states of the exactly rigid robot (``q`` at rational points of the unit circle,
``cos = (1 − t²)/(1 + t²)``, ``sin = 2t/(1 + t²)``; rational ``q̇``, ``q̈``), the rows are stacked state by state
and brought to reduced row echelon form in rational arithmetic (gmpy2 ``mpq``), with the pivots taken column by
column in the order of ``π`` (body 1 first, Pinocchio's order within a body).  The pivot columns are the base
set — the leftmost independent columns, so a parameter of a body is kept and the dependent ones of the bodies
beyond it are regrouped into it, as Khalil & Dombre's rules regroup (ch. 12: ``M_{j−1} + M_j``, ``XX_j − YY_j``) —
and the rows of the echelon form are ``K`` itself: column ``j`` of the stacked ``Y`` is ``Σ_b K_bj`` (pivot column
``b``), so ``Y π = Y_b (K π)``.  States are added until the rank has not grown over :data:`EXTRA_STATES` more
(a rank found at random rational points is the generic rank unless the points fall on a polynomial's zero set:
probability zero, Schwartz–Zippel).

:func:`numeric_rank` is the check against Pinocchio: the rank by SVD of its regressors stacked at the same states
(in float64), and how far its regressor is from ``Y_b K`` there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.reduction import Check
from eombench.benchmarks.harness.regressor import (
    evaluate_regressor,
    linearity_check,
    regressor_expressions,
    regressor_terms,
    state_inputs,
)
from eombench.graph import dag
from eombench.methods.backends import get_backend
from eombench.methods.base import Formed, Regressor
from eombench.methods.registry import get_method
from eombench.robots.inertial import InertialParameters, inertial_parameters, with_inertial_symbols

EXTRA_STATES = 3
"""States stacked after the last one that raised the rank, before the rank is taken as found."""

SEED = 2024
"""The seed of the rational states."""


@dataclass
class BaseParameters:
    """The base set of a robot's standard parameters (:data:`names`, one per column of ``Y``).

    ``base[b]`` is the index in ``π`` of the ``b``-th base parameter (its pivot), ``K[b][j]`` the exact rational
    coefficient of ``π_j`` in ``π_b = K π`` (``K[b][base[b]] = 1``, zero on the other base columns).
    """

    names: tuple[str, ...]
    base: tuple[int, ...]
    K: list[list[Fraction]]
    states: int
    """How many states were stacked (``states × n`` rows)."""
    t: np.ndarray = field(repr=False, default=None)
    """The states, as ``(t, q̇, q̈)`` rational arrays ``(S, n)`` each (``q = 2 atan t`` for a revolute joint)."""
    qd: np.ndarray = field(repr=False, default=None)
    qdd: np.ndarray = field(repr=False, default=None)
    revolute: tuple[bool, ...] = ()

    @property
    def rank(self) -> int:
        return len(self.base)

    @property
    def count(self) -> int:
        return len(self.base)

    @property
    def base_names(self) -> tuple[str, ...]:
        """Each base parameter's name: its pivot's, with ``R`` (Khalil's mark of a regrouped parameter) where other
        standard parameters merge into it."""
        return tuple(self.names[j] + ("R" if self.merged(b) else "") for b, j in enumerate(self.base))

    def merged(self, b: int) -> list[tuple[int, Fraction]]:
        """The other standard parameters ``(j, K_bj)`` that merge into base parameter ``b``."""
        return [(j, k) for j, k in enumerate(self.K[b]) if k != 0 and j != self.base[b]]

    @property
    def unidentifiable(self) -> tuple[int, ...]:
        """The standard parameters that enter no base parameter: their columns of ``Y`` are zero for every motion."""
        used = {j for row in self.K for j, k in enumerate(row) if k != 0}
        return tuple(j for j in range(len(self.names)) if j not in used)

    def K_float(self) -> np.ndarray:
        return np.array([[float(k) for k in row] for row in self.K], dtype=float).reshape(self.count, len(self.names))

    def regrouping(self, b: int, digits: int = 6) -> str:
        """``π_b = …`` in the parameters' names: ``I_2zzR = I_2zz + I_3yy + 0.0415 m_3``."""
        terms = [self.names[self.base[b]]]
        for j, k in self.merged(b):
            value = float(k)
            magnitude = f"{abs(value):.{digits}g}"
            sign = "−" if value < 0 else "+"
            terms.append(f"{sign} {self.names[j]}" if magnitude == "1" else f"{sign} {magnitude} {self.names[j]}")
        return f"{self.base_names[b]} = " + " ".join(terms)

    def float_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The states in float64 (``q = 2 atan t`` for revolute joints)."""
        t = np.array(self.t, dtype=float)
        q = np.where(np.array(self.revolute)[None, :], 2 * np.arctan(t), t)
        return q, np.array(self.qd, dtype=float), np.array(self.qdd, dtype=float)


def _rational_states(revolute: list[bool], count: int, rng: np.random.Generator):
    """``count`` random rational ``(t, q̇, q̈)``: ``t`` (or a prismatic ``q``) and the rates small rationals that are
    not 0 or ±1."""
    def draw(size):
        out = np.empty(size, dtype=object)
        for k in range(size):
            while True:
                x = Fraction(int(rng.integers(-24, 25)), int(rng.integers(2, 9)))
                if x not in (0, 1, -1):
                    out[k] = dag._rational(x)
                    break
        return out

    n = len(revolute)
    return draw(count * n).reshape(count, n), draw(count * n).reshape(count, n), draw(count * n).reshape(count, n)


def _exact_rows(graph: dag.Graph, n: int, p: int, revolute: list[bool], t, qd, qdd) -> np.ndarray:
    """``Y`` of the graph (row-major ``n × p``) at the rational states, stacked: ``(S n) × p`` rationals."""
    S = t.shape[0]
    values, cos_sin = state_inputs(revolute, t, qd, qdd)
    out = graph.evaluate(values, "exact", cos_sin=cos_sin)
    Y = np.array([np.broadcast_to(np.asarray(v, dtype=object), (S,)) for v in out], dtype=object)     # (n p, S)
    return Y.T.reshape(S * n, p)


class _Echelon:
    """A reduced row echelon form over the rationals, grown row by row: ``rows[c]`` is the row whose pivot is column
    ``c`` (1 there, 0 in every other pivot column)."""

    def __init__(self, width: int):
        self.width = width
        self.rows: dict[int, list] = {}

    def add(self, row) -> bool:
        """Reduce ``row`` by the pivots; if anything is left, make it a pivot row (the first non-zero column) and
        clear that column from the others.  Whether the rank grew."""
        r = list(row)
        for c, pivot in self.rows.items():
            factor = r[c]
            if factor != 0:
                r = [x - factor * y for x, y in zip(r, pivot)]
        lead = next((j for j, x in enumerate(r) if x != 0), None)
        if lead is None:
            return False
        inverse = 1 / r[lead]
        r = [x * inverse for x in r]
        for c, pivot in self.rows.items():
            factor = pivot[lead]
            if factor != 0:
                self.rows[c] = [x - factor * y for x, y in zip(pivot, r)]
        self.rows[lead] = r
        return True


def base_parameters(graph: dag.Graph, n: int, names, revolute: list[bool], *, seed: int = SEED,
                    max_states: int | None = None) -> BaseParameters:
    """The base parameters of the regressor whose graph is ``graph`` (``Y`` row-major, ``n × p``, formed on the
    exactly rigid robot on an exact backend): the module docstring's elimination."""
    p = len(names)
    rng = np.random.default_rng(seed)
    echelon = _Echelon(p)
    batch = max(1, -(-p // max(n, 1)))                  # states enough for p rows, as one evaluation
    max_states = max_states or max(4 * batch, 8)
    T, QD, QDD = [], [], []
    since, used = 0, 0
    while used < max_states:
        t, qd, qdd = _rational_states(revolute, batch if used == 0 else EXTRA_STATES, rng)
        rows = _exact_rows(graph, n, p, revolute, t, qd, qdd)
        for s in range(t.shape[0]):
            grew = False
            for r in rows[s * n:(s + 1) * n]:
                grew = echelon.add(r) or grew
            since = 0 if grew else since + 1
            used += 1
        T.append(t)
        QD.append(qd)
        QDD.append(qdd)
        if since >= EXTRA_STATES or len(echelon.rows) == p:
            break
    base = tuple(sorted(echelon.rows))
    K = [[Fraction(int(x.numerator), int(x.denominator)) for x in echelon.rows[c]] for c in base]
    return BaseParameters(tuple(names), base, K, used, np.concatenate(T), np.concatenate(QD), np.concatenate(QDD),
                          tuple(revolute))


@dataclass
class NumericRank:
    """Pinocchio's regressors stacked at the base parameters' states: their rank by SVD and the singular values
    about it, and how far they are from ``Y_b K`` (relative to their largest entry)."""

    rank: int
    singular_values: np.ndarray
    tolerance: float
    regrouping_error: float
    base_rank: int
    """The rank of the stacked Pinocchio columns of the base set alone (``= rank`` if they are independent)."""


def numeric_rank(stacked: np.ndarray, base: BaseParameters) -> NumericRank:
    """The check of the module docstring on Pinocchio's regressors ``stacked`` (``(S n) × p``, the same columns)."""
    sigma = np.linalg.svd(stacked, compute_uv=False)
    tolerance = float(sigma.max() * max(stacked.shape) * np.finfo(float).eps) if sigma.size else 0.0
    rank = int(np.sum(sigma > tolerance))
    Yb = stacked[:, list(base.base)]
    scale = float(np.max(np.abs(stacked))) or 1.0
    error = float(np.max(np.abs(stacked - Yb @ base.K_float()))) / scale if base.count else \
        float(np.max(np.abs(stacked))) / scale
    return NumericRank(rank, sigma, tolerance, error, int(np.linalg.matrix_rank(Yb)) if base.count else 0)



# ---------------------------------------------------------------------------
# The whole study of one robot's regressor: what `eombench regressor` and `eombench.regressor` show
# ---------------------------------------------------------------------------

PINOCCHIO_TOL = 1e-9
"""``Y`` against Pinocchio's ``computeJointTorqueRegressor``, relative (the same model in float64)."""

EXACT_BACKEND = "symengine"
"""Where the base set is found when the chosen backend holds doubles (CasADi): the same method, exactly."""


@dataclass
class RegressorStudy:
    """One method's regressor of one robot, its base parameters and their checks."""

    parameters: InertialParameters
    method: str
    backend: str
    formed: Formed
    """The formation of ``Y`` on the chosen backend (the ``regressor`` target; on the exactly rigid robot when the
    backend is exact)."""
    Y: Regressor
    """The regressor of :attr:`formed`."""
    base: BaseParameters
    base_backend: str
    """The backend the base set was found on (the chosen one, or :data:`EXACT_BACKEND`)."""
    checks: list
    numeric: NumericRank | None
    pinocchio_difference: float | None
    seconds: float
    """Formation and read-off of ``Y`` on the chosen backend."""

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def base_values(self) -> np.ndarray:
        """``π_b = K π`` of the file."""
        return self.base.K_float() @ self.parameters.values


def study(robot, method: str = "newton_euler", backend: str = "symengine", *, seed: int = SEED) -> RegressorStudy:
    """Form ``Y`` of ``robot`` by ``method`` on ``backend``, check ``τ = Y π`` (exactly on an exact backend, on the
    exactly rigid robot), find the base parameters exactly and check them against Pinocchio's regressors: their
    numeric rank at the same states, ``Y`` against them, and them against ``Y_b K``."""
    formation = get_method(method)
    P = inertial_parameters(robot)
    exact = get_backend(backend).exact
    symbolic = with_inertial_symbols(P.robot.exact() if exact else P.robot)
    start = time.perf_counter()
    formed = formation.form(symbolic, backend, target="regressor")
    Y = regressor_terms(formed)
    seconds = time.perf_counter() - start
    ordinary = formation.form(symbolic, backend) if "regressor" in formation.own_routes else formed
    checks = [linearity_check(ordinary, Y, seed=seed)]
    base_backend = backend if exact else EXACT_BACKEND
    if exact:
        graph = formed.backend.graph(regressor_expressions(Y))
    else:
        exact_symbolic = with_inertial_symbols(P.robot.exact())
        routed = formation.form(exact_symbolic, base_backend, target="regressor")
        graph = routed.backend.graph(regressor_expressions(regressor_terms(routed)))
    revolute = [j.is_revolute for j in P.robot.joints]
    base = base_parameters(graph, P.robot.dof, P.names, revolute, seed=seed)
    numeric, difference = None, None
    try:
        q, qd, qdd = base.float_states()
        with get_engine("pinocchio")(P.robot) as engine:
            stacked = np.concatenate([engine.regressor(a, b, c, P) for a, b, c in zip(q, qd, qdd)])
    except Exception as error:  # noqa: BLE001 - an engine that cannot take the robot is said, not fatal
        checks.append(Check(method, "Pinocchio's regressor", False, f"{type(error).__name__}: {error}"))
    else:
        numeric = numeric_rank(stacked, base)
        ours = evaluate_regressor(formed.backend.graph(regressor_expressions(Y)), P.robot.dof, q, qd, qdd)
        difference = relative_difference(ours.reshape(stacked.shape), stacked)
        checks.append(Check(method, "Y equals Pinocchio's computeJointTorqueRegressor", difference <= PINOCCHIO_TOL,
                            f"largest relative difference {difference:.2g} at the {base.states} states "
                            f"(tolerance {PINOCCHIO_TOL:g})"))
        checks.append(Check(method, "the number of base parameters equals the numeric rank of Pinocchio's regressors",
                            numeric.rank == base.count,
                            f"{base.count} exactly; Pinocchio's stacked regressors ({stacked.shape[0]} × "
                            f"{stacked.shape[1]}) have numeric rank {numeric.rank} (SVD, tolerance "
                            f"{numeric.tolerance:.2g})"))
        checks.append(Check(method, "Pinocchio's regressor is Y_b K", numeric.regrouping_error <= PINOCCHIO_TOL,
                            f"largest difference {numeric.regrouping_error:.2g} of its largest entry"))
    return RegressorStudy(P, method, backend, formed, Y, base, base_backend, checks, numeric, difference, seconds)


__all__ = ["EXACT_BACKEND", "EXTRA_STATES", "PINOCCHIO_TOL", "SEED", "BaseParameters", "NumericRank", "RegressorStudy",
           "base_parameters", "numeric_rank", "study"]
