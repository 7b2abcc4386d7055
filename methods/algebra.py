"""The thin algebra layer the methods are written against.

A method never imports a computer-algebra system: it asks a :class:`Backend`
for symbols, constants, ``sin``/``cos`` and partial derivatives, and combines
backend scalars with ``+ - *`` and the small 3-D :class:`Vec`/:class:`Mat`
types below.  So one method file runs on every backend (sympy, symengine,
casadi), and a backend that cannot do something says so
(:class:`BackendLimitation`) instead of faking it.

Counting operations
-------------------
:meth:`Backend.count_ops` counts the arithmetic of a list of expressions in
one way for all backends, on the backend's expressions turned into one hash-consed
expression graph (:mod:`eombench.graph.dag`): an ``n``-term sum is ``n - 1``
adds, a ``k``-factor product ``k - 1`` multiplies (a numeric coefficient counts
as a factor, except ``-1``, which is a sign: ``x - y`` is one add), an integer power the multiplications of
repeated squaring, and
every ``sin``/``cos`` one call.  ``before`` counts the expressions written out
as trees; ``after`` counts them after common-subexpression elimination, each
distinct subexpression once.
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from eombench.graph import dag, sympy_reader

Scalar = Any


class BackendLimitation(NotImplementedError):
    """A backend cannot do what was asked (e.g. exact simplification in casadi)."""


class Backend(abc.ABC):
    """What a method may ask of a symbolic engine.

    Subclasses wrap one engine.  Scalars are the engine's own expression
    objects; they support ``+``, ``-``, ``*`` and ``/`` with each other and with
    Python numbers.
    """

    name: str = "abstract"
    exact: bool = True  # can it keep exact rationals and test symbolic zero?

    # -- making expressions ---------------------------------------------------
    @abc.abstractmethod
    def symbols(self, prefix: str, n: int) -> list[Scalar]:
        """``n`` symbols ``prefix1 .. prefixn`` (1-based, as in the handout)."""

    def constant(self, value) -> Scalar:
        """A robot parameter (Python number or sympy expression) as a backend scalar; a float with an integer
        value is that integer (:func:`whole`), on every backend."""
        return self._constant(whole(value))

    @abc.abstractmethod
    def _constant(self, value) -> Scalar:
        """:meth:`constant` in the engine's own scalars."""

    @abc.abstractmethod
    def sin(self, x: Scalar) -> Scalar: ...

    @abc.abstractmethod
    def cos(self, x: Scalar) -> Scalar: ...

    # -- calculus -------------------------------------------------------------
    @abc.abstractmethod
    def diff(self, expr: Scalar, var: Scalar) -> Scalar:
        """Partial derivative ``∂expr/∂var`` (``var`` one of :meth:`symbols`)."""

    def time_derivative(self, expr: Scalar, coordinates: Sequence[Scalar], rates: Sequence[Scalar],
                        accelerations: Sequence[Scalar] | None = None) -> Scalar:
        """Total time derivative along the motion:

        .. math:: \\frac{d}{dt} f(q, \\dot q) = \\sum_\\alpha \\frac{\\partial f}{\\partial q^\\alpha}\\dot q^\\alpha
                  + \\sum_\\alpha \\frac{\\partial f}{\\partial \\dot q^\\alpha}\\ddot q^\\alpha
        """
        total = self.zero
        for q, qd in zip(coordinates, rates):
            total = total + self.diff(expr, q) * qd
        if accelerations is not None:
            for qd, qdd in zip(rates, accelerations):
                total = total + self.diff(expr, qd) * qdd
        return total

    def jacobian(self, exprs: Sequence[Scalar], variables: Sequence[Scalar]) -> list[list[Scalar]]:
        """``J[i][j] = ∂exprs[i]/∂variables[j]`` (a backend may do this in one pass)."""
        return [[self.diff(e, v) for v in variables] for e in exprs]

    @abc.abstractmethod
    def substitute(self, expr: Scalar, mapping: dict) -> Scalar:
        """``expr`` with the symbols in ``mapping`` replaced by the given expressions."""

    # -- inspecting -----------------------------------------------------------
    @property
    def zero(self) -> Scalar:
        return self.constant(0)

    @abc.abstractmethod
    def is_zero(self, expr: Scalar) -> bool:
        """True when ``expr`` is structurally the number zero (no simplification)."""

    @abc.abstractmethod
    def to_sympy(self, expr: Scalar):
        """The expression as a sympy expression (for printing, counting, checking)."""

    def to_sympy_list(self, exprs: Iterable[Scalar]) -> list:
        return [self.to_sympy(e) for e in exprs]

    def simplify(self, expr: Scalar) -> Scalar:
        raise BackendLimitation(f"the {self.name} backend cannot simplify expressions exactly")

    def count_ops(self, exprs: Sequence[Scalar]) -> tuple[int, int]:
        """Operation count ``(before, after)`` common-subexpression elimination."""
        return dag.count_operations(self.graph(exprs))

    def graph(self, exprs: Sequence[Scalar]):
        """The expressions as one hash-consed :class:`~eombench.graph.dag.Graph`."""
        return sympy_reader.from_sympy(self.to_sympy_list(exprs))

    def formation_context(self):
        """A context manager in force while a method forms (engine settings)."""
        return contextlib.nullcontext()

    # -- for a user of the formed result (``eombench.form``) ---------------------
    def matrix(self, rows: Sequence[Sequence[Scalar]]):
        """``rows`` as the engine's own matrix (sympy ``Matrix``, SymEngine ``DenseMatrix``, CasADi ``SX``)."""
        raise BackendLimitation(f"the {self.name} backend has no matrix type here")

    def numeric_function(self, inputs: Sequence[Sequence[Scalar]], outputs: Sequence[Scalar]) -> Callable:
        """``outputs`` compiled once into a numeric function of the arrays ``inputs`` (each a list of symbols), by the
        engine's own fast route; the function takes one float array per input and returns the outputs as a flat
        float64 array."""
        raise BackendLimitation(f"the {self.name} backend has no numeric route here")


