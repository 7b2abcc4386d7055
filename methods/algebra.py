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

    @abc.abstractmethod
    def sign(self, x: Scalar) -> Scalar:
        """``sgn x`` (−1, 0, 1): the dry friction ``f_c sgn q̇`` of a joint
        (:func:`~eombench.methods.kinematics.joint_friction`).  Its derivative is zero wherever it has one, and
        every backend's :meth:`diff` says so (no Dirac delta at 0: the equations hold for ``q̇ ≠ 0``, and at
        ``q̇ = 0`` the sign model takes the middle of the friction cone, 0)."""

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


_ZEROS: dict[int, object] = {}
_ONES: dict[int, object] = {}


def register_constants(zero, one) -> None:
    """Make a backend's zero and one known to :class:`Vec` and :class:`Mat` (by identity: a backend gives the same
    object for every ``constant(0)`` and every ``constant(1)``); they are kept alive here."""
    _ZEROS[id(zero)] = zero
    _ONES[id(one)] = one


def _masks(values) -> tuple[int, int]:
    """The bits of ``values`` that are a backend's zero, and those that are its one."""
    z = o = 0
    for k, v in enumerate(values):
        if id(v) in _ZEROS:
            z |= 1 << k
        elif id(v) in _ONES:
            o |= 1 << k
    return z, o


def _sum(terms: list, zero):
    """``t_1 + t_2 + …`` left to right (the order the written-out sum has), ``zero`` for no term."""
    if not terms:
        return zero
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


class Vec:
    """A 3-vector of backend scalars: ``+``, ``-``, scalar ``*``, :meth:`dot`, :meth:`cross`.

    The arithmetic is written out component by component.  A component that is a backend's zero or one
    (:func:`register_constants`: the model's constants, the rest vectors) is marked as such, and a product with a
    zero or a one and a sum with a zero are not built: the backend would fold them anyway, so the expressions are
    the same, and a formation spends its backend calls on the terms that can be non-zero (a rotation about ``z``
    has four zeros and a one, a diagonal inertia six zeros).
    """

    __slots__ = ("x", "z", "o")

    def __init__(self, components: Iterable[Scalar]):
        x = components if type(components) is tuple else tuple(components)
        if len(x) != 3:
            raise ValueError(f"a Vec has 3 components, not {len(x)}")
        self.x = x
        self.z, self.o = _masks(x)

    def __iter__(self):
        return iter(self.x)

    def __getitem__(self, k):
        return self.x[k]

    def __add__(self, other: Vec) -> Vec:
        a, b = self.x, other.x
        za, zb = self.z, other.z
        if not (za | zb):
            return _vec((a[0] + b[0], a[1] + b[1], a[2] + b[2]))
        return _vec(tuple(b[k] if za >> k & 1 else a[k] if zb >> k & 1 else a[k] + b[k] for k in range(3)),
                    za & zb, (self.o & zb) | (other.o & za))

    def __sub__(self, other: Vec) -> Vec:
        a, b = self.x, other.x
        za, zb = self.z, other.z
        if not (za | zb):
            return _vec((a[0] - b[0], a[1] - b[1], a[2] - b[2]))
        return _vec(tuple(a[k] if zb >> k & 1 else -b[k] if za >> k & 1 else a[k] - b[k] for k in range(3)),
                    za & zb, self.o & zb)

    def __neg__(self) -> Vec:
        a, z = self.x, self.z
        if not z:
            return _vec((-a[0], -a[1], -a[2]))
        return _vec(tuple(a[k] if z >> k & 1 else -a[k] for k in range(3)), z)

    def __mul__(self, s: Scalar) -> Vec:
        a, z, o = self.x, self.z, self.o
        if not (z | o):
            return _vec((a[0] * s, a[1] * s, a[2] * s))
        return _vec(tuple(a[k] if z >> k & 1 else s if o >> k & 1 else a[k] * s for k in range(3)), z)

    __rmul__ = __mul__

    def dot(self, other: Vec) -> Scalar:
        a, b = self.x, other.x
        za, zb = self.z, other.z
        if not (za | zb | self.o | other.o):
            return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        return _sum([_product(a[k], b[k], self.o >> k & 1, other.o >> k & 1) for k in range(3)
                     if not (za >> k & 1 or zb >> k & 1)], a[_first(za)] if za else b[_first(zb)])

    def cross(self, other: Vec) -> Vec:
        a, b = self.x, other.x
        za, zb, oa, ob = self.z, other.z, self.o, other.o
        if not (za | zb | oa | ob):
            return _vec((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))
        zero = a[_first(za)] if za else b[_first(zb)] if zb else None
        out, z = [], 0
        for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):      # (a × b)_k = a_i b_j − a_j b_i
            plus = None if (za >> i | zb >> j) & 1 else _product(a[i], b[j], oa >> i & 1, ob >> j & 1)
            minus = None if (za >> j | zb >> i) & 1 else _product(a[j], b[i], oa >> j & 1, ob >> i & 1)
            if plus is None and minus is None:
                out.append(zero)
                z |= 1 << k
            else:
                out.append(-minus if plus is None else plus if minus is None else plus - minus)
        return _vec(tuple(out), z)

    def map(self, f: Callable[[Scalar], Scalar]) -> Vec:
        a = self.x
        return Vec((f(a[0]), f(a[1]), f(a[2])))

    def __repr__(self) -> str:
        return f"Vec{self.x!r}"


