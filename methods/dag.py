"""Expression graphs: one representation of formed expressions for all backends.

A formed result is a graph of shared subexpressions (a robot's kinematics
feeds every equation).  Walking it as a tree is what makes symbolic work
explode, so everything the harness does with formed expressions — exact and
numeric evaluation, forward-mode derivatives, operation counts — runs on this
graph, where each distinct subexpression is one node, visited once.

Nodes are hash-consed: structurally equal subexpressions are one node, however
the backend stored them.  So the size of a graph is the same for every backend
that formed the same expression, which is what makes operation counts
comparable (:func:`count_operations`).

Evaluation (:meth:`Graph.evaluate`) works on numpy arrays of any number type:
``float64`` for the fast check against the numeric engines, ``object`` arrays of
exact rationals (``gmpy2.mpq``) for the exact check, and :class:`Dual` numbers
for directional derivatives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable, Iterable, Sequence

import numpy as np

try:  # exact rationals: gmpy2 is ~10x faster than fractions
    from gmpy2 import mpq as _rational
except ImportError:  # pragma: no cover
    _rational = Fraction

SYM, CONST, ADD, MUL, POW, SIN, COS = range(7)
OP_NAMES = {SYM: "symbol", CONST: "constant", ADD: "add", MUL: "mul", POW: "pow", SIN: "sin", COS: "cos"}


class NotExact(ValueError):
    """The graph holds something exact rational arithmetic cannot evaluate."""


@dataclass
class Graph:
    """A hash-consed expression graph.

    ``op[k]``, ``args[k]`` describe node ``k`` (children come before parents);
    ``value[k]`` is the symbol name (``SYM``), the constant (``CONST``) or the
    integer exponent (``POW``); ``outputs`` are the node ids of the expressions.
    """

    op: list
    args: list
    value: list
    outputs: list

    @property
    def size(self) -> int:
        return len(self.op)

    def symbol_names(self) -> set[str]:
        return {self.value[k] for k, o in enumerate(self.op) if o == SYM}

    # -- evaluation -----------------------------------------------------------
    def evaluate(self, values: dict[str, object], number: str = "float", *, cos_sin: dict | None = None,
                 tangents: dict[str, object] | None = None) -> list:
        """Values of the outputs at the given symbol values.

        Parameters
        ----------
        values
            symbol name -> scalar or numpy array (all arrays of one shape).
        number
            ``"float"`` (float64), ``"exact"`` (rationals; every constant must be
            rational and every trig argument a symbol listed in ``cos_sin``), or
            ``"mp"`` (mpmath numbers at the current ``mpmath.mp.prec``).
        cos_sin
            exact mode: symbol name -> (cos, sin) arrays of rationals, e.g. from
            the rational parametrisation of the unit circle.
        tangents
            symbol name -> tangent arrays: evaluate with dual numbers and return
            ``(value, derivative along the tangent)`` pairs.
        """
        if number == "exact":
            lift: Callable = _exact_constant
        elif number == "mp":
            import mpmath

            lift = lambda c: mpmath.mpf(c.p) / c.q if isinstance(c, Fraction) else mpmath.mpf(c)  # noqa: E731
        else:
            lift = float
        sin, cos = _trig(number)
        vals: list = [None] * self.size
        dots: list | None = [None] * self.size if tangents is not None else None
        for k, (op, a) in enumerate(zip(self.op, self.args)):
            if op == SYM:
                name = self.value[k]
                try:
                    vals[k] = values[name]
                except KeyError:
                    raise KeyError(f"no value for symbol '{name}'") from None
                if dots is not None:
                    dots[k] = tangents.get(name, 0)
            elif op == CONST:
                vals[k] = lift(self.value[k])
                if dots is not None:
                    dots[k] = 0
            elif op == ADD:
                total = vals[a[0]]
                for c in a[1:]:
                    total = total + vals[c]
                vals[k] = total
                if dots is not None:
                    d = dots[a[0]]
                    for c in a[1:]:
                        d = d + dots[c]
                    dots[k] = d
            elif op == MUL:
                if dots is None:
                    prod = vals[a[0]]
                    for c in a[1:]:
                        prod = prod * vals[c]
                    vals[k] = prod
                else:
                    prod, d = vals[a[0]], dots[a[0]]
                    for c in a[1:]:
                        d = d * vals[c] + prod * dots[c]
                        prod = prod * vals[c]
                    vals[k], dots[k] = prod, d
            elif op == POW:
                n = self.value[k]
                base = vals[a[0]]
                if not isinstance(n, int) and number == "exact":
                    raise NotExact(f"power with exponent {n}")
                if isinstance(n, int) and n < 0:
                    vals[k] = 1 / (base ** (-n)) if number != "float" else np.float_power(base, n)
                else:
                    vals[k] = base ** n
                if dots is not None:
                    dots[k] = n * base ** (n - 1) * dots[a[0]]
            elif op in (SIN, COS):
                arg = a[0]
                if number == "exact":
                    name = self.value[arg] if self.op[arg] == SYM else None
                    if cos_sin is None or name not in cos_sin:
                        raise NotExact("a trigonometric function of something other than a coordinate")
                    c, s = cos_sin[name]
                    vals[k] = s if op == SIN else c
                    if dots is not None:
                        dots[k] = (c if op == SIN else -s) * dots[arg]
                else:
                    vals[k] = sin(vals[arg]) if op == SIN else cos(vals[arg])
                    if dots is not None:
                        dots[k] = (cos(vals[arg]) if op == SIN else -sin(vals[arg])) * dots[arg]
            else:  # pragma: no cover
                raise ValueError(f"unknown node type {op}")
        if dots is None:
            return [vals[o] for o in self.outputs]
        return [(vals[o], dots[o]) for o in self.outputs]


def _exact_constant(c):
    if isinstance(c, (int, Fraction)):
        return _rational(c.numerator, c.denominator) if isinstance(c, Fraction) else _rational(c)
    raise NotExact(f"the constant {c!r} is not an exact rational")


def _trig(number: str):
    if number == "float":
        return np.sin, np.cos
    if number == "mp":
        import mpmath

        return np.frompyfunc(mpmath.sin, 1, 1), np.frompyfunc(mpmath.cos, 1, 1)
    return None, None


# ---------------------------------------------------------------------------
# Building graphs
# ---------------------------------------------------------------------------


class GraphBuilder:
    """Hash-consing construction: ``node(op, args, value)`` returns an existing
    id when the same node was made before.  ADD and MUL arguments are sorted,
    so ``a + b`` and ``b + a`` are one node."""

    def __init__(self):
        self.op, self.args, self.value = [], [], []
        self._index: dict = {}

    def node(self, op: int, args: Sequence[int] = (), value=None) -> int:
        if op in (ADD, MUL):
            args = tuple(sorted(args))
            if len(args) == 1:
                return args[0]
        else:
            args = tuple(args)
        key = (op, args, value if op != CONST else (type(value).__name__, value))
        found = self._index.get(key)
        if found is not None:
            return found
        self.op.append(op)
        self.args.append(args)
        self.value.append(value)
        self._index[key] = len(self.op) - 1
        return len(self.op) - 1

    def graph(self, outputs: Iterable[int]) -> Graph:
        return Graph(self.op, self.args, self.value, list(outputs))


def map_sympy_graph(root, memo: dict, leaf, node, key=None):
    """Map every distinct subexpression of the sympy expression ``root`` once, children first:
    ``memo[atom] = leaf(atom)``, ``memo[e] = node(e, [memo[c] for c in e.args])``.
    Iterative, so deep expressions do not hit the recursion limit.

    ``key`` (e.g. ``id``) keys ``memo`` by something cheaper than the expression: sympy compares
    two equal but distinct expressions by walking both trees, which on the shared graphs of a
    formation costs as much as the tree.  By ``id`` every object is visited once (objects must stay
    alive while ``memo`` is in use: here, held by ``root``).
    """
    k = key or (lambda e: e)
    stack = [(root, False)]
    while stack:
        e, ready = stack.pop()
        if k(e) in memo:
            continue
        if e.is_Atom:
            memo[k(e)] = leaf(e)
        elif not ready:
            stack.append((e, True))
            stack.extend((c, False) for c in e.args if k(c) not in memo)
        else:
            memo[k(e)] = node(e, [memo[k(c)] for c in e.args])
    return memo[k(root)]


def _from_expression_tree(exprs: Sequence, constant: Callable, kind: Callable, key=None) -> Graph:
    """The graph of sympy-like expressions (``.args``, ``.is_Atom``, n-ary ``Add``/``Mul``):
    ``constant(atom)`` gives a number for a non-symbol atom, ``kind(e)`` one of ADD, MUL, POW, SIN, COS."""
    builder = GraphBuilder()

    def leaf(e) -> int:
        if e.is_Symbol:
            return builder.node(SYM, value=e.name)
        return builder.node(CONST, value=constant(e))

    def node(e, args) -> int:
        op = kind(e)
        if op == POW:
            expo = constant(e.args[1]) if e.args[1].is_Atom and not e.args[1].is_Symbol else None
            if expo is None:
                raise ValueError(f"cannot put the power {e} in an expression graph: the exponent is not a number")
            return builder.node(POW, [args[0]], expo)
        return builder.node(op, args if op in (ADD, MUL) else [args[0]])

    memo: dict = {}
    outs = [map_sympy_graph(e, memo, leaf, node, key) for e in exprs]
    return builder.graph(outs)


def _unsupported(e):
    raise ValueError(f"cannot put {type(e).__name__} ({e}) in an expression graph; "
                     "formed expressions may use + - * /, integer powers, sin and cos")


def _kind(sin, cos) -> Callable:
    """The node type of a sympy-like expression whose engine calls its sine and cosine ``sin``, ``cos``."""
    def kind(e):
        if e.is_Add:
            return ADD
        if e.is_Mul:
            return MUL
        if e.is_Pow:
            return POW
        if isinstance(e, sin):
            return SIN
        if isinstance(e, cos):
            return COS
        _unsupported(e)

    return kind


def from_sympy(exprs: Sequence) -> Graph:
    """The graph of sympy expressions (each distinct subexpression once)."""
    import sympy as sp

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
    return _from_expression_tree(exprs, constant, _kind(sp.sin, sp.cos), key=id)


def from_symengine(exprs: Sequence) -> Graph:
    """The graph of symengine expressions, node for node as :func:`from_sympy` makes it."""
    import symengine as se

    def constant(x):
        if isinstance(x, se.Integer):
            return int(x)
        if isinstance(x, se.Rational):
            p, q = x.get_num_den()
            return Fraction(int(p), int(q))
        if isinstance(x, se.RealDouble):
            return float(x)
        if x == se.pi:
            return math.pi
        if x == se.E:
            return math.e
        raise ValueError(f"cannot put the number {x!r} in an expression graph")

    return _from_expression_tree(exprs, constant, _kind(se.sin, se.cos))


def from_casadi(exprs: Sequence) -> Graph:
    """The graph of casadi ``SX`` scalars, from the instructions of their ``SXFunction``.

    CasADi's binary operations are written in the graph's terms, so they count
    as in the other backends: ``a − b`` is ``a + (−1)·b``, ``a / b`` is
    ``a · b⁻¹``, ``−a`` is ``(−1)·a``, ``2a`` (``twice``) is ``2·a``, ``a²`` is ``a**2``.
    """
    import casadi as ca

    builder = GraphBuilder()
    exprs = [ca.SX(e) for e in exprs]
    if not exprs:
        return builder.graph([])
    out = ca.densify(ca.vertcat(*exprs))          # a structural zero is an entry too
    inputs = ca.symvar(out)
    f = ca.Function("graph", [ca.vertcat(*inputs)] if inputs else [], [out])
    names = [str(v) for v in inputs]
    minus_one = lambda: builder.node(CONST, value=-1)  # noqa: E731
    work: dict[int, int] = {}
    outputs = [builder.node(CONST, value=0)] * out.numel()
    binary = {ca.OP_ADD: ADD, ca.OP_MUL: MUL}
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i = f.instruction_input(k)
        o = f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[o[0]] = builder.node(SYM, value=names[i[1]])
        elif op == ca.OP_OUTPUT:
            outputs[o[1]] = work[i[0]]
        elif op == ca.OP_CONST:
            c = f.instruction_constant(k)
            work[o[0]] = builder.node(CONST, value=int(c) if float(c).is_integer() else float(c))
        elif op in binary:
            work[o[0]] = builder.node(binary[op], [work[i[0]], work[i[1]]])
        elif op == ca.OP_SUB:
            work[o[0]] = builder.node(ADD, [work[i[0]], builder.node(MUL, [minus_one(), work[i[1]]])])
        elif op == ca.OP_NEG:
            work[o[0]] = builder.node(MUL, [minus_one(), work[i[0]]])
        elif op == ca.OP_TWICE:
            work[o[0]] = builder.node(MUL, [builder.node(CONST, value=2), work[i[0]]])
        elif op == ca.OP_DIV:
            work[o[0]] = builder.node(MUL, [work[i[0]], builder.node(POW, [work[i[1]]], -1)])
        elif op == ca.OP_INV:
            work[o[0]] = builder.node(POW, [work[i[0]]], -1)
        elif op == ca.OP_SQ:
            work[o[0]] = builder.node(POW, [work[i[0]]], 2)
        elif op == ca.OP_SIN:
            work[o[0]] = builder.node(SIN, [work[i[0]]])
        elif op == ca.OP_COS:
            work[o[0]] = builder.node(COS, [work[i[0]]])
        elif op in (ca.OP_CONSTPOW, ca.OP_POW) and builder.op[work[i[1]]] == CONST:
            work[o[0]] = builder.node(POW, [work[i[0]]], builder.value[work[i[1]]])
        else:
            raise ValueError(f"cannot put the casadi operation {op} in an expression graph; "
                             "formed expressions may use + - * /, integer powers, sin and cos")
    return builder.graph(outputs)


def to_sympy(graph: Graph) -> list:
    """The outputs of ``graph`` as sympy expressions (each node built once)."""
    import sympy as sp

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
        else:
            built[k] = sp.cos(built[a[0]])
    return [built[o] for o in graph.outputs]


def with_zeros(graph: Graph, names: Iterable[str]) -> Graph:
    """``graph`` with the symbols ``names`` set to zero and the structural zeros folded away
    (a sum drops zero terms, a product with a zero factor is zero, ``sin 0 = 0``, ``cos 0 = 1``):
    the same graph for every backend, without asking a backend to substitute."""
    names = set(names)
    builder = GraphBuilder()
    zero = builder.node(CONST, value=0)
    one = builder.node(CONST, value=1)
    new: list = [None] * graph.size
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        args = [new[c] for c in a]
        if op == SYM:
            new[k] = zero if v in names else builder.node(SYM, value=v)
        elif op == CONST:
            new[k] = builder.node(CONST, value=v)
        elif op == ADD:
            kept = [c for c in args if c != zero]
            new[k] = builder.node(ADD, kept) if kept else zero
        elif op == MUL:
            kept = [c for c in args if c != one]
            new[k] = zero if zero in args else (builder.node(MUL, kept) if kept else one)
        elif op == POW:
            new[k] = (zero if isinstance(v, (int, float)) and v > 0 else builder.node(POW, args, v)) \
                if args[0] == zero else builder.node(POW, args, v)
        elif op == SIN:
            new[k] = zero if args[0] == zero else builder.node(SIN, args)
        else:
            new[k] = one if args[0] == zero else builder.node(COS, args)
    return builder.graph([new[o] for o in graph.outputs])


# ---------------------------------------------------------------------------
# Counting operations, the same way for every backend
# ---------------------------------------------------------------------------


def _node_cost(graph: Graph, k: int) -> int:
    op, a = graph.op[k], graph.args[k]
    if op == ADD:
        return len(a) - 1
    if op == MUL:   # a factor −1 is a sign: −x is free, x − y one add
        signs = sum(1 for c in a if graph.op[c] == CONST and graph.value[c] == -1)
        return max(0, len(a) - 1 - signs)
    if op == POW:
        n = graph.value[k]
        if isinstance(n, int):
            m = abs(n)
            # repeated squaring; a reciprocal adds one division
            return max(0, m.bit_length() - 1 + bin(m).count("1") - 1) + (1 if n < 0 else 0)
        return 1
    if op in (SIN, COS):
        return 1
    return 0


def count_operations(graph: Graph) -> tuple[int, int]:
    """Operation count ``(before_cse, after_cse)`` of the graph's outputs.

    ``before_cse`` counts the expressions written out as trees (a shared
    subexpression counted every time it is used); ``after_cse`` counts each
    distinct subexpression once.  An ``n``-term sum costs ``n − 1`` adds, a
    ``k``-factor product ``k − 1`` multiplies (a factor −1 is a sign and free, so
    ``x − y`` is one add), ``x**n`` the multiplications of
    repeated squaring (plus one division if ``n < 0``), ``sin``/``cos`` one call.
    """
    tree = [0] * graph.size
    reachable = [False] * graph.size
    for o in graph.outputs:
        reachable[o] = True
    for k in range(graph.size - 1, -1, -1):
        if reachable[k]:
            for c in graph.args[k]:
                reachable[c] = True
    after = 0
    for k in range(graph.size):
        cost = _node_cost(graph, k)
        tree[k] = cost + sum(tree[c] for c in graph.args[k])
        if reachable[k]:
            after += cost
    before = sum(tree[o] for o in graph.outputs)
    return before, after


# ---------------------------------------------------------------------------
# Exact points on the unit circle
# ---------------------------------------------------------------------------


def rational_angle(t) -> tuple:
    """``(cos q, sin q)`` of ``q = 2 atan t`` as exact rationals:
    ``cos = (1 − t²)/(1 + t²)``, ``sin = 2t/(1 + t²)``."""
    t = _rational(t)
    d = 1 + t * t
    return (1 - t * t) / d, 2 * t / d


__all__ = ["ADD", "COS", "CONST", "Graph", "GraphBuilder", "MUL", "NotExact", "POW", "SIN", "SYM",
           "count_operations", "from_casadi", "from_symengine", "from_sympy", "rational_angle", "to_sympy", "with_zeros"]


def to_program(graph: Graph, output_names: Sequence[str], *, shared_only: bool = True) -> list[str]:
    """The graph as straight-line assignments (``x12 = x3*x7 + sin(q1)``), each
    subexpression used more than once named once; then ``name = ...`` per output."""
    uses = [0] * graph.size
    for k in range(graph.size):
        for c in graph.args[k]:
            uses[c] += 1
    for o in graph.outputs:
        uses[o] += 1
    text: list = [None] * graph.size
    lines = []
    for k in range(graph.size):
        op, a, v = graph.op[k], graph.args[k], graph.value[k]
        if op == SYM:
            text[k] = v
            continue
        if op == CONST:
            text[k] = str(v) if not (isinstance(v, (int, float)) and v < 0) else f"({v})"
            continue
        if op == ADD:
            body = " + ".join(text[c] for c in a)
        elif op == MUL:
            body = "*".join(f"({text[c]})" if graph.op[c] == ADD else text[c] for c in a)
        elif op == POW:
            base = text[a[0]] if graph.op[a[0]] in (SYM, CONST) else f"({text[a[0]]})"
            body = f"{base}**{v}" if not (isinstance(v, int) and v < 0) else f"{base}**({v})"
        else:
            body = f"{OP_NAMES[op]}({text[a[0]]})"
        if uses[k] > 1 or not shared_only:
            name = f"x{k}"
            lines.append(f"{name} = {body}")
            text[k] = name
        else:
            text[k] = body
    lines += [f"{n} = {text[o]}" for n, o in zip(output_names, graph.outputs)]
    return lines
