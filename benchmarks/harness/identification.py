"""Identification of the base parameters from torques: the end-to-end check of the regressor, and its demonstration.

The steps of an identification experiment (Swevers, Ganseman, Tükel, De Schutter & Van Brussel 1997; Gautier &
Khalil 1992), each on eombench's own terms:

1. **An exciting trajectory**: per joint a finite Fourier series of :data:`HARMONICS` harmonics of the base
   frequency ``ω_f`` (period :data:`PERIOD` s),

   .. math::

       q_j(t) = q_{j,0} + \\sum_{l=1}^{L} \\frac{a_{jl}}{\\omega_f l}\\sin(\\omega_f l t)
                - \\frac{b_{jl}}{\\omega_f l}\\cos(\\omega_f l t),

   periodic with its rates (no transient).  Its coefficients are chosen by minimizing the condition number of
   ``W_b``, ``Y_b`` stacked at the trajectory's samples (the number that decides how noise in the torques
   reaches ``π_b``), with scipy's SLSQP within the joints' limits at every sample; the condition number before
   and after is reported.
2. **Torques from an engine**: Pinocchio's inverse dynamics (``rnea``) of the file's robot along the trajectory,
   plus Gaussian noise of standard deviation ``level × RMS(τ_j)`` on joint ``j`` (seeded), ``level`` from
   ``--noise`` (0 and 1 % by default).
3. **Weighted least squares** (Gautier & Khalil 1992): ordinary least squares ``argmin ‖W_b π_b − τ‖`` first, the
   standard deviation ``σ_j`` of each joint's residual from it, then the rows of joint ``j`` weighted by ``1/σ_j``
   (``numpy.linalg.lstsq`` both times) — a joint with small torques is not drowned by the noise of the others —, and
   each estimate's standard deviation ``√((W_bᵀ Σ⁻¹ W_b)⁻¹_ii)``.
4. **Against the truth**: ``π_b = K π`` of the file (:mod:`~eombench.benchmarks.harness.base_parameters`): each base
   parameter's error relative to its true value, and the largest error relative to the largest true value.  At zero
   noise the base parameters come back to rounding — which checks ``Y_b`` and ``K`` against Pinocchio's dynamics
   of the same file, not against themselves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import symengine
from threadpoolctl import threadpool_limits

from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness.base_parameters import RegressorStudy, study
from eombench.benchmarks.harness.regressor import regressor_expressions
from eombench.benchmarks.harness.states import position_ranges
from eombench.errors import InputError
from eombench.graph import dag

HARMONICS = 5
"""Harmonics ``L`` of each joint's Fourier series."""
PERIOD = 10.0
"""The trajectory's period in seconds (``ω_f = 2π / PERIOD``)."""
SAMPLES = 200
"""Samples of the trajectory over one period at which torques are measured."""
DESIGN_SAMPLES = 50
"""Samples at which the condition number is minimized (fewer: each step of the optimizer evaluates ``W_b``)."""
MAX_ITERATIONS = 60
"""SLSQP's iterations."""
RATE_LIMIT = 2.0
"""The largest joint rate (rad/s or m/s) the trajectory may reach at a sample."""
LIMIT_MARGIN = 0.05
"""The share of each joint's range kept free at both ends."""
NOISE = (0.0, 0.01)
"""The default noise levels, relative to each joint's RMS torque."""
WLS_ROUNDS = 4
"""Rounds of the weighted least squares (each joint's ``σ_j`` from the previous round's residual)."""
ZERO_NOISE_TOL = 1e-9
"""At zero noise every base parameter comes back within this of the largest true value (relative to ``|π_b|∞``)."""