def _first(mask: int) -> int:
    """The lowest set bit's position (of a non-zero mask)."""
    return (mask & -mask).bit_length() - 1


def _product(x, y, x_is_one: int, y_is_one: int):
    """``x y``, not built when a factor is a backend's one."""
    return y if x_is_one else x if y_is_one else x * y


def _vec(x: tuple, z: int = 0, o: int = 0) -> Vec:
    """A :class:`Vec` of a 3-tuple made here, with its masks of zeros and ones (not checked again)."""
    v = object.__new__(Vec)
    v.x, v.z, v.o = x, z, o
    return v


class Mat:
    """A 3×3 matrix of backend scalars, row-major: ``A @ v``, ``A @ B``, ``A.T`` (written out entry by entry; zeros
    and ones marked as in :class:`Vec`, bit ``3 r + k`` for entry ``(r, k)``)."""

    __slots__ = ("rows", "z", "o", "_T")

    def __init__(self, rows: Iterable[Iterable[Scalar]]):
        self.rows = tuple(tuple(r) for r in rows)
        self.z, self.o = _masks(e for r in self.rows for e in r)
        self._T = None

    @property
    def T(self) -> Mat:
        """The transpose (made once: a recursion asks ``Rᵀ`` of each placement several times)."""
        t = self._T
        if t is None:
            (a, b, c), (d, e, f), (g, h, i) = self.rows
            t = self._T = _mat(((a, d, g), (b, e, h), (c, f, i)), _transposed(self.z), _transposed(self.o))
            t._T = self
        return t

    def __matmul__(self, other):
        rows, zr, orr = self.rows, self.z, self.o
        if isinstance(other, Vec):
            v, zv, ov = other.x, other.z, other.o
            if not (zr | orr | zv | ov):
                (a, b, c), (d, e, f), (g, h, i) = rows
                x, y, z = v
                return _vec((a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z))
            zero = _zero_of(rows, zr, v, zv)
            out, zo, oo = [], 0, 0
            for r in range(3):
                entry, one = _row_times(rows[r], (zr >> 3 * r) & 7, (orr >> 3 * r) & 7, v, zv, ov, zero)
                out.append(entry)
                zo |= (entry is zero) << r
                oo |= one << r
            return _vec(tuple(out), zo, oo)
        cols = tuple(zip(*other.rows))
        zc, oc = _transposed(other.z), _transposed(other.o)
        if not (zr | orr | zc | oc):
            (a, b, c), (d, e, f), (g, h, i) = rows
            (A, D, G), (B, E, H), (C, F, K) = cols
            return _mat(((a * A + b * D + c * G, a * B + b * E + c * H, a * C + b * F + c * K),
                         (d * A + e * D + f * G, d * B + e * E + f * H, d * C + e * F + f * K),
                         (g * A + h * D + i * G, g * B + h * E + i * H, g * C + h * F + i * K)))
        zero = _zero_of(rows, zr, other.rows[0] + other.rows[1] + other.rows[2], other.z)
        out, zo, oo = [], 0, 0
        for r in range(3):
            row = []
            for k in range(3):
                entry, one = _row_times(rows[r], (zr >> 3 * r) & 7, (orr >> 3 * r) & 7, cols[k],
                                        (zc >> 3 * k) & 7, (oc >> 3 * k) & 7, zero)
                row.append(entry)
                zo |= (entry is zero) << (3 * r + k)
                oo |= one << (3 * r + k)
            out.append(tuple(row))
        return _mat(tuple(out), zo, oo)

    def __getitem__(self, ij):
        i, j = ij
        return self.rows[i][j]

    def map(self, f: Callable[[Scalar], Scalar]) -> Mat:
        return Mat(tuple((f(r[0]), f(r[1]), f(r[2])) for r in self.rows))

    def __repr__(self) -> str:
        return f"Mat{self.rows!r}"


