"""eombench from Python, for notebooks: one call forms a robot's equations, one call checks them.

>>> import eombench
>>> arm = eombench.form("planar_2r", method="lagrange")      # doctest: +SKIP
>>> arm.a                                                     # a_αγ, a sympy Matrix   # doctest: +SKIP
>>> arm.M([0.3, -0.2])                                        # M(q) as a NumPy array   # doctest: +SKIP
>>> eombench.verify("planar_2r").ok                           # doctest: +SKIP

Each function is a thin layer over what the ``eombench`` verbs run — the catalogue's
:func:`~eombench.robots.catalogue.get_robot`, a method's ``form``, the harness's
:func:`~eombench.benchmarks.harness.canonical.canonical_form`, ``mhg_terms`` and ``inverse_dynamics``,
:func:`~eombench.benchmarks.harness.verify.verify`, the store's ``load`` and the report's ``write_report`` —
so a notebook sees what ``derive``, ``verify``, ``bench`` and ``report`` see.

**Indices.**  The handout numbers coordinates and indices from 1 (``q_1``, ``a_12``, ``Γ_12,1``), and so does
everything eombench prints (:mod:`eombench.notation`); the matrices here are Python's and count from 0, as Python
does: ``result.a[α - 1, γ - 1]`` is ``a_αγ``, ``result.Gamma[γ - 1][α - 1, β - 1]`` is ``Γ_αβ,γ``,
``result.Q[γ - 1]`` is ``Q_γ``, and ``result.q[0]`` is the symbol ``q1`` of the first coordinate.

This module is a top layer beside the command line (``pyproject.toml``'s layer contract); the package root exposes
its names lazily (``eombench.form`` imports this module on first use), see :mod:`eombench`.
"""

from __future__ import annotations

import html
import importlib.metadata
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import sympy as sp

from eombench import notation
from eombench.benchmarks.harness import verify as harness_verify
from eombench.benchmarks.harness.base_parameters import RegressorStudy, study
from eombench.benchmarks.harness.canonical import (
    CanonicalForm,
    canonical_form,
    friction_entries,
    inverse_dynamics,
    mhg_terms,
)
from eombench.benchmarks.harness.constrained import ConsistentState, consistent_states, simulate
from eombench.benchmarks.harness.regressor import regressor_expressions
from eombench.benchmarks.results import store as results_store
from eombench.benchmarks.results.load import results_to_report
from eombench.benchmarks.results.schema import EVALUATION_FILENAME
from eombench.errors import InputError
from eombench.methods.backends import BACKENDS
from eombench.methods.base import Formed
from eombench.methods.registry import UnknownMethodError, get_method, method_names
from eombench.methods.steps import for_display
from eombench.reports import explain as explain_module
from eombench.reports.demo.drawing import Drawing
from eombench.reports.site import FORMATS, write_report
from eombench.robots.catalogue import get_robot
from eombench.robots.model import Robot
from eombench.robots.parametric import MAX_DOF

__version__ = importlib.metadata.version("eombench")

SHOWN_OPERATIONS = 400
"""The largest form (operations of ``a``, ``Γ``, ``Q`` written out) that :meth:`Formation._repr_latex_` writes out
entry by entry; a larger one is shown as the form (10.9) with its sizes."""


def robot(spec: str | Robot) -> Robot:
    """The robot of ``spec``, as every verb reads it: a catalogue name (``"planar_2r"``), ``"chain:N"`` or
    ``"chain:N:SEED"``, a ``.urdf``, MJCF ``.xml``, ``.yaml`` or ``.toml`` file, any of them followed by
    ``"+floating"``.  A :class:`~eombench.robots.model.Robot` passes through."""
    return spec if isinstance(spec, Robot) else get_robot(spec)


def available_methods() -> list[str]:
    """The names of the derivation methods that can form here (built-in and installed plugins), as
    ``eombench methods`` lists them."""
    return method_names()


def _method(name: str):
    try:
        return get_method(name)
    except UnknownMethodError as error:
        raise InputError(str(error)) from None


def _backend(name: str) -> str:
    if name not in BACKENDS:
        raise InputError(f"backend {name!r} is not known; known: {', '.join(BACKENDS)}")
    return name