@dataclass
class Trajectory:
    """A finite Fourier series per joint: offsets ``q0`` (n), coefficients ``a``, ``b`` (n × L), base frequency."""

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    omega: float

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q``, ``q̇``, ``q̈`` at the times ``t`` (each ``S × n``)."""
        t = np.asarray(t, dtype=float)[:, None, None]
        harmonic = np.arange(1, self.a.shape[1] + 1)[None, None, :]
        w = self.omega * harmonic
        s, c = np.sin(w * t), np.cos(w * t)
        q = self.q0[None, :] + np.sum(self.a / w * s - self.b / w * c, axis=2)
        qd = np.sum(self.a * c + self.b * s, axis=2)
        qdd = np.sum(w * (-self.a * s + self.b * c), axis=2)
        return q, qd, qdd

    def vector(self) -> np.ndarray:
        return np.concatenate([self.q0, self.a.ravel(), self.b.ravel()])

    @classmethod
    def of(cls, x: np.ndarray, n: int, harmonics: int, omega: float) -> Trajectory:
        q0, rest = x[:n], x[n:]
        a, b = rest[:n * harmonics].reshape(n, harmonics), rest[n * harmonics:].reshape(n, harmonics)
        return cls(np.array(q0), np.array(a), np.array(b), omega)

    def as_dict(self) -> dict:
        return {"q0": self.q0.tolist(), "a": self.a.tolist(), "b": self.b.tolist(), "omega": self.omega,
                "period": 2 * math.pi / self.omega}


def compiled_regressor(graph: dag.Graph, n: int, columns) -> callable:
    """``Y`` of ``graph`` (row-major ``n × p``) restricted to ``columns``, compiled once by SymEngine's ``Lambdify``
    (its LLVM backend where it has one) from the graph: ``f(q, q̇, q̈)`` of ``S × n`` arrays gives ``S × n × b``."""
    p = len(graph.outputs) // n
    picked = dag.Graph(graph.op, graph.args, graph.value,
                       [graph.outputs[g * p + j] for g in range(n) for j in columns]).live()
    names = {f"{kind}{i + 1}": symengine.Symbol(f"{kind}{i + 1}") for kind in ("q", "dq", "ddq") for i in range(n)}
    expressions = picked.evaluate(names, (symengine.sin, symengine.cos))
    inputs = [names[f"{kind}{i + 1}"] for kind in ("q", "dq", "ddq") for i in range(n)]
    try:
        function = symengine.Lambdify(inputs, expressions, cse=True, real=True, backend="llvm")
    except (ValueError, RuntimeError, TypeError):     # a SymEngine built without LLVM
        function = symengine.Lambdify(inputs, expressions, cse=True, real=True)
    b = len(columns)

    def Yb(q, qd, qdd):
        states = np.concatenate([np.atleast_2d(q), np.atleast_2d(qd), np.atleast_2d(qdd)], axis=1)
        return np.asarray(function(states), dtype=float).reshape(states.shape[0], n, b)

    return Yb


@dataclass
class Estimate:
    """The least squares at one noise level."""

    noise: float
    identified: np.ndarray
    relative_errors: np.ndarray
    """``|π̂_b − π_b| / |π_b|`` per base parameter (``inf`` where the true value is zero and the estimate is not)."""
    largest_error: float
    """``max |π̂_b − π_b| / max |π_b|``."""
    standard_deviations: np.ndarray
    """``σ_i`` of each estimate from the residual's variance."""
    residual_rms: np.ndarray
    """The RMS of ``τ − W_b π̂_b`` per joint."""
    torque_rms: np.ndarray
    residuals: np.ndarray = field(repr=False, default=None)
    """``τ − W_b π̂_b`` at the samples (``S × n``), for the report's figure."""

    def as_dict(self, base_names) -> dict:
        return {"noise": self.noise, "identified": self.identified.tolist(),
                "relative_errors": [None if not math.isfinite(e) else float(e) for e in self.relative_errors],
                "largest_error": self.largest_error, "standard_deviations": self.standard_deviations.tolist(),
                "residual_rms": self.residual_rms.tolist(), "torque_rms": self.torque_rms.tolist(),
                "residuals": self.residuals.tolist(), "names": list(base_names)}


