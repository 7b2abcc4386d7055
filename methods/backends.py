"""Symbolic backends behind :class:`~eombench.methods.algebra.Backend`.

``get_backend(name)`` returns one; ``BACKENDS`` lists them.  This module holds
only the engine-specific glue: a method file never changes for a new backend.
"""

from __future__ import annotations

import sympy as sp

from .algebra import Backend, BackendLimitation
from .dag import map_sympy_graph


class SympyBackend(Backend):
    """SymPy: exact rationals, exact simplification, the reference for the others."""

    name = "sympy"
    exact = True

    def symbols(self, prefix, n):
        return list(sp.symbols(f"{prefix}1:{n + 1}", real=True)) if n else []

    def constant(self, value):
        return sp.sympify(value)

    def sin(self, x):
        return sp.sin(x)

    def cos(self, x):
        return sp.cos(x)

    def __init__(self):
        self._derivative_caches: dict = {}

    def diff(self, expr, var):
        return self._forward(expr, ((var, sp.S.One),))

    def time_derivative(self, expr, coordinates, rates, accelerations=None):
        seed = tuple(zip(coordinates, rates))
        if accelerations is not None:
            seed += tuple(zip(rates, accelerations))
        return self._forward(expr, seed)

    def substitute(self, expr, mapping):
        """``expr`` with symbols replaced (each distinct subexpression rebuilt once)."""
        memo = {sp.sympify(k): sp.sympify(v) for k, v in mapping.items()}
        return map_sympy_graph(sp.sympify(expr), memo, lambda atom: atom, lambda e, args: e.func(*args))

    def _forward(self, root, seed):
        """Directional derivative of ``root`` along ``seed`` (symbol -> its derivative).

        sympy's own ``diff`` walks an expression as a tree, so on the shared
        graphs that kinematics produce its cost grows with the tree size
        (exponential in the chain length).  Here every distinct subexpression
        is differentiated once (forward mode, memoized per seed for the whole
        formation), and the results are built with sympy's own constructors.
        """
        cache = self._derivative_caches.setdefault(seed, {})
        seeds = dict(seed)
        return map_sympy_graph(sp.sympify(root), cache,
                          lambda atom: seeds.get(atom, sp.S.Zero) if atom.is_Symbol else sp.S.Zero,
                          _derivative_rule)

    def is_zero(self, expr):
        return expr == 0

    def to_sympy(self, expr):
        return sp.sympify(expr)

    def formation_context(self):
        """sympy distributes a number over a sum (``2*(x + y) -> 2*x + 2*y``),
        which copies shared subexpressions term by term; formation keeps them."""
        from sympy.core.parameters import distribute

        return distribute(False)

    def simplify(self, expr):
        return sp.trigsimp(sp.expand(sp.simplify(expr)))


def _derivative_rule(e, d):
    """Derivative of the node ``e`` from the derivatives ``d`` of its arguments."""
    args = e.args
    if e.is_Add:
        return sp.Add(*[x for x in d if x != 0])
    if e.is_Mul:
        terms = []
        for k, dk in enumerate(d):
            if dk != 0:
                terms.append(sp.Mul(*args[:k], dk, *args[k + 1:]))
        return sp.Add(*terms)
    if e.is_Pow:
        base, expo = args
        if d[1] != 0:
            raise ValueError(f"cannot differentiate a power with a varying exponent: {e}")
        if d[0] == 0:
            return sp.S.Zero
        return expo * base ** (expo - 1) * d[0]
    if isinstance(e, sp.sin):
        return sp.cos(args[0]) * d[0] if d[0] != 0 else sp.S.Zero
    if isinstance(e, sp.cos):
        return -sp.sin(args[0]) * d[0] if d[0] != 0 else sp.S.Zero
    if all(x == 0 for x in d):
        return sp.S.Zero
    raise ValueError(f"cannot differentiate {type(e).__name__} ({e}); formed expressions may use + - * /, "
                     "integer powers, sin and cos")


BACKENDS: dict[str, type[Backend]] = {"sympy": SympyBackend}


def get_backend(name: str | Backend = "sympy") -> Backend:
    """The backend called ``name`` (an instance passes through)."""
    if isinstance(name, Backend):
        return name
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(f"unknown backend '{name}'; known: {', '.join(BACKENDS)}") from None


__all__ = ["BACKENDS", "BackendLimitation", "SympyBackend", "get_backend"]