def form(robot_or_spec: str | Robot, method: str = "lagrange", backend: str = "sympy",
         simplify: bool | None = None) -> Formation:
    """Form the equations of motion of a robot with one method on one backend: ``derive``'s work.

    Parameters
    ----------
    robot_or_spec
        A :class:`~eombench.robots.model.Robot` or any spec :func:`robot` reads.
    method
        A name of :func:`available_methods` (``"lagrange"``, ``"newton_euler"``, ``"general_laws"``, ...).
    backend
        ``"sympy"``, ``"symengine"`` or ``"casadi"``: where the expressions live (and the type of the matrices).
    simplify
        Simplify ``a``, ``Γ``, ``Q`` (sympy only; by default for robots of up to 3 coordinates, as ``derive``).

    Returns
    -------
    Formation
        ``a``, ``Gamma``, ``Q`` of form (10.9), the residuals, and numeric ``M``, ``h``, ``g``, ``tau``.
    """
    model = robot(robot_or_spec)
    chosen = _method(method)
    backend = _backend(backend)
    if simplify and backend != "sympy":
        raise InputError(f"simplify: the {backend} backend cannot simplify expressions exactly; use backend='sympy'")
    formed = chosen.form(model, backend)
    if simplify is None:
        simplify = model.dof <= MAX_DOF and backend == "sympy"
    start = time.perf_counter()
    canonical = canonical_form(formed, simplify=simplify)
    return Formation(formed, canonical, time.perf_counter() - start)


def _text(name: str) -> str:
    """``name`` inside LaTeX's ``\\text{}`` (an underscore escaped)."""
    return name.replace("_", r"\_")


def _as_float(x, n: int, what: str) -> np.ndarray:
    """A state argument as float64 of shape ``(n,)``, or a batch ``(S, n)``."""
    array = np.asarray(x, dtype=float)
    if array.shape[-1:] != (n,) or array.ndim > 2:
        raise ValueError(f"{what} must have {n} entries (or be a batch of shape (S, {n})), got shape {array.shape}")
    return array


@dataclass
class _Compiled:
    """One numeric function of a formation: its inputs' symbols and its outputs, compiled on first call."""

    formed: Formed
    inputs: tuple[str, ...]
    outputs: list
    shape: tuple[int, ...]
    compiled: Callable | None = field(default=None, repr=False)

    def __call__(self, arrays: Sequence[np.ndarray], parameters: dict | None) -> np.ndarray:
        robot, backend, x = self.formed.robot, self.formed.backend, self.formed.coordinates
        symbols = list(robot.parameters)
        if self.compiled is None:
            rows = [{"q": x.q, "qd": x.qd, "qdd": x.qdd}[name] for name in self.inputs]
            self.compiled = backend.numeric_function([*rows, [backend.constant(s) for s in symbols]], self.outputs)
        unknown = sorted(set(parameters or {}) - {str(s) for s in symbols})
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r}; the robot's are "
                             f"{', '.join(str(s) for s in symbols) or 'none'}")
        values = {str(s): float(v) for s, v in robot.parameters.items()} | dict(parameters or {})
        p = np.array([values[str(s)] for s in symbols], dtype=float)
        if arrays[0].ndim == 1:
            return self.compiled(*arrays, p).reshape(self.shape)
        return np.stack([self.compiled(*state, p).reshape(self.shape) for state in zip(*arrays)])


