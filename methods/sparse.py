"""Arithmetic with structural zeros, for the recursions that make thousands of small products.

The algebra layer's :class:`~eombench.methods.algebra.Vec` and :class:`~eombench.methods.algebra.Mat` mark the
zeros and ones of their entries and keep the handout's notation (``R.T @ w``); here a vector is a plain 3-tuple and
a structural zero is ``None``, and every operation is written out, for the hot paths where the Python around each
backend call would otherwise cost as much as the backend's own work: the composite rigid bodies, and Newton–Euler's
inverse dynamics.  Nothing here is a method; the methods use it.
"""

from __future__ import annotations

from dataclasses import dataclass

from eombench.methods.algebra import Backend, Mat, Vec
from eombench.methods.kinematics import BodyFrame


class Sparse:
    """Arithmetic on backend scalars in which ``None`` is a structural zero.

    Placements, axes and inertias are full of exact zeros (a joint about ``z``, a link
    along ``x``, a massless body).  Each constant is asked once, on the way in, whether
    it is zero (:meth:`scalar`); from then on a product with a zero is never built and a
    sum skips it, so the formed expressions carry only the terms that can be non-zero —
    without asking the backend about every intermediate result (costly in CasADi), and
    without sympy's ``0 · (long expression)``, which it folds only after querying the
    long expression's assumptions.  :meth:`out` turns a structural zero back into the
    backend's zero.

    Vectors are plain 3-tuples and 3×3 matrices three row tuples (``A[k][l]``), and the operations on them are
    written out: a formation makes thousands of them, and the Python around each backend call was as much time as
    the backend's own work (the iiwa's ``M, h, g`` on SymEngine: 1,560 backend operations).  The model's numbers can be
    folded in Python before they become backend constants (:meth:`number`).
    """

    def __init__(self, backend: Backend):
        self.backend = backend
        self.zero_vec = (None, None, None)
        self._float_zero = backend.constant(0.0)
        self._zero = backend.zero
        self.one = backend.constant(1)
        self.half, self.two = self.one / 2, backend.constant(2)

    # -- in and out -------------------------------------------------------------------
    def scalar(self, x):
        """``None`` for a zero: the backend's zero, or the float ``0.0`` of a numeric model (which sympy and
        SymEngine keep as a number of its own that does not equal ``0``)."""
        if x is self._zero:
            return None
        if x is self.one:
            return x
        return None if self.backend.is_zero(x) or (x == self._float_zero) is True else x

    def number(self, x):
        """A model number (folded in Python, :func:`own_inertia`) as a backend scalar, ``None`` for zero."""
        return None if x == 0 else self.backend.constant(x)

    def vec(self, v) -> tuple:
        scalar = self.scalar
        a, b, c = v
        return scalar(a), scalar(b), scalar(c)

    def mat(self, A: Mat) -> tuple:
        return tuple(self.vec(row) for row in A.rows)

    def out(self, x):
        return self._zero if x is None else x

    def out_vec(self, v) -> Vec:
        z = self._zero
        return Vec(z if e is None else e for e in v)

    def out_mat(self, A) -> Mat:
        return Mat(self.out_vec(row) for row in A)

    # -- scalars ----------------------------------------------------------------------
    def mul(self, x, y):
        """``x y``, ``None`` if either is a structural zero, a factor that is the backend's one left out."""
        if x is None or y is None:
            return None
        one = self.one
        return y if x is one else x if y is one else x * y

    @staticmethod
    def add(*terms):
        total = None
        for t in terms:
            if t is not None:
                total = t if total is None else total + t
        return total

    @staticmethod
    def sub(x, y):
        if y is None:
            return x
        return -y if x is None else x - y

    # -- 3-vectors and 3×3 matrices ------------------------------------------------------------------------------
    def dot(self, u, v):
        """``u·v`` of two 3-tuples."""
        one = self.one
        a0, a1, a2 = u
        b0, b1, b2 = v
        total = None
        if a0 is not None and b0 is not None:
            total = b0 if a0 is one else a0 if b0 is one else a0 * b0
        if a1 is not None and b1 is not None:
            t = b1 if a1 is one else a1 if b1 is one else a1 * b1
            total = t if total is None else total + t
        if a2 is not None and b2 is not None:
            t = b2 if a2 is one else a2 if b2 is one else a2 * b2
            total = t if total is None else total + t
        return total

    def scale(self, v, s) -> tuple:
        if s is None:
            return self.zero_vec
        one = self.one
        a0, a1, a2 = v
        if s is one:
            return v
        return (None if a0 is None else s if a0 is one else a0 * s, None if a1 is None else s if a1 is one else a1 * s,
                None if a2 is None else s if a2 is one else a2 * s)

    @staticmethod
    def plus(*vs) -> tuple:
        """The sum of 3-tuples."""
        if len(vs) == 2:
            (a0, a1, a2), (b0, b1, b2) = vs
            return (b0 if a0 is None else a0 if b0 is None else a0 + b0,
                    b1 if a1 is None else a1 if b1 is None else a1 + b1,
                    b2 if a2 is None else a2 if b2 is None else a2 + b2)
        out = []
        for parts in zip(*vs):
            total = None
            for t in parts:
                if t is not None:
                    total = t if total is None else total + t
            out.append(total)
        return tuple(out)

    @staticmethod
    def minus(u, v) -> tuple:
        a0, a1, a2 = u
        b0, b1, b2 = v
        return (a0 if b0 is None else -b0 if a0 is None else a0 - b0,
                a1 if b1 is None else -b1 if a1 is None else a1 - b1,
                a2 if b2 is None else -b2 if a2 is None else a2 - b2)

    @staticmethod
    def neg(v) -> tuple:
        return tuple(None if a is None else -a for a in v)

    def cross(self, u, v) -> tuple:
        one = self.one
        a0, a1, a2 = u
        b0, b1, b2 = v
        out = []
        for x, y, z, w in ((a1, b2, a2, b1), (a2, b0, a0, b2), (a0, b1, a1, b0)):   # x y − z w
            p = None if x is None or y is None else y if x is one else x if y is one else x * y
            m = None if z is None or w is None else w if z is one else z if w is one else z * w
            out.append(p if m is None else -m if p is None else p - m)
        return tuple(out)

    def apply(self, A, v) -> tuple:
        """``A v``."""
        dot = self.dot
        r0, r1, r2 = A
        return dot(r0, v), dot(r1, v), dot(r2, v)

    def apply_T(self, A, v) -> tuple:
        """``Aᵀ v``."""
        (a, b, c), (d, e, f), (g, h, i) = A
        dot = self.dot
        return dot((a, d, g), v), dot((b, e, h), v), dot((c, f, i), v)

    @staticmethod
    def is_zero(*parts) -> bool:
        """Every scalar of the given scalars, 3-tuples and row tuples is a structural zero."""
        for part in parts:
            if type(part) is tuple:
                for e in part:
                    if e is not None and (type(e) is not tuple or not Sparse.is_zero(e)):
                        return False
            elif part is not None:
                return False
        return True