# ---------------------------------------------------------------------------
# 3-D vectors and matrices over backend scalars
# ---------------------------------------------------------------------------


def whole(value):
    """``value``, or the integer it equals when it is a float of integer value (``1.0`` → ``1``, ``-0.0`` → ``0``).

    The number is the same; what changes is that every backend folds ``1·x``, ``0·x`` and ``c + (1 − c)``
    for it as it does for a file written with integers.  A URDF's axes and identity rotations are floats, and
    sympy and SymEngine keep a float factor ``1.0`` (``1.0*x`` is another node than ``x``, so it costs a
    multiplication and breaks the sharing of ``x``): on solo12 it was 12 % of Newton–Euler's τ after CSE on
    SymEngine and sympy, and 23 % of the composite rigid bodies'.  CasADi folds ``1.0`` itself.
    """
    return int(value) if isinstance(value, float) and value.is_integer() else value


class Vec:
    """A 3-vector of backend scalars: ``+``, ``-``, scalar ``*``, :meth:`dot`, :meth:`cross`."""

    __slots__ = ("x",)

    def __init__(self, components: Iterable[Scalar]):
        self.x = tuple(components)
        assert len(self.x) == 3

    def __iter__(self):
        return iter(self.x)

    def __getitem__(self, k):
        return self.x[k]

    def __add__(self, other: Vec) -> Vec:
        return Vec(a + b for a, b in zip(self.x, other.x))

    def __sub__(self, other: Vec) -> Vec:
        return Vec(a - b for a, b in zip(self.x, other.x))

    def __neg__(self) -> Vec:
        return Vec(-a for a in self.x)

    def __mul__(self, s: Scalar) -> Vec:
        return Vec(a * s for a in self.x)

    __rmul__ = __mul__

    def dot(self, other: Vec) -> Scalar:
        a, b = self.x, other.x
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

    def cross(self, other: Vec) -> Vec:
        a, b = self.x, other.x
        return Vec((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))

    def map(self, f: Callable[[Scalar], Scalar]) -> Vec:
        return Vec(f(a) for a in self.x)

    def __repr__(self) -> str:
        return f"Vec{self.x!r}"


class Mat:
    """A 3×3 matrix of backend scalars, row-major: ``A @ v``, ``A @ B``, ``A.T``."""

    __slots__ = ("rows",)

    def __init__(self, rows: Iterable[Iterable[Scalar]]):
        self.rows = tuple(tuple(r) for r in rows)

    @property
    def T(self) -> Mat:
        return Mat(zip(*self.rows))

    def __matmul__(self, other):
        if isinstance(other, Vec):
            return Vec(r[0] * other.x[0] + r[1] * other.x[1] + r[2] * other.x[2] for r in self.rows)
        cols = list(zip(*other.rows))
        return Mat((r[0] * c[0] + r[1] * c[1] + r[2] * c[2] for c in cols) for r in self.rows)

    def __getitem__(self, ij):
        i, j = ij
        return self.rows[i][j]

    def map(self, f: Callable[[Scalar], Scalar]) -> Mat:
        return Mat((f(a) for a in r) for r in self.rows)

    def __repr__(self) -> str:
        return f"Mat{self.rows!r}"


def vec(backend: Backend, v) -> Vec:
    """A model vector (tuple of parameters) as a backend :class:`Vec`."""
    return Vec(backend.constant(a) for a in v)


def mat(backend: Backend, m) -> Mat:
    """A model 3×3 matrix (tuple of tuples) as a backend :class:`Mat`."""
    return Mat((backend.constant(a) for a in row) for row in m)


def axis_rotation(backend: Backend, axis: Vec, c: Scalar, s: Scalar) -> Mat:
    """Rotation by the angle with cosine ``c`` and sine ``s`` about the unit ``axis``
    (Rodrigues: ``R = c I + s [e]× + (1 − c) e eᵀ``).

    Exact zeros in ``axis`` make the matching terms vanish, so a rotation about
    ``z`` is the familiar ``[[c, −s, 0], [s, c, 0], [0, 0, 1]]``.
    """
    x, y, z = axis.x
    k = 1 - c
    return Mat((
        (c + k * x * x, k * x * y - s * z, k * x * z + s * y),
        (k * x * y + s * z, c + k * y * y, k * y * z - s * x),
        (k * x * z - s * y, k * y * z + s * x, c + k * z * z),
    ))