class Formation:
    """A robot's equations of motion as one method formed them on one backend, in form (10.9)

    ``Σ_α a_αγ q̈^α + Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ``.

    Attributes (matrices are the backend's own — a sympy ``Matrix`` on sympy, a SymEngine ``DenseMatrix``, a CasADi
    ``SX`` — and count from 0, see :mod:`eombench.api`)
    ------------------------------------------------------------------------------------------------------------
    a
        The metric tensor, ``a[α, γ] = a_αγ`` (10.8), n × n.
    Gamma
        The Christoffel symbols of the first kind, symmetrized: ``Gamma[γ][α, β] = Γ_αβ,γ`` (10.6), n matrices n × n.
    Q
        The generalized forces ``Q[γ] = Q_γ`` (10.10), n × 1 (gravity; the drives ``τ_γ`` stand beside it).
    q, qd, qdd
        The symbols of the coordinates ``q^α``, their rates and accelerations (``q1``, ``dq1``, ``ddq1``, ...).
    residuals
        The method's own equations ``E_γ(q, q̇, q̈, τ) = 0``.
    method, backend, seconds
        The method's and the backend's names; the formation's wall-clock time in seconds (the method's equations;
        reading ``a``, ``Γ``, ``Q`` off them took :attr:`canonical_seconds` more).

    Numeric functions (NumPy arrays, for one state or a batch of shape ``(S, n)``; the robot's parameters at their
    defaults unless ``parameters={"m1": 2.0, ...}`` says otherwise): :meth:`M`, :meth:`h`, :meth:`g`, :meth:`tau` of
    ``M(q) q̈ + h(q, q̇) + g(q) = τ`` — ``M = aᵀ`` (the rotors' armature on its diagonal), ``h = C(q, q̇) q̇ + D(q̇)``
    (``D`` the joints' friction ``f_v q̇ + f_c sgn q̇``, where they have it), ``g = −Q`` — read off the method's own
    equations as ``bench``'s ``mhg`` and ``tau`` targets read them, and compiled once, on first call, by the
    backend's fast route (:meth:`~eombench.methods.algebra.Backend.numeric_function`: SymEngine's ``Lambdify`` with
    CSE; a CasADi ``Function``; sympy's expressions through their shared graph into SymEngine's ``Lambdify``).
    """

    def __init__(self, formed: Formed, canonical: CanonicalForm, canonical_seconds: float = float("nan")):
        self.formed, self.canonical, self.canonical_seconds = formed, canonical, canonical_seconds
        b, n = formed.backend, formed.robot.dof
        self.a = b.matrix([[canonical.a[al][g] for g in range(n)] for al in range(n)])
        self.Gamma = [b.matrix([[canonical.gamma[al][be][g] for be in range(n)] for al in range(n)])
                      for g in range(n)]
        self.Q = b.matrix([[e] for e in canonical.Q])
        x = formed.coordinates
        self.q, self.qd, self.qdd = list(x.q), list(x.qd), list(x.qdd)
        self.residuals = list(formed.residuals)
        self.method, self.backend, self.seconds = formed.method, b.name, formed.seconds
        self.robot = formed.robot
        self._functions: dict[str, _Compiled] = {}

    @property
    def n(self) -> int:
        """The number of coordinates."""
        return self.formed.robot.dof

    def _function(self, name: str) -> _Compiled:
        if name not in self._functions:
            n = self.n
            if name == "tau":
                self._functions[name] = _Compiled(self.formed, ("q", "qd", "qdd"), inverse_dynamics(self.formed),
                                                  (n,))
            else:
                terms = mhg_terms(self.formed)
                outputs = {"M": [e for row in terms.M for e in row], "h": list(terms.h), "g": list(terms.g)}[name]
                inputs = {"M": ("q",), "h": ("q", "qd"), "g": ("q",)}[name]
                self._functions[name] = _Compiled(self.formed, inputs, outputs, (n, n) if name == "M" else (n,))
        return self._functions[name]

    def _call(self, name: str, states: dict, parameters: dict | None) -> np.ndarray:
        arrays = [_as_float(value, self.n, what) for what, value in states.items()]
        if len({a.shape for a in arrays}) > 1:
            raise ValueError(f"{', '.join(states)} must have one shape, got {', '.join(str(a.shape) for a in arrays)}")
        return self._function(name)(arrays, parameters)

    def M(self, q, parameters: dict | None = None) -> np.ndarray:
        """The mass matrix ``M(q)``, ``M[γ, α] = a_αγ`` (n × n)."""
        return self._call("M", {"q": q}, parameters)

    def h(self, q, qd, parameters: dict | None = None) -> np.ndarray:
        """The velocity terms ``h = C(q, q̇) q̇ + D(q̇)``, ``h_γ = Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β + D_γ`` (``D_γ = f_v q̇^γ +
        f_c sgn q̇^γ``, the joints' friction; zero without): with :meth:`g`, MuJoCo's ``qfrc_bias − qfrc_passive``."""
        return self._call("h", {"q": q, "qd": qd}, parameters)

    def g(self, q, parameters: dict | None = None) -> np.ndarray:
        """The gravity terms ``g = −Q`` (10.10)."""
        return self._call("g", {"q": q}, parameters)

    def tau(self, q, qd, qdd, parameters: dict | None = None) -> np.ndarray:
        """The inverse dynamics ``τ = M q̈ + h + g`` (the joints' friction in ``h``): the method's own equations with
        the drives (and, for a constrained robot, the multipliers) at zero."""
        return self._call("tau", {"q": q, "qd": qd, "qdd": qdd}, parameters)

    # -- display ------------------------------------------------------------------------------------------------
    def latex(self) -> str:
        """Form (10.9) in LaTeX: for a small robot each equation ``γ`` written out,
        ``Σ_α a_αγ q̈_α + Σ_α Σ_β Γ_αβ,γ q̇_α q̇_β = Q_γ + τ_γ`` (the pair ``α ≠ β`` once, with its factor 2; the
        joints' friction ``D_γ``, where they have it, on the left); for a large one the form with its sizes."""
        b, n = self.formed.backend, self.n
        entries = ([self.canonical.a[al][g] for al in range(n) for g in range(n)]
                   + [self.canonical.gamma[al][be][g] for al in range(n) for be in range(al, n) for g in range(n)]
                   + list(self.canonical.Q))
        if b.count_ops(entries)[0] > SHOWN_OPERATIONS:
            return (rf"{notation.FORM_10_9_LATEX},\quad \gamma = 1,\dots,{n}"
                    rf"\qquad\text{{({_text(self.formed.robot.name)}, {_text(self.method)} on {self.backend}: "
                    rf"$a$ is ${n}\times{n}$, $\Gamma$ has ${n}^3$ entries; too large to write out)}}")
        qdd = [sp.Symbol(f"qddot_{k + 1}") for k in range(n)]
        qd = [sp.Symbol(f"qdot_{k + 1}") for k in range(n)]

        def shown(e) -> sp.Expr:
            return for_display(b.to_sympy(e))

        def term(coefficient, rate: sp.Expr) -> tuple[str, str]:
            """``(sign, text)`` of ``coefficient · rate``: the sign taken out, a sum in parentheses."""
            c = sp.sympify(coefficient)
            sign = "-" if c.could_extract_minus_sign() else "+"
            c = -c if sign == "-" else c
            if rate == 1:
                return sign, sp.latex(c)
            if c == 1:
                return sign, sp.latex(rate)
            body = sp.latex(c)
            return sign, (rf"\left({body}\right) " if isinstance(c, sp.Add) else f"{body}\\, ") + sp.latex(rate)

        friction = dict(friction_entries(self.canonical))
        lines = []
        for g in range(n):
            parts = [term(shown(self.canonical.a[al][g]), qdd[al]) for al in range(n)
                     if shown(self.canonical.a[al][g]) != 0]
            for al in range(n):
                for be in range(al, n):
                    e = shown(self.canonical.gamma[al][be][g]) * (1 if al == be else 2)
                    if e != 0:
                        parts.append(term(e, qd[al] * qd[be]))
            if g in friction:
                parts.append(("+", sp.latex(for_display(friction[g]))))
            lhs = "".join(f" {sign} {text}" if k or sign == "-" else text for k, (sign, text) in enumerate(parts))
            rhs = f"{sp.latex(shown(self.canonical.Q[g]))} + \\tau_{{{g + 1}}}"
            if self.canonical.J is not None:                  # (10.40): the multipliers' term λ_ν ∂f^ν/∂q^γ
                lam = self.formed.coordinates.lam
                reaction = sum((shown(lam[nu]) * shown(row[g]) for nu, row in enumerate(self.canonical.J)), 0)
                sign, text = term(reaction, sp.S.One) if reaction != 0 else ("", "")
                rhs += f" {sign} {text}" if text else ""
            lines.append(f"{lhs.strip() or '0'} &= {rhs}")
        return r"\begin{aligned}" + r" \\ ".join(lines) + r"\end{aligned}"

    def _repr_latex_(self) -> str:
        return f"$${self.latex()}$$"

    def simulate(self, seconds: float = 2.0, frames: int = 60, q=None, qd=None):
        """A motion under gravity with no drives from ``q``, ``q̇`` (default: from rest at a sample configuration;
        on the constraint manifold for a mechanism), integrated from this formation's own ``M``, ``h``, ``g`` and,
        for a mechanism, its multiplier terms with the constraints at acceleration level (10.40) — ``verify``'s
        motion check (:func:`~eombench.benchmarks.harness.constrained.simulate`).  Returns the motion: ``t``,
        ``q[frame]``, its relative energy drift and its constraint drift."""
        robot, n = self.formed.robot, self.n
        if q is None:
            q = (consistent_states(robot, 1, seed=1)[0].q if robot.constraints
                 else np.array([0.6 if j.is_revolute else 0.05 for j in robot.joints]))
        q = _as_float(q, n, "q")
        qd = np.zeros(n) if qd is None else _as_float(qd, n, "qd")
        graph = self.formed.backend.graph(self.formed.residuals)
        return simulate(graph, robot, ConsistentState(q, qd, np.zeros(n)), seconds, frames)

    def animation(self, seconds: float = 2.0, frames: int = 60, q=None, qd=None):
        """The mechanism moving along :meth:`simulate`'s motion, as a matplotlib ``FuncAnimation`` (in a notebook:
        ``IPython.display.HTML(animation.to_jshtml())``), drawn as the teaching page draws it."""
        motion = self.simulate(seconds, frames, q, qd)
        numeric = self.formed.robot.numeric() if self.formed.robot.is_parametric else self.formed.robot
        title = f"{self.formed.robot.name}: {seconds:g} s under gravity ({self.method}'s equations)"
        return Drawing(numeric, motion.q).matplotlib_animation(motion.t, title)

    def __repr__(self) -> str:
        return (f"<Formation of {self.formed.robot.name} ({self.n} coordinates) by {self.method} on {self.backend}, "
                f"formed in {self.seconds:.3g} s: a, Gamma, Q of form (10.9); M, h, g, tau numeric>")