@dataclass
class Identification:
    """An identification experiment on one robot (the module docstring)."""

    study: RegressorStudy
    trajectory: Trajectory
    samples: int
    condition_initial: float
    condition: float
    optimizer: str
    estimates: list[Estimate]
    times: np.ndarray = field(repr=False, default=None)

    @property
    def truth(self) -> np.ndarray:
        return self.study.base_values

    def zero_noise(self) -> dict | None:
        """Whether at zero noise every base parameter came back within :data:`ZERO_NOISE_TOL` of the largest true
        value (the error relative to ``|π_b|∞``); ``None`` without a zero-noise level.  Each parameter's error relative
        to its own value is reported beside it: for one many orders below the largest (the iiwa's ``I_6yz``, 1e-7
        of it) float64 torques carry it only to their rounding, ~1e-16 of the largest, so its own relative error
        is the rounding's, not the identification's."""
        estimate = next((e for e in self.estimates if e.noise == 0), None)
        if estimate is None:
            return None
        truth, found = self.truth, estimate.identified
        scale = float(np.max(np.abs(truth)))
        error = np.abs(found - truth)
        relative = float(np.max(error)) / scale
        nonzero = truth != 0
        own = error[nonzero] / np.abs(truth[nonzero])
        worst = int(np.flatnonzero(nonzero)[np.argmax(own)]) if nonzero.any() else None
        names = self.study.base.base_names
        ok = relative <= ZERO_NOISE_TOL
        return {"ok": ok, "relative": relative, "tol": ZERO_NOISE_TOL,
                "own_relative": float(np.max(own)) if nonzero.any() else 0.0,
                "detail": f"largest error {relative:.2g} of the largest true value over the {truth.size} base "
                          "parameters" + (f"; relative to its own value at most {float(np.max(own)):.2g} "
                                          f"({names[worst]}, true {truth[worst]:.3g}, {abs(truth[worst]) / scale:.2g} "
                                          "of the largest)" if worst is not None else "")}

    def as_dict(self) -> dict:
        base = self.study.base
        return {"robot": self.study.parameters.robot.name, "dof": self.study.parameters.robot.dof,
                "method": self.study.method, "backend": self.study.backend, "index_base": 1,
                "standard_parameters": self.study.parameters.count, "base_parameters": base.count,
                "base": list(base.base_names), "regrouping": [base.regrouping(b) for b in range(base.count)],
                "true": self.truth.tolist(), "samples": self.samples, "harmonics": self.trajectory.a.shape[1],
                "trajectory": self.trajectory.as_dict(), "condition_initial": self.condition_initial,
                "condition": self.condition, "optimizer": self.optimizer, "times": self.times.tolist(),
                "estimates": [e.as_dict(base.base_names) for e in self.estimates],
                "checks": [c.as_dict() for c in self.study.checks]}


def _limits(robot) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = position_ranges(robot)
    margin = LIMIT_MARGIN * (upper - lower)
    return lower + margin, upper - margin


def _condition(W: np.ndarray) -> float:
    """``cond(W) = σ_max / σ_min``, from the eigenvalues of ``Wᵀ W`` (``b × b``: a hundred times cheaper than the SVD
    of the tall ``W`` here, and exact enough for the condition numbers met, far below 1e8)."""
    eigen = np.linalg.eigvalsh(W.T @ W)
    return float(math.sqrt(eigen[-1] / eigen[0])) if eigen[0] > 0 else math.inf


def design(Yb, robot, b: int, *, harmonics: int = HARMONICS, period: float = PERIOD, samples: int = DESIGN_SAMPLES,
           iterations: int = MAX_ITERATIONS, seed: int = 0, optimize: bool = True) -> tuple[Trajectory, float, float,
                                                                                              str]:
    """The exciting trajectory: random coefficients (seeded) scaled into the limits, then SLSQP on
    ``log cond(W_b)`` at ``samples`` samples, the joints within their limits (less :data:`LIMIT_MARGIN`) and their
    rates within :data:`RATE_LIMIT` at every sample.  ``(trajectory, cond before, cond after, what the optimizer
    said)``."""
    n = robot.dof
    omega = 2 * math.pi / period
    lower, upper = _limits(robot)
    rng = np.random.default_rng(seed)
    centre, half = (lower + upper) / 2, (upper - lower) / 2
    start = Trajectory(centre.copy(), rng.uniform(-1, 1, (n, harmonics)), rng.uniform(-1, 1, (n, harmonics)), omega)
    t = np.linspace(0.0, period, samples, endpoint=False)
    q, qd, _ = start.at(t)
    stretch = min(float(np.min(half / np.maximum(np.max(np.abs(q - centre), axis=0), 1e-12))),
                  RATE_LIMIT / max(float(np.max(np.abs(qd))), 1e-12))
    start = Trajectory(centre, 0.7 * stretch * start.a, 0.7 * stretch * start.b, omega)

    def cond(x):
        q, qd, qdd = Trajectory.of(x, n, harmonics, omega).at(t)
        return math.log(_condition(Yb(q, qd, qdd).reshape(-1, b)))

    def inside(x):
        q, qd, _ = Trajectory.of(x, n, harmonics, omega).at(t)
        return np.concatenate([(q - lower).ravel(), (upper - q).ravel(), (RATE_LIMIT - np.abs(qd)).ravel()])

    before = math.exp(cond(start.vector()))
    if not optimize:
        return start, before, before, "not optimized (--no-optimize)"
    with threadpool_limits(1):            # small products: one BLAS thread is 15-25x faster on a busy machine
        result = scipy.optimize.minimize(cond, start.vector(), method="SLSQP",
                                         constraints=[{"type": "ineq", "fun": inside}],
                                         options={"maxiter": iterations, "ftol": 1e-6})
    best = result.x if (result.success or np.all(inside(result.x) >= -1e-9)) and cond(result.x) < cond(
        start.vector()) else start.vector()
    chosen = Trajectory.of(best, n, harmonics, omega)
    return chosen, before, math.exp(cond(best)), f"SLSQP: {result.message} ({result.nit} iterations)"


