"""Symbolic backends behind :class:`~eombench.methods.algebra.Backend`.

``get_backend(name)`` returns one; ``BACKENDS`` lists them.  This module holds
only the engine-specific glue: a method file never changes for a new backend.
"""

from __future__ import annotations

import casadi
import numpy as np
import symengine
import sympy as sp
from sympy.core.parameters import distribute

from eombench.graph import casadi_reader, symengine_reader, sympy_reader
from eombench.graph.dag import map_shared
from eombench.methods.algebra import Backend, BackendLimitation, register_constants


class SympyBackend(Backend):
    """SymPy: exact rationals, exact simplification, the reference for the others."""

    name = "sympy"
    exact = True
    register_constants(sp.S.Zero, sp.S.One)

    def symbols(self, prefix, n):
        return list(sp.symbols(f"{prefix}1:{n + 1}", real=True)) if n else []

    def _constant(self, value):
        return sp.sympify(value)

    def sin(self, x):
        return sp.sin(x)

    def cos(self, x):
        return sp.cos(x)

    def sign(self, x):
        return sp.sign(x)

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
        replace = {sp.sympify(k): sp.sympify(v) for k, v in mapping.items()}
        expr = sp.sympify(expr)
        return map_shared(expr, {}, lambda atom: replace.get(atom, atom), _rebuild, key=id)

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
        return map_shared(sp.sympify(root), cache,
                          lambda atom: seeds.get(atom, sp.S.Zero) if atom.is_Symbol else sp.S.Zero,
                          _derivative_rule)

    def is_zero(self, expr):
        return expr == 0

    def to_sympy(self, expr):
        return sp.sympify(expr)

    def formation_context(self):
        """sympy distributes a number over a sum (``2*(x + y) -> 2*x + 2*y``),
        which copies shared subexpressions term by term; formation keeps them."""

        return distribute(False)

    def simplify(self, expr):
        return sp.trigsimp(sp.expand(sp.simplify(expr)))

    def matrix(self, rows):
        return sp.Matrix(rows)

    def numeric_function(self, inputs, outputs):
        """Through SymEngine: the expressions become one graph (each distinct subexpression once,
        :mod:`eombench.graph.dag`), rebuilt as SymEngine expressions and compiled by its ``Lambdify`` with CSE — not
        sympy's ``lambdify``, whose ``cse`` walks the expressions as trees (:mod:`sympy.cse` took minutes on the
        iiwa's residuals, see the README's code generation)."""
        graph = self.graph(list(outputs))
        names = {str(s): symengine.Symbol(str(s)) for row in inputs for s in row}
        rebuilt = graph.evaluate(names, (symengine.sin, symengine.cos, symengine.sign))
        return _lambdified([[names[str(s)] for s in row] for row in inputs], rebuilt)


def _rebuild(e, args):
    """``e`` with new arguments (the same object if none changed)."""
    return e if all(a is b for a, b in zip(args, e.args)) else e.func(*args)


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
    if isinstance(e, sp.sign):
        return sp.S.Zero                     # sgn' = 0 wherever it has a derivative (Backend.sign)
    if all(x == 0 for x in d):
        return sp.S.Zero
    raise ValueError(f"cannot differentiate {type(e).__name__} ({e}); formed expressions may use + - * /, "
                     "integer powers, sin, cos and sign")