def symmetric(entry) -> tuple:
    """The symmetric 3×3 matrix (row tuples) with ``entry(k, l)`` for ``k ≤ l``: each pair formed once."""
    a, b, c, d, e, f = entry(0, 0), entry(0, 1), entry(0, 2), entry(1, 1), entry(1, 2), entry(2, 2)
    return (a, b, c), (b, d, e), (c, e, f)




@dataclass(frozen=True)
class Placement:
    """Body ``i``'s placement in its parent (``R`` body → parent, ``p`` its origin there) and its
    joint axis ``z`` in its own frame, with structural zeros as ``None``."""

    index: int
    parent: int | None
    revolute: bool
    R: tuple
    p: tuple
    z: tuple

    @classmethod
    def of(cls, s: Sparse, b: BodyFrame) -> Placement:
        return cls(b.index, b.parent, b.revolute, s.mat(b.R_local), s.vec(b.p_local), s.vec(b.axis_local))


def body_centre(s: Sparse, b: BodyFrame) -> tuple:
    """Body ``i``'s ``m``, ``c`` and ``J_C`` in its axes (structural zeros ``None``), from the model's numbers."""
    link, number = b.link, s.number
    J = link.inertia
    return (number(link.mass), tuple(number(x) for x in link.com),
            symmetric(lambda k, l: number(J[k][l])))


__all__ = ["Placement", "Sparse", "body_centre", "symmetric"]