# ---------------------------------------------------------------------------
# explain
# ---------------------------------------------------------------------------


class Explanation:
    """A method's derivation step by step, in the handout's order, symbols and equation numbers, ending in form
    (10.9): what ``eombench explain`` prints, with ``steps`` (each a :class:`~eombench.methods.steps.Step`: title,
    equation numbers, a sentence, the quantities), ``text`` and, in a notebook, MathML."""

    def __init__(self, derivation: explain_module.Derivation):
        self.derivation = derivation
        self.steps = derivation.steps
        self.method, self.title = derivation.method, derivation.title

    @property
    def text(self) -> str:
        return explain_module.render(self.derivation, "text")

    def _repr_html_(self) -> str:
        return explain_module.render_html_body(self.derivation)

    def __repr__(self) -> str:
        return self.text


def explain(spec: str | Robot, method: str) -> Explanation:
    """``eombench explain``: ``method``'s derivation on a robot of at most 3 coordinates, made parametric (masses,
    lengths, inertias as symbols with the robot's numbers as defaults), each quantity simplified."""
    model = robot(spec)
    if model.dof > MAX_DOF:
        raise InputError(f"robot {model.name!r} has {model.dof} coordinates; explain shows derivations of robots with "
                         f"at most {MAX_DOF}")
    _method(method)
    return Explanation(explain_module.derive(model, method))