class SymEngineBackend(Backend):
    """SymEngine (C++): exact rationals like sympy, with its own memoized ``diff`` and ``subs``.

    SymEngine has no exact trigonometric simplification, so :meth:`simplify`
    raises :class:`BackendLimitation`.
    """

    name = "symengine"
    exact = True
    _constants: dict = {}
    """Every constant made, shared by all instances (SymEngine numbers are immutable): ``constant(0)`` and
    ``constant(1)`` are one object each, which :class:`~eombench.methods.algebra.Vec` knows."""

    def __init__(self):
        self._se, self._reader = symengine, symengine_reader
        self._signed: dict = {}
        """The ``sgn x`` this instance made, by the symbol ``x`` (:meth:`diff` takes their derivatives as zero)."""

    def symbols(self, prefix, n):
        return [self._se.Symbol(f"{prefix}{k}") for k in range(1, n + 1)]

    def _constant(self, value):
        key = (type(value), value)
        found = self._constants.get(key)
        if found is None:                   # a Python number straight to its SymEngine number (sympify: twice the time)
            kind = key[0]
            found = self._constants[key] = self._se.RealDouble(value) if kind is float else \
                self._se.Integer(value) if kind is int else self._se.sympify(value)
        return found

    def sin(self, x):
        return self._se.sin(x)

    def cos(self, x):
        return self._se.cos(x)

    def sign(self, x):
        made = self._se.sign(x)
        if isinstance(x, self._se.Symbol):           # sgn q̇ of a rate: its derivative is zero (Backend.sign)
            self._signed.setdefault(x, []).append(made)
        return made

    def diff(self, expr, var):
        """SymEngine's ``diff``; where ``var`` is a symbol this instance made ``sgn var`` of, SymEngine's unevaluated
        ``Derivative(sign(var), var)`` is zero (:meth:`Backend.sign`) — a robot without dry friction makes none."""
        derivative = self._se.diff(expr, var)
        signs = self._signed.get(var)
        if signs:
            derivative = derivative.xreplace({self._se.Derivative(s, var): self._se.Integer(0) for s in signs})
        return derivative

    def substitute(self, expr, mapping):
        return self._se.sympify(expr).xreplace({self._se.sympify(k): self._se.sympify(v) for k, v in mapping.items()})

    def is_zero(self, expr):
        """Only a number can be the number zero: SymEngine's ``==`` with ``0`` (1.3 µs) is asked of numbers
        alone, the rest answered by ``is_Number`` (0.06 µs)."""
        number = getattr(expr, "is_Number", None)
        return expr == 0 if number is None else number and expr == 0

    def to_sympy(self, expr):
        return sympy_reader.to_sympy(self.graph([expr]))[0]

    def to_sympy_list(self, exprs):
        return sympy_reader.to_sympy(self.graph(exprs))

    def graph(self, exprs):
        return self._reader.from_symengine([self._se.sympify(e) for e in exprs])

    def matrix(self, rows):
        return self._se.DenseMatrix([[self._se.sympify(e) for e in row] for row in rows])

    def numeric_function(self, inputs, outputs):
        """SymEngine's ``Lambdify`` with its CSE."""
        return _lambdified(inputs, [self._se.sympify(e) for e in outputs])


def _lambdified(inputs, outputs):
    """``symengine.Lambdify`` of ``outputs`` in the symbols ``inputs`` (one list per input array), with CSE: a function
    of the input arrays that returns the outputs flat."""
    flat = [s for row in inputs for s in row]
    compiled = symengine.Lambdify(flat, [symengine.sympify(e) for e in outputs], cse=True, real=True)

    def function(*arrays):
        return np.asarray(compiled(np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])),
                          dtype=float).ravel()

    return function