def weighted_least_squares(W: np.ndarray, measured: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``π̂_b`` and its covariance from the stacked ``W`` (``S n × b``, state by state) and the torques ``measured``
    (``S × n``): ordinary least squares, each joint's residual standard deviation ``σ_j`` (floored at 1e-15 of the
    largest torque, so that exact torques do not divide by zero), then least squares with joint ``j``'s rows over
    ``σ_j``, its ``σ_j`` again from its own residual, :data:`WLS_ROUNDS` times (the first ``σ_j`` of a joint with small
    torques holds the others' noise that the unweighted fit put there); the covariance ``(W_bᵀ Σ⁻¹ W_b)⁻¹``."""
    identified, *_ = np.linalg.lstsq(W, measured.ravel(), rcond=None)
    dof = max(W.shape[0] - W.shape[1], 1)
    floor = 1e-15 * max(float(np.max(np.abs(measured))), 1e-300)
    for _ in range(WLS_ROUNDS):
        residuals = (measured.ravel() - W @ identified).reshape(measured.shape)
        sigma = np.maximum(np.sqrt(np.sum(residuals ** 2, axis=0) * n / dof), floor)     # per joint
        weights = np.tile(1.0 / sigma, measured.shape[0])
        weighted = W * weights[:, None]
        identified, *_ = np.linalg.lstsq(weighted, measured.ravel() * weights, rcond=None)
    return identified, np.linalg.inv(weighted.T @ weighted)


def identify(robot, method: str = "newton_euler", backend: str = "symengine", *, noise=NOISE,
             samples: int = SAMPLES, harmonics: int = HARMONICS, period: float = PERIOD, seed: int = 0,
             optimize: bool = True, iterations: int = MAX_ITERATIONS) -> Identification:
    """The experiment of the module docstring on ``robot`` with ``method``'s regressor on ``backend``."""
    if robot.constraints:
        raise InputError(f"{robot.name}: identify takes open trees; this robot has constraints (10.40), and a Fourier "
                         "series per joint does not keep its motion on f(q) = 0")
    found = study(robot, method, backend)
    P, base = found.parameters, found.base
    model = P.robot
    n = model.dof
    if samples * n < base.count:
        raise InputError(f"{samples} samples give {samples * n} torques for {base.count} base parameters; give "
                         f"{-(-base.count // n)} samples at least")
    graph = found.formed.backend.graph(regressor_expressions(found.Y))
    Yb = compiled_regressor(graph, n, base.base)
    trajectory, before, after, said = design(Yb, model, base.count, harmonics=harmonics, period=period, seed=seed,
                                             optimize=optimize, iterations=iterations)
    times = np.linspace(0.0, period, samples, endpoint=False)
    q, qd, qdd = trajectory.at(times)
    W = Yb(q, qd, qdd).reshape(-1, base.count)
    with get_engine("pinocchio")(model) as engine:
        tau = np.array([engine.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
    truth = found.base_values
    rms = np.sqrt(np.mean(tau ** 2, axis=0))
    rng = np.random.default_rng(seed + 1)
    estimates = []
    for level in noise:
        measured = tau + rng.normal(size=tau.shape) * (level * rms)[None, :]
        identified, covariance = weighted_least_squares(W, measured, n)
        residuals = (measured.ravel() - W @ identified).reshape(tau.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.where(truth != 0, np.abs(identified - truth) / np.abs(truth),
                                np.where(identified == truth, 0.0, math.inf))
        estimates.append(Estimate(level, identified, relative,
                                  float(np.max(np.abs(identified - truth)) / np.max(np.abs(truth))),
                                  np.sqrt(np.maximum(np.diag(covariance), 0.0)),
                                  np.sqrt(np.mean(residuals ** 2, axis=0)), rms, residuals))
    return Identification(found, trajectory, samples, before, after, said, estimates, times)


__all__ = ["DESIGN_SAMPLES", "HARMONICS", "MAX_ITERATIONS", "NOISE", "PERIOD", "RATE_LIMIT", "SAMPLES",
           "ZERO_NOISE_TOL", "Estimate", "Identification", "Trajectory", "compiled_regressor", "design", "identify",
           "weighted_least_squares"]
