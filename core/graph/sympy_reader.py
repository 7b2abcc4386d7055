"""sympy expressions to graphs and back: :func:`from_sympy`, :func:`to_sympy`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import sympy as sp

from eombench.graph.dag import ADD, CONST, COS, MUL, POW, SIN, SYM, Graph, graph_of_tree, tree_kind


def from_sympy(exprs: Sequence) -> Graph:
    """The graph of sympy expressions (each distinct subexpression once)."""
    def constant(x):
        if isinstance(x, sp.Integer):
            return int(x)
        if isinstance(x, sp.Rational):
            return Fraction(int(x.p), int(x.q))
        if isinstance(x, sp.Float):
            return float(x)
        if x is sp.pi:
            return math.pi
        if x is sp.E:
            return math.e
        raise ValueError(f"cannot put the number {x!r} in an expression graph")

    exprs = [sp.sympify(e) for e in exprs]      # alive until the graph is built: keyed by id
    return graph_of_tree(exprs, constant, tree_kind(sp.sin, sp.cos, sp.sign), key=id)


def to_sympy(graph: Graph) -> list:
    """The outputs of ``graph`` as sympy expressions (each node built once)."""
    built: list = [None] * graph.size
    symbols: dict = {}
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        if op == SYM:
            built[k] = symbols.setdefault(v, sp.Symbol(v, real=True))
        elif op == CONST:
            built[k] = sp.Float(v) if isinstance(v, float) else sp.Rational(v)
        elif op == ADD:
            built[k] = sp.Add(*[built[c] for c in a])
        elif op == MUL:
            built[k] = sp.Mul(*[built[c] for c in a])
        elif op == POW:
            built[k] = sp.Pow(built[a[0]], sp.Rational(v) if not isinstance(v, float) else sp.Float(v))
        elif op == SIN:
            built[k] = sp.sin(built[a[0]])
        elif op == COS:
            built[k] = sp.cos(built[a[0]])
        else:
            built[k] = sp.sign(built[a[0]])
    return [built[o] for o in graph.outputs]


