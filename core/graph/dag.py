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

This module is the core and imports no symbolic engine: the readers turn one engine's expressions into a
graph (:mod:`eombench.graph.sympy_reader`, :mod:`~eombench.graph.symengine_reader`,
:mod:`~eombench.graph.casadi_reader`), with :func:`graph_of_tree` for the engines whose expressions are trees of
``.args`` (sympy, symengine).

Evaluation (:meth:`Graph.evaluate`) works on numpy arrays of any number type:
``float64`` for the fast check against the numeric engines, ``object`` arrays of
exact rationals (``gmpy2.mpq``) for the exact check, and :class:`Dual` numbers
for directional derivatives.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np

try:  # exact rationals: gmpy2 is ~10x faster than fractions
    from gmpy2 import mpq as _rational
except ImportError:  # pragma: no cover
    _rational = Fraction

SYM, CONST, ADD, MUL, POW, SIN, COS, SIGN = range(8)
OP_NAMES = {SYM: "symbol", CONST: "constant", ADD: "add", MUL: "mul", POW: "pow", SIN: "sin", COS: "cos",
            SIGN: "sign"}
"""``SIGN`` is ``sgn x`` (−1, 0 or 1), the dry friction of a joint (``f_c sgn q̇``,
:func:`eombench.methods.kinematics.joint_friction`): exact at a rational, and of derivative zero wherever it has
one (dual numbers carry a zero tangent through it)."""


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

    def csr(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The graph as arrays, made once: the operation of each node, and its arguments as ``indices[indptr[k]:
        indptr[k + 1]]`` (compressed rows) — for the passes over the graph that NumPy does in bulk."""
        cached = getattr(self, "_csr", None)
        if cached is None:
            op = np.asarray(self.op, dtype=np.int8)
            arity = np.fromiter((len(a) for a in self.args), dtype=np.int64, count=self.size)
            indptr = np.zeros(self.size + 1, dtype=np.int64)
            np.cumsum(arity, out=indptr[1:])
            indices = np.fromiter(itertools.chain.from_iterable(self.args), dtype=np.int64, count=int(indptr[-1]))
            cached = (op, indptr, indices)
            object.__setattr__(self, "_csr", cached)
        return cached

    def levels(self) -> np.ndarray:
        """Each node's level: 0 for a symbol or constant, else one more than its arguments' highest (a node's
        arguments come before it: one pass in order, plain Python — a NumPy relaxation takes a pass per level)."""
        level = [0] * self.size
        for k, a in enumerate(self.args):
            if a:
                m = 0
                for c in a:
                    x = level[c]
                    if x > m:
                        m = x
                level[k] = m + 1
        return np.asarray(level, dtype=np.int64)

    def live(self) -> Graph:
        """The graph of the nodes the outputs reach, in the same order (a graph made by :func:`with_zeros` keeps the
        nodes it folded away)."""
        reached = [False] * self.size
        for o in self.outputs:
            reached[o] = True
        args = self.args
        for k in range(self.size - 1, -1, -1):
            if reached[k]:
                for c in args[k]:
                    reached[c] = True
        if all(reached):
            return self
        keep = np.flatnonzero(reached)
        new = np.full(self.size, -1, dtype=np.int64)
        new[keep] = np.arange(len(keep))
        op, indptr, indices = self.csr()
        renamed = new[indices].tolist()
        bounds = indptr.tolist()
        value = self.value
        return Graph([self.op[k] for k in keep], [tuple(renamed[bounds[k]:bounds[k + 1]]) for k in keep],
                     [value[k] for k in keep], new[self.outputs].tolist())

    def _evaluate_levels(self, values: dict) -> list | None:
        """Float64 values of the outputs, the nodes of one level and one operation at a time (a few NumPy calls a
        level instead of one a node), or ``None`` where that does not fit (no array among the values, values of more
        than one dimension, or more than :data:`LEVELS_BUDGET` values)."""
        points = _points(values)
        dims = {np.ndim(v) for v in values.values()}
        if dims - {0, 1} or 1 not in dims or self.size * points > LEVELS_BUDGET or not self.size:
            return None                                  # scalars alone: node by node, in Python floats
        if getattr(self, "_plan", None) is None:
            object.__setattr__(self, "_plan", _levels_plan(self))
        symbols, constants, plan = self._plan
        V = np.empty((self.size, points))
        for k, name in symbols:
            try:
                V[k] = values[name]
            except KeyError:
                raise KeyError(f"no value for symbol '{name}'") from None
        for k, c in constants:
            V[k] = c
        with np.errstate(all="ignore"):
            for kind, nodes, flat, starts, exponents in plan:
                if kind == ADD:
                    V[nodes] = np.add.reduceat(V[flat], starts, axis=0)
                elif kind == MUL:
                    V[nodes] = np.multiply.reduceat(V[flat], starts, axis=0)
                elif kind == POW:
                    V[nodes] = np.float_power(V[flat], exponents)
                elif kind == SIN:
                    V[nodes] = np.sin(V[flat])
                elif kind == COS:
                    V[nodes] = np.cos(V[flat])
                else:
                    V[nodes] = np.sign(V[flat])
        return [V[o] for o in self.outputs]

    def to_json(self) -> dict:
        """The graph as JSON-able lists (a rational constant as ``[numerator, denominator]``)."""
        return {"op": self.op, "args": [list(a) for a in self.args], "outputs": list(self.outputs),
                "value": [[v.numerator, v.denominator] if isinstance(v, Fraction) else v for v in self.value]}

    @classmethod
    def from_json(cls, data: dict) -> Graph:
        """:meth:`to_json`'s graph."""
        return cls(list(data["op"]), [tuple(a) for a in data["args"]],
                   [Fraction(*v) if isinstance(v, list) else v for v in data["value"]], list(data["outputs"]))

    def _dead_after(self) -> list[list[int]]:
        """``dead[k]``: the nodes whose last use is node ``k`` (outputs are never dead)."""
        last = list(range(self.size))
        for k, a in enumerate(self.args):
            for c in a:
                last[c] = k
        keep = set(self.outputs)
        dead: list[list[int]] = [[] for _ in range(self.size)]
        for c, k in enumerate(last):
            if c not in keep and k > c:
                dead[k].append(c)
        return dead

    # -- evaluation -----------------------------------------------------------
    def evaluate(self, values: dict[str, object], number: str | tuple = "float", *, cos_sin: dict | None = None,
                 tangents: dict[str, object] | None = None) -> list:
        """Values of the outputs at the given symbol values.

        Parameters
        ----------
        values
            symbol name -> scalar or numpy array (all arrays of one shape).
        number
            ``"float"`` (float64), ``"exact"`` (rationals; every constant must be
            rational and every trig argument a symbol listed in ``cos_sin``),
            ``"mp"`` (mpmath numbers at the current ``mpmath.mp.prec``), or an
            algebra's own ``(sin, cos)`` or ``(sin, cos, sign)`` (float constants; e.g. ``(casadi.sin, casadi.cos,
            casadi.sign)`` with ``SX`` values rebuilds the graph as a CasADi expression; the sign is needed for a
            graph with ``SIGN`` nodes).
        cos_sin
            exact mode: symbol name -> (cos, sin) arrays of rationals, e.g. from
            the rational parametrisation of the unit circle.
        tangents
            symbol name -> tangent arrays: evaluate with dual numbers and return
            ``(value, derivative along the tangent)`` pairs.
        """
        if number == "float" and tangents is None:
            fast = self._evaluate_levels(values)
            if fast is not None:
                return fast
        if number == "exact":
            lift: Callable = _exact_constant
        elif number == "mp":
            lift = lambda c: mpmath.mpf(c.numerator) / c.denominator if isinstance(c, Fraction) else mpmath.mpf(c)  # noqa: E731
        else:
            lift = float
        sin, cos = _trig(number)[:2]
        vals: list = [None] * self.size
        dots: list | None = [None] * self.size if tangents is not None else None
        few = number == "float" and _points(values) <= FREE_AFTER_POINTS
        dead = [()] * self.size if few else self._dead_after()
        for k, (op, a) in enumerate(zip(self.op, self.args)):
            for c in dead[k - 1] if k else ():   # values no later node needs (arrays over many states are big)
                vals[c] = None
                if dots is not None:
                    dots[c] = None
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
            elif op == SIGN:
                vals[k] = _sign(vals[a[0]], number)
                if dots is not None:
                    dots[k] = 0 * dots[a[0]]                  # sgn' = 0 wherever it has a derivative
            else:  # pragma: no cover
                raise ValueError(f"unknown node type {op}")
        if dots is None:
            return [vals[o] for o in self.outputs]
        return [(vals[o], dots[o]) for o in self.outputs]


FREE_AFTER_POINTS = 256
"""Above this many points, :meth:`Graph.evaluate` frees each value after its last use (a liveness pass over the
graph); for a few states it keeps them (the pass would cost more than the memory)."""
LEVELS_BUDGET = 20_000_000
"""The most float64 values (nodes × points) :meth:`Graph.evaluate` holds at once to evaluate level by level."""


def _points(values: dict) -> int:
    """How many points the values of an evaluation stand for (the length of their arrays, 1 for scalars)."""
    return max((np.size(v) for v in values.values()), default=1)


def _levels_plan(graph: Graph):
    """What evaluating ``graph`` level by level needs, worked out once: for each level, per operation, the nodes
    and their arguments as flat index arrays (:meth:`Graph.csr`)."""
    op, indptr, indices = graph.csr()
    level = graph.levels()
    order = np.lexsort((op, level))                     # by level, then by operation
    plan = []
    boundaries = np.flatnonzero(np.diff(level[order] * 8 + op[order])) + 1
    for group in np.split(order, boundaries):
        kind = int(op[group[0]])
        if kind in (SYM, CONST):
            continue
        arity = indptr[group + 1] - indptr[group]
        flat = indices[np.repeat(indptr[group], arity) + (np.arange(int(arity.sum())) -
                                                          np.repeat(np.cumsum(arity) - arity, arity))]
        starts = np.concatenate(([0], np.cumsum(arity)[:-1]))
        exponents = (np.array([float(graph.value[k]) for k in group])[:, None] if kind == POW else None)
        plan.append((kind, group, flat, starts, exponents))
    symbols = [(int(k), graph.value[k]) for k in np.flatnonzero(op == SYM)]
    constants = [(int(k), float(graph.value[k])) for k in np.flatnonzero(op == CONST)]
    return symbols, constants, plan


def _sign(x, number: str | tuple):
    """``sgn x`` of a float, rational or mpmath number, or of an array of them; of an algebra's own scalars (the
    ``(sin, cos, sign)`` of :meth:`Graph.evaluate`), by its ``sign``."""
    if isinstance(number, tuple):
        if len(number) < 3:
            raise ValueError("rebuilding a graph with sgn needs the algebra's (sin, cos, sign)")
        return number[2](x)
    if number == "float":
        return np.sign(x)
    if isinstance(x, np.ndarray):
        return np.array([(v > 0) - (v < 0) for v in x.ravel()], dtype=object).reshape(x.shape) \
            if number != "exact" else np.array([_rational((v > 0) - (v < 0)) for v in x.ravel()],
                                               dtype=object).reshape(x.shape)
    return _rational((x > 0) - (x < 0)) if number == "exact" else (x > 0) - (x < 0)


def _exact_constant(c):
    if isinstance(c, (int, Fraction)):
        return _rational(c.numerator, c.denominator) if isinstance(c, Fraction) else _rational(c)
    raise NotExact(f"the constant {c!r} is not an exact rational")


def _trig(number: str | tuple):
    if number == "float":
        return np.sin, np.cos
    if isinstance(number, tuple):
        return number
    if number == "mp":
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
        self._held = 0                                 # nodes of a graph taken whole (:meth:`of`), not indexed
        self._parents: dict[int, list[int]] | None = None

    @classmethod
    def of(cls, graph: Graph) -> GraphBuilder:
        """A builder that holds ``graph``'s nodes, at their places (``graph`` is hash-consed already: each node is
        taken as it is).  They are not indexed one by one: a node made later is looked for among the parents of
        its first argument (an equal node has the same arguments), or among the held leaves."""
        builder = cls()
        builder.op, builder.args, builder.value = list(graph.op), list(graph.args), list(graph.value)
        builder._held = graph.size
        return builder

    def _held_twin(self, op: int, args: tuple, value) -> int | None:
        """The held node equal to ``(op, args, value)``, if any."""
        if self._parents is None:
            self._parents = {}
            leaves = {}
            for k in range(self._held):
                a = self.args[k]
                if a:
                    self._parents.setdefault(a[0], []).append(k)
                else:
                    v = self.value[k]
                    leaves[(self.op[k], v if self.op[k] != CONST else (type(v).__name__, v))] = k
            self._leaves = leaves
        if not args:
            return self._leaves.get((op, value if op != CONST else (type(value).__name__, value)))
        for k in self._parents.get(args[0], ()):
            if self.op[k] == op and self.args[k] == args and self.value[k] == value:
                return k
        return None

    def node(self, op: int, args: Sequence[int] = (), value=None) -> int:
        if op == ADD or op == MUL:
            if len(args) == 2:                         # the common case, without a sort
                a, b = args
                args = (a, b) if a <= b else (b, a)
            else:
                args = tuple(sorted(args))
                if len(args) == 1:
                    return args[0]
        else:
            args = tuple(args)
        key = (op, args, value if op != CONST else (type(value).__name__, value))
        found = self._index.get(key)
        if found is None and self._held:
            found = self._held_twin(op, args, value)
        if found is not None:
            return found
        self.op.append(op)
        self.args.append(args)
        self.value.append(value)
        self._index[key] = len(self.op) - 1
        return len(self.op) - 1

    def graph(self, outputs: Iterable[int]) -> Graph:
        return Graph(self.op, self.args, self.value, list(outputs))


def map_shared(root, memo: dict, leaf, node, key=None):
    """Map every distinct subexpression of a sympy-like expression ``root`` (``.args``, ``.is_Atom``: sympy,
    symengine) once, children first:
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


def graph_of_tree(exprs: Sequence, constant: Callable, kind: Callable, key=None) -> Graph:
    """The graph of sympy-like expressions (``.args``, ``.is_Atom``, n-ary ``Add``/``Mul``):
    ``constant(atom)`` gives a number for a non-symbol atom, ``kind(e)`` one of ADD, MUL, POW, SIN, COS, SIGN."""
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
    outs = [map_shared(e, memo, leaf, node, key) for e in exprs]
    return builder.graph(outs)


def unsupported(e):
    raise ValueError(f"cannot put {type(e).__name__} ({e}) in an expression graph; "
                     "formed expressions may use + - * /, integer powers, sin, cos and sign")


def tree_kind(sin, cos, sign=None) -> Callable:
    """The node type of a sympy-like expression whose engine calls its sine, cosine and sign ``sin``, ``cos``,
    ``sign``."""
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
        if sign is not None and isinstance(e, sign):
            return SIGN
        unsupported(e)

    return kind


def same_graph(a: Graph, b: Graph) -> bool:
    """Whether two hash-consed graphs are the same: every node of ``a`` is a node of ``b``
    (same type, value and children), both have as many nodes and the same outputs."""
    if a.size != b.size or len(a.outputs) != len(b.outputs):
        return False
    index = {(op, tuple(sorted(args)) if op in (ADD, MUL) else args,
              (type(v).__name__, v) if op == CONST else v): k
             for k, (op, args, v) in enumerate(zip(b.op, b.args, b.value))}
    image = []
    for op, args, v in zip(a.op, a.args, a.value):
        mapped = tuple(image[c] for c in args)
        key = (op, tuple(sorted(mapped)) if op in (ADD, MUL) else mapped, (type(v).__name__, v) if op == CONST else v)
        if key not in index:
            return False
        image.append(index[key])
    return [image[o] for o in a.outputs] == list(b.outputs)


def with_zeros(graph: Graph, names: Iterable[str]) -> Graph:
    """``graph`` with the symbols ``names`` set to zero and the structural zeros folded away
    (a sum drops zero terms, a product with a zero factor is zero, ``sin 0 = sgn 0 = 0``, ``cos 0 = 1``):
    the same graph for every backend, without asking a backend to substitute.

    Only the nodes that reach one of the symbols are built again (the drives' ``− τ_γ`` of each residual, say);
    every other node keeps its place, and the result holds only what its outputs reach (:meth:`Graph.live`)."""
    names = set(names)
    touched = [False] * graph.size
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        touched[k] = (v in names) if op == SYM else any(touched[c] for c in a)
    if not any(touched):
        return graph.live()
    builder = GraphBuilder.of(graph)
    zero = builder.node(CONST, value=0)
    one = builder.node(CONST, value=1)
    new: list = list(range(graph.size))
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        if not touched[k]:
            continue
        args = [new[c] for c in a]
        if op == SYM:
            new[k] = zero
        elif op == ADD:
            kept = [c for c in args if c != zero]
            new[k] = builder.node(ADD, kept) if kept else zero
        elif op == MUL:
            kept = [c for c in args if c != one]
            new[k] = zero if zero in args else (builder.node(MUL, kept) if kept else one)
        elif op == POW:
            new[k] = (zero if isinstance(v, (int, float)) and v > 0 else builder.node(POW, args, v)) \
                if args[0] == zero else builder.node(POW, args, v)
        elif op == SIN or op == SIGN:
            new[k] = zero if args[0] == zero else builder.node(op, args)
        else:
            new[k] = one if args[0] == zero else builder.node(COS, args)
    return builder.graph([new[o] for o in graph.outputs]).live()


# ---------------------------------------------------------------------------
# Counting operations, the same way for every backend
# ---------------------------------------------------------------------------


OPERATION_KINDS = ("adds", "muls", "divs", "calls")


def _node_costs(graph: Graph, k: int) -> tuple[int, int, int, int]:
    """``(adds, muls, divs, calls)`` of node ``k`` (see :func:`count_operations`)."""
    op, a = graph.op[k], graph.args[k]
    if op == ADD:
        return len(a) - 1, 0, 0, 0
    if op == MUL:   # a factor −1 is a sign: −x is free, x − y one add
        signs = sum(1 for c in a if graph.op[c] == CONST and graph.value[c] == -1)
        return 0, max(0, len(a) - 1 - signs), 0, 0
    if op == POW:
        n = graph.value[k]
        if isinstance(n, int):
            m = abs(n)
            # repeated squaring; a reciprocal adds one division
            return 0, max(0, m.bit_length() - 1 + bin(m).count("1") - 1), (1 if n < 0 else 0), 0
        return 0, 0, 0, 1
    if op in (SIN, COS, SIGN):
        return 0, 0, 0, 1
    return 0, 0, 0, 0


@dataclass(frozen=True)
class OperationCounts:
    """The operation counts of some outputs of a graph (see :func:`count_operations`):
    ``before_cse`` as trees, ``after_cse`` each distinct subexpression once, and the latter
    by kind (:func:`count_operations_by_kind`; they add up to ``after_cse``)."""

    before_cse: int
    after_cse: int
    adds: int
    muls: int
    divs: int
    calls: int

    def by_kind(self) -> dict[str, int]:
        return {kind: getattr(self, kind) for kind in OPERATION_KINDS}


def _costs(graph: Graph) -> np.ndarray:
    """``(adds, muls, divs, calls)`` of every node (:func:`_node_costs`), as a ``(size, 4)`` array made in bulk."""
    op, indptr, indices = graph.csr()
    arity = np.diff(indptr)
    costs = np.zeros((graph.size, 4), dtype=np.int64)
    adds = op == ADD
    costs[adds, 0] = arity[adds] - 1
    muls = np.flatnonzero(op == MUL)
    if len(muls):                                       # a factor −1 is a sign: −x is free, x − y one add
        minus_one = np.fromiter((o == CONST and v == -1 for o, v in zip(graph.op, graph.value)), dtype=bool,
                                count=graph.size)
        running = np.concatenate(([0], np.cumsum(minus_one[indices], dtype=np.int64)))
        signs = running[indptr[muls + 1]] - running[indptr[muls]]          # the factors −1 of each product
        costs[muls, 1] = np.maximum(0, arity[muls] - 1 - signs)
    for k in np.flatnonzero(op == POW):
        costs[k] = _node_costs(graph, int(k))
    costs[(op == SIN) | (op == COS) | (op == SIGN), 3] = 1
    return costs


def count_operation_groups(graph: Graph, groups: dict[str, Sequence[int]]) -> dict[str, OperationCounts]:
    """:class:`OperationCounts` of each group of output nodes (e.g. the whole canonical form, and
    ``a``, ``Γ``, ``Q`` apart), in one pass over the graph for all groups: each node's cost is
    worked out once (in bulk, :func:`_costs`), and which groups reach a node is a bit mask pushed from parents to
    children."""
    size = graph.size
    args = graph.args
    costs = _costs(graph)
    cost_sum = costs.sum(axis=1).tolist()
    tree = [0] * size                                  # the node's cost written out as a tree (an exact integer)
    for k in range(size):
        t = cost_sum[k]
        for c in args[k]:
            t += tree[c]
        tree[k] = t
    names = list(groups)
    mask = [0] * size
    for bit, name in enumerate(names):
        for o in groups[name]:
            mask[o] |= 1 << bit
    for k in range(size - 1, -1, -1):
        m = mask[k]
        if m:
            for c in args[k]:
                mask[c] |= m
    masks = np.asarray(mask, dtype=object if len(names) > 62 else np.int64)
    out = {}
    for bit, name in enumerate(names):
        reached = (masks & (1 << bit)) != 0
        totals = [int(x) for x in costs[reached.astype(bool)].sum(axis=0)]
        out[name] = OperationCounts(sum(tree[o] for o in groups[name]), sum(totals), *totals)
    return out


def count_operations_by_kind(graph: Graph) -> dict[str, int]:
    """Operations after common-subexpression elimination, by kind: ``adds`` (additions and
    subtractions), ``muls`` (multiplications, with the squarings of integer powers), ``divs``
    (divisions: reciprocals of negative powers), ``calls`` (``sin``, ``cos``, ``sgn``, non-integer powers).
    They add up to the ``after_cse`` count of :func:`count_operations`."""
    return count_operation_groups(graph, {"all": graph.outputs})["all"].by_kind()


def count_operations(graph: Graph) -> tuple[int, int]:
    """Operation count ``(before_cse, after_cse)`` of the graph's outputs.

    ``before_cse`` counts the expressions written out as trees (a shared
    subexpression counted every time it is used); ``after_cse`` counts each
    distinct subexpression once.  An ``n``-term sum costs ``n − 1`` adds, a
    ``k``-factor product ``k − 1`` multiplies (a factor −1 is a sign and free, so
    ``x − y`` is one add), ``x**n`` the multiplications of
    repeated squaring (plus one division if ``n < 0``), ``sin``/``cos``/``sgn`` one call.
    """
    counts = count_operation_groups(graph, {"all": graph.outputs})["all"]
    return counts.before_cse, counts.after_cse


# ---------------------------------------------------------------------------
# Exact points on the unit circle
# ---------------------------------------------------------------------------


def rational_angle(t) -> tuple:
    """``(cos q, sin q)`` of ``q = 2 atan t`` as exact rationals:
    ``cos = (1 − t²)/(1 + t²)``, ``sin = 2t/(1 + t²)``."""
    t = _rational(t)
    d = 1 + t * t
    return (1 - t * t) / d, 2 * t / d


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


__all__ = ["ADD", "CONST", "COS", "MUL", "NotExact", "OPERATION_KINDS", "OP_NAMES", "POW", "SIGN", "SIN", "SYM",
           "Graph",
           "GraphBuilder", "OperationCounts", "count_operation_groups", "count_operations", "count_operations_by_kind",
           "graph_of_tree", "map_shared", "rational_angle", "same_graph", "to_program", "tree_kind", "unsupported",
           "with_zeros"]