class CasadiBackend(Backend):
    """CasADi ``SX``: scalar expression graphs in double precision, built for speed.

    Numbers are doubles (no exact rationals), and CasADi has no exact
    simplification: :meth:`simplify` raises :class:`BackendLimitation`, and the
    harness checks its results numerically.  Robot parameters that are sympy
    symbols become ``SX`` symbols of the same name.
    """

    name = "casadi"
    exact = False
    _numbers: dict = {}
    """Every numeric constant made, shared by all instances (an ``SX`` constant is never changed in place):
    ``constant(0)`` and ``constant(1)`` are one object each, which :class:`~eombench.methods.algebra.Vec` knows.
    A constant with a robot parameter in it is this instance's (its ``SX`` symbols are)."""

    def __init__(self):
        self._ca, self._reader = casadi, casadi_reader
        self._symbols: dict[str, object] = {}
        self._constants: dict = {}

    def _symbol(self, name: str):
        found = self._symbols.get(name)
        if found is None:
            found = self._symbols[name] = self._ca.SX.sym(name)
        return found

    def symbols(self, prefix, n):
        return [self._symbol(f"{prefix}{k}") for k in range(1, n + 1)]

    def _constant(self, value):
        key = (type(value), value)
        cache = self._numbers if isinstance(value, (int, float)) or getattr(value, "is_Number", False) \
            else self._constants
        found = cache.get(key)
        if found is None:
            found = cache[key] = self._from_sympy(value)
        return found

    def _from_sympy(self, value):
        if isinstance(value, (int, float)):
            return self._ca.SX(float(value))
        expr = sp.sympify(value)
        if expr.is_Number:
            return self._ca.SX(float(expr))
        ca = self._ca

        def leaf(atom):
            if atom.is_Symbol:
                return self._symbol(atom.name)
            if atom.is_number:
                return ca.SX(float(atom))
            raise ValueError(f"cannot put {atom!r} in a casadi expression")

        def node(e, args):
            if e.is_Add:
                return sum(args[1:], args[0])
            if e.is_Mul:
                out = args[0]
                for a in args[1:]:
                    out = out * a
                return out
            if e.is_Pow:
                return args[0] ** args[1]
            if isinstance(e, sp.sin):
                return ca.sin(args[0])
            if isinstance(e, sp.cos):
                return ca.cos(args[0])
            if isinstance(e, sp.sign):
                return ca.sign(args[0])
            raise ValueError(f"cannot put {type(e).__name__} ({e}) in a casadi expression")

        return map_shared(expr, {}, leaf, node)

    def sin(self, x):
        return self._ca.sin(x)

    def cos(self, x):
        return self._ca.cos(x)

    def sign(self, x):
        return self._ca.sign(x)                  # CasADi's derivative of sign is zero

    def diff(self, expr, var):
        return self._ca.densify(self._ca.jacobian(self._ca.SX(expr), var))

    def jacobian(self, exprs, variables):
        ca = self._ca
        if not exprs or not variables:
            return [[self.zero] * len(variables) for _ in exprs]
        J = ca.densify(ca.jacobian(ca.vertcat(*[ca.SX(e) for e in exprs]), ca.vertcat(*variables)))
        return [[J[i, j] for j in range(len(variables))] for i in range(len(exprs))]

    def time_derivative(self, expr, coordinates, rates, accelerations=None):
        ca = self._ca
        x, v = list(coordinates), list(rates)
        if accelerations is not None:
            x, v = x + list(rates), v + list(accelerations)
        return ca.jtimes(ca.SX(expr), ca.vertcat(*x), ca.vertcat(*v))

    def substitute(self, expr, mapping):
        ca = self._ca
        keys = [self._symbol(str(k)) if not isinstance(k, ca.SX) else k for k in mapping]
        values = [ca.SX(v) if not isinstance(v, ca.SX) else v for v in mapping.values()]
        return ca.substitute(ca.SX(expr), ca.vertcat(*keys), ca.vertcat(*values))

    def is_zero(self, expr):
        return bool(self._ca.SX(expr).is_zero())

    def to_sympy(self, expr):
        return sympy_reader.to_sympy(self.graph([expr]))[0]

    def to_sympy_list(self, exprs):
        return sympy_reader.to_sympy(self.graph(exprs))

    def graph(self, exprs):
        return self._reader.from_casadi([self._ca.SX(e) for e in exprs])

    def matrix(self, rows):
        ca = self._ca
        return ca.vertcat(*[ca.horzcat(*[ca.SX(e) for e in row]) for row in rows]) if rows else ca.SX(0, 0)

    def numeric_function(self, inputs, outputs):
        """A CasADi ``Function`` of the expressions (its virtual machine evaluates the shared graph once)."""
        ca = self._ca
        compiled = ca.Function("eombench_numeric", [ca.vertcat(*row) if row else ca.SX(0, 1) for row in inputs],
                               [ca.vertcat(*[ca.SX(e) for e in outputs])])

        def function(*arrays):
            return np.asarray(compiled(*[np.asarray(a, dtype=float).ravel() for a in arrays]), dtype=float).ravel()

        return function


for _backend in (SymEngineBackend(), CasadiBackend()):
    register_constants(_backend.constant(0), _backend.constant(1))

BACKENDS: dict[str, type[Backend]] = {"sympy": SympyBackend, "symengine": SymEngineBackend, "casadi": CasadiBackend}


def get_backend(name: str | Backend = "sympy") -> Backend:
    """The backend called ``name`` (an instance passes through)."""
    if isinstance(name, Backend):
        return name
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(f"unknown backend '{name}'; known: {', '.join(BACKENDS)}") from None


__all__ = ["BACKENDS", "BackendLimitation", "CasadiBackend", "SymEngineBackend", "SympyBackend", "get_backend"]