# ---------------------------------------------------------------------------
# verify
# ---------------------------------------------------------------------------


class Verification:
    """What ``eombench verify`` reports, as tables: every method reduces to form (10.9), the identities hold, the
    methods agree exactly, and they agree with the engines.

    Attributes
    ----------
    ok
        Whether every check holds.
    report
        The report as ``eombench verify --json`` prints it.
    methods, identities, pairs, engines
        DataFrames: each method's status and times; each check on each method; each pair of methods (exact
        agreement of ``a``, ``Γ``, ``Q``); each method against each engine (largest relative difference of
        ``M``, ``h = C q̇``, ``g`` and ``C``).
    failures
        One sentence per failed item (method, entry, state, both values), as ``verify`` prints on stderr.
    """

    def __init__(self, report: dict):
        self.report = report
        self.ok = bool(report["ok"])
        self.methods = pd.DataFrame(report["methods"])
        self.identities = pd.DataFrame(report["identities"])
        self.pairs = pd.DataFrame(report["pairs"], columns=["a", "b", "equal", "max_rel_error", "detail"])
        rows = [{"method": e["method"], "engine": e["engine"], **{k: e["max_rel"].get(k) for k in ("M", "h", "g", "C")},
                 "max_rel_error": e["max_rel_error"], "ok": e["ok"]} for e in report["engines"]]
        self.engines = pd.DataFrame(rows, columns=["method", "engine", "M", "h", "g", "C", "max_rel_error", "ok"])
        self.failures = harness_verify.failures(report)

    def _repr_html_(self) -> str:
        r = self.report
        verdict = ("<p style='color:#1b7f3b'><b>all checks hold</b></p>" if self.ok else
                   "<p style='color:#b00020'><b>some checks fail:</b></p><ul>"
                   + "".join(f"<li>{html.escape(f)}</li>" for f in self.failures) + "</ul>")
        checks = self.identities.groupby("method")["ok"].agg(["sum", "count"]) if len(self.identities) else None
        methods = self.methods.assign(checks=[f"{int(checks.loc[m, 'sum'])}/{int(checks.loc[m, 'count'])} pass"
                                              if checks is not None and m in checks.index else "–"
                                              for m in self.methods["name"]])
        return (f"<h4>verify {html.escape(str(r['robot']))} ({r['dof']} coordinates)</h4>{verdict}"
                f"<p>{html.escape(r.get('base') or '')}</p>"
                f"<h5>Methods (each in a process of its own, on sympy)</h5>{methods.to_html(index=False)}"
                f"<h5>Agreement between methods (exact, {r['exact_states']} rational states)</h5>"
                f"{self.pairs.drop(columns='detail').to_html(index=False)}"
                f"<h5>Agreement with the engines ({r['states']} states, largest relative difference)</h5>"
                f"{self.engines.to_html(index=False, float_format=lambda x: f'{x:.1e}')}")

    def __repr__(self) -> str:
        return (f"<Verification of {self.report['robot']}: {'all checks hold' if self.ok else 'SOME CHECKS FAIL'}; "
                f"{len(self.methods)} methods, {len(self.pairs)} pairs, {len(self.engines)} method-engine rows>")