def _transposed(mask: int) -> int:
    """A 3×3 mask (bit ``3 r + k``) of the transposed matrix."""
    out = 0
    for r in range(3):
        for k in range(3):
            if mask >> (3 * r + k) & 1:
                out |= 1 << (3 * k + r)
    return out


def _zero_of(a: tuple, za: int, b: tuple, zb: int):
    """A backend zero from the marked entries (``a`` rows of a matrix, ``b`` a vector or a flattened matrix), or
    ``None`` when nothing is marked zero (then no entry of a product can be a structural zero)."""
    if za:
        k = _first(za)
        return a[k // 3][k % 3]
    if zb:
        return b[_first(zb)]
    return None


def _row_times(row: tuple, zr: int, orr: int, v: tuple, zv: int, ov: int, zero) -> tuple[Scalar, int]:
    """``row · v`` with the marked zeros and ones of both (3-bit masks), and whether it is a known one."""
    terms, ones = [], 0
    for k in range(3):
        if (zr | zv) >> k & 1:
            continue
        terms.append(_product(row[k], v[k], orr >> k & 1, ov >> k & 1))
        ones += orr >> k & ov >> k & 1
    return _sum(terms, zero), int(len(terms) == 1 and ones == 1)


def _mat(rows: tuple, z: int = 0, o: int = 0) -> Mat:
    """A :class:`Mat` of three 3-tuples made here, with its masks (not checked again)."""
    m = object.__new__(Mat)
    m.rows, m.z, m.o, m._T = rows, z, o, None
    return m


def vec(backend: Backend, v) -> Vec:
    """A model vector (tuple of parameters) as a backend :class:`Vec`."""
    return Vec(backend.constant(a) for a in v)


def mat(backend: Backend, m) -> Mat:
    """A model 3×3 matrix (tuple of tuples) as a backend :class:`Mat`."""
    return Mat((backend.constant(a) for a in row) for row in m)


def numbers_times(A, v) -> tuple:
    """``A v`` of a model matrix and vector (numbers, exact rationals or parameters), in the model's own arithmetic,
    the zeros left out (the same sum ``mat(A) @ vec(v)`` forms)."""
    return tuple(_sum([a * x for a, x in zip(row, v) if a != 0 and x != 0], 0) for row in A)


def placed(backend: Backend, A, B: Mat) -> Mat:
    """``A B`` of a model matrix ``A`` (numbers, tuple of tuples) and a backend :class:`Mat` ``B``: the expressions
    of ``mat(backend, A) @ B``, with ``A``'s zeros, ones and minus ones folded in Python — a joint's fixed rotation
    that is the identity or a quarter turn (a signed permutation) costs no backend operation but the signs."""
    if all(A[r][k] == (1 if r == k else 0) for r in range(3) for k in range(3)):
        return B
    rows, zb, ob = B.rows, B.z, B.o
    zero = backend.zero
    out = []
    for r in range(3):
        row = []
        for c in range(3):
            total = None
            for k in range(3):
                a = A[r][k]
                bit = 1 << (3 * k + c)
                if a == 0 or zb & bit:
                    continue
                b = rows[k][c]
                term = backend.constant(a) if ob & bit else b if a == 1 else -b if a == -1 else backend.constant(a) * b
                total = term if total is None else total + term
            row.append(zero if total is None else total)
        out.append(row)
    return Mat(out)


def axis_rotation(backend: Backend, axis: Vec, c: Scalar, s: Scalar) -> Mat:
    """Rotation by the angle with cosine ``c`` and sine ``s`` about the unit ``axis``
    (Rodrigues: ``R = c I + s [e]× + (1 − c) e eᵀ``).

    Exact zeros in ``axis`` make the matching terms vanish, so a rotation about
    ``z`` is the familiar ``[[c, −s, 0], [s, c, 0], [0, 0, 1]]``.
    """
    x, y, z = axis.x
    if axis.o and not axis.o & (axis.o - 1) and axis.z == 0b111 ^ axis.o:     # a unit coordinate axis, marked
        zero, one = axis.x[_first(axis.z)], axis.x[_first(axis.o)]
        k = _first(axis.o)                                  # the axis; (i, j) the plane it turns, i → j
        i, j = (k + 1) % 3, (k + 2) % 3
        entries = [[zero] * 3 for _ in range(3)]
        entries[k][k] = one
        entries[i][i] = entries[j][j] = c
        entries[i][j], entries[j][i] = -s, s
        return Mat(entries)
    k = 1 - c
    return Mat((
        (c + k * x * x, k * x * y - s * z, k * x * z + s * y),
        (k * x * y + s * z, c + k * y * y, k * y * z - s * x),
        (k * x * z - s * y, k * y * z + s * x, c + k * z * z),
    ))