def verify(spec: str | Robot, methods: Iterable[str] | None = None, *, states: int = 10, exact_states: int = 2,
           seed: int = 0, tol: float = 1e-9, timeout: float = 300.0) -> Verification:
    """``eombench verify``: every method (or ``methods``) reduces to form (10.9) exactly, the identities hold, the
    methods agree exactly at rational states, and they agree with Pinocchio, MuJoCo and PyBullet (and Drake where
    installed) at ``states`` seeded states within ``tol``; each method forms in a process of its own, ended after
    ``timeout`` seconds."""
    model = robot(spec)
    names = list(methods) if methods is not None else method_names()
    for name in names:
        _method(name)
    return Verification(harness_verify.verify(model, names, states=states, exact_states=exact_states, seed=seed,
                                              tol=tol, timeout=timeout))


# ---------------------------------------------------------------------------
# the regressor and its base parameters
# ---------------------------------------------------------------------------


class RegressorModel:
    """``τ = Y(q, q̇, q̈) π = Y_b(q, q̇, q̈) π_b`` of a robot, as one method formed ``Y`` on one backend: what
    ``eombench regressor`` shows.

    Attributes (Python's indices, from 0: ``names[0]`` is ``m_1``, the mass of body 1)
    ---------------------------------------------------------------------------------
    names
        The standard parameters, ten per body with mass, ``π_i = (m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz,
        I_zz)`` about the body frame's origin, Pinocchio's order (:mod:`eombench.robots.inertial`).
    pi
        Their values in the robot's file (NumPy).
    base
        The base parameters' names: each a standard parameter, ``R`` where others regroup into it.
    K, K_exact
        ``π_b = K π``: a NumPy array (``b × p``) and the exact sympy Matrix of rationals (of the exactly rigid robot).
    pi_b
        ``K π`` of the file.
    regrouping
        Each base parameter written out, ``I_2zzR = I_2zz + I_3yy + 0.0415 m_3``.
    checks
        A DataFrame of the checks: ``τ = Y π`` exactly, ``Y`` against Pinocchio's ``computeJointTorqueRegressor``, the
        count against Pinocchio's numeric rank, Pinocchio's regressor against ``Y_b K``.

    Numeric functions (NumPy, one state or a batch ``(S, n)``), compiled once by the backend's own route as
    :class:`Formation`'s: :meth:`Y` (``n × p``) and :meth:`Yb` (``n × b``).
    """

    def __init__(self, found: RegressorStudy):
        self.study = found
        P, base = found.parameters, found.base
        self.names, self.pi = P.names, P.values
        self.base = base.base_names
        self.K = base.K_float()
        self.K_exact = sp.Matrix([[sp.Rational(k.numerator, k.denominator) for k in row] for row in base.K])
        self.pi_b = found.base_values
        self.regrouping = [base.regrouping(b) for b in range(base.count)]
        self.method, self.backend = found.method, found.backend
        self.checks = pd.DataFrame([c.as_dict() for c in found.checks])
        self.ok = found.ok
        n, p = P.robot.dof, P.count
        expressions = regressor_expressions(found.Y)
        columns = list(base.base)
        self._Y = _Compiled(found.formed, ("q", "qd", "qdd"), expressions, (n, p))
        self._Yb = _Compiled(found.formed, ("q", "qd", "qdd"),
                             [expressions[g * p + j] for g in range(n) for j in columns], (n, len(columns)))

    @property
    def n(self) -> int:
        return self.study.parameters.robot.dof

    def _call(self, compiled: _Compiled, q, qd, qdd) -> np.ndarray:
        arrays = [_as_float(value, self.n, what) for what, value in (("q", q), ("qd", qd), ("qdd", qdd))]
        if len({a.shape for a in arrays}) > 1:
            raise ValueError(f"q, qd, qdd must have one shape, got {', '.join(str(a.shape) for a in arrays)}")
        return compiled(arrays, None)

    def Y(self, q, qd, qdd) -> np.ndarray:
        """The regressor ``Y(q, q̇, q̈)``, ``τ = Y π`` (n × p)."""
        return self._call(self._Y, q, qd, qdd)

    def Yb(self, q, qd, qdd) -> np.ndarray:
        """The base regressor ``Y_b(q, q̇, q̈)``, the columns of the base parameters: ``τ = Y_b π_b`` (n × b)."""
        return self._call(self._Yb, q, qd, qdd)

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><td>{b + 1}</td><td>{html.escape(text)}</td><td>{value:.6g}</td></tr>"
                       for b, (text, value) in enumerate(zip(self.regrouping, self.pi_b)))
        return (f"<p>{html.escape(repr(self))}</p><table><tr><th></th><th>base parameter</th><th>K π</th></tr>"
                f"{rows}</table>{self.checks.to_html(index=False)}")

    def __repr__(self) -> str:
        robot = self.study.parameters.robot
        return (f"<RegressorModel of {robot.name} ({robot.dof} coordinates) by {self.method} on {self.backend}: "
                f"{len(self.names)} standard parameters, {len(self.base)} base parameters; "
                f"{'all checks hold' if self.ok else 'SOME CHECKS FAIL'}>")


def regressor(spec: str | Robot, method: str = "newton_euler", backend: str = "symengine") -> RegressorModel:
    """``eombench regressor``: ``τ = Y π`` of the bodies' standard parameters by ``method`` on ``backend`` (its own
    route where it has one, else read off its equations), its base parameters found exactly (``π_b = K π``), and the
    checks against Pinocchio (:func:`~eombench.benchmarks.harness.base_parameters.study`)."""
    model = robot(spec)
    _method(method)
    backend = _backend(backend)
    if model.constraints:
        raise InputError(f"{model.name}: the base parameters are those of an open tree; this robot has constraints "
                         "(10.40)")
    return RegressorModel(study(model, method, backend))


# ---------------------------------------------------------------------------
# Stores and reports
# ---------------------------------------------------------------------------


def load(store: str | Path) -> pd.DataFrame:
    """A benchmark store (a folder of ``bench``, ``scale`` or ``evaluate``, or its ``.jsonl`` file) as one pandas
    DataFrame, one row per finished cell (:func:`eombench.benchmarks.results.store.load`)."""
    path = Path(store)
    if path.is_dir() and not (path / results_store.FILENAME).exists() and (path / EVALUATION_FILENAME).exists():
        return results_store.load(path, EVALUATION_FILENAME)
    return results_store.load(path)


def report(stores: str | Path | Iterable[str | Path], out: str | Path = "report",
           formats: Sequence[str] = ("html", "md")) -> dict[str, Path]:
    """``eombench report``: the comparison report of one or more stores under ``out`` (``index.html``, ``report.md``
    with its figures, ``figures.pdf`` for ``"pdf"``); returns the paths written, by format."""
    stores = [stores] if isinstance(stores, (str, Path)) else list(stores)
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise InputError(f"formats {list(formats)!r}: give some of {', '.join(FORMATS)}")
    frame = results_to_report([str(s) for s in stores])
    return write_report(frame, Path(out), list(formats))


__all__ = ["Explanation", "Formation", "RegressorModel", "Verification", "__version__", "available_methods", "explain",
           "form", "load", "regressor", "report", "robot", "verify"]
