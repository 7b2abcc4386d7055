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
    def evaluate(self, values: dict[str, object], number: str = "float", *, cos_sin: dict | None = None,
                 tangents: dict[str, object] | None = None) -> list:
        """Values of the outputs at the given symbol values.

        Parameters
        ----------
        values
            symbol name -> scalar or numpy array (all arrays of one shape).
        number
            ``"float"`` (float64), ``"exact"`` (rationals; every constant must be
            rational and every trig argument a symbol listed in ``cos_sin``),
            ``"mp"`` (mpmath numbers at the current ``mpmath.mp.prec``), or
            ``"casadi"`` (the values are CasADi ``SX``: the graph rebuilt as a CasADi expression).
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

            lift = lambda c: mpmath.mpf(c.numerator) / c.denominator if isinstance(c, Fraction) else mpmath.mpf(c)  # noqa: E731
        else:
            lift = float
        sin, cos = _trig(number)
        vals: list = [None] * self.size
        dots: list | None = [None] * self.size if tangents is not None else None
        dead = self._dead_after()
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
    if number == "casadi":
        import casadi

        return casadi.sin, casadi.cos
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


def _symengine_constant(x):
    """The number of a symengine atom, as the graph stores it (the old walk's ``constant``)."""
    import symengine as se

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


def _symengine_walk(exprs: Sequence) -> Graph:
    """The graph of symengine expressions by walking ``.args`` with a memo keyed by the
    expressions: exact, but as slow as the tree on the shared graphs of a formation."""
    import symengine as se

    return _from_expression_tree(exprs, _symengine_constant, _kind(se.sin, se.cos))


def from_symengine(exprs: Sequence) -> Graph:
    """The graph of symengine expressions, node for node as :func:`from_sympy` makes it.

    SymEngine makes new Python objects for the arguments of an expression each
    time they are asked for, and compares two equal expressions by walking both
    trees, so a walk over ``.args`` keyed by the expressions costs as much as the
    tree (a minute for an 8-joint chain's canonical form).  SymEngine's own
    serialization (what ``pickle`` uses) writes each C++ object once and later uses
    as back-references, so it is as long as the shared graph: all outputs are
    serialized together (as the arguments of one function symbol, which keeps each
    as it is) and the bytes are read in one pass (:func:`_parse_symengine`), each
    object one node; hash-consing merges equal objects, as the walk's memo did.
    The nodes are those the walk over ``.args`` makes (see :func:`_parse_symengine`).

    Falls back to that walk (:func:`_symengine_walk`, exact but slow) for all the
    expressions when the bytes hold anything the reader does not know — another
    function (the walk then raises its error), a Dummy symbol, a number other than
    an integer, rational, double, ``pi`` or ``E``, a power with a non-numeric
    exponent — or when this SymEngine's format fails the reader's self-test
    (:func:`_symengine_format`).
    """
    import symengine as se

    exprs = [se.sympify(e) for e in exprs]
    if not exprs:
        return GraphBuilder().graph([])
    fmt = _symengine_format()
    if fmt is not None:
        try:
            data = se.Function(_CONTAINER)(*exprs).__reduce__()[1][0]
        except Exception:  # noqa: BLE001 - e.g. SymEngine cannot serialize a type: the walk decides
            data = None
        if data is not None:
            builder = GraphBuilder()
            try:
                return builder.graph(_parse_symengine(data, fmt, builder))
            except _Unparsed:
                pass
    return _symengine_walk(exprs)


_CONTAINER = "eombench_outputs"      # the function symbol whose arguments are the outputs


class _Unparsed(Exception):
    """The serialized bytes hold something the reader does not know."""


_SE_FORMAT: list = []                 # [format] once worked out (None: the reader is not used)


def _symengine_format():
    """The type codes of this SymEngine's serialization, read from objects of known type
    (so a release that renumbers them still works), after a self-test: the reader must
    give the old walk's graph for a set of small expressions.  ``None`` if anything fails."""
    if _SE_FORMAT:
        return _SE_FORMAT[0]
    fmt = None
    try:
        import symengine as se

        x, y = se.symbols("x y")
        samples = {"integer": se.Integer(7), "rational": se.Rational(3, 4), "real": se.RealDouble(0.5),
                   "symbol": x, "add": x + y, "mul": x * y, "pow": x ** 3, "sin": se.sin(x),
                   "cos": se.cos(x), "constant": se.pi, "container": se.Function(_CONTAINER)(x)}
        codes = {}
        for name, e in samples.items():
            data = e.__reduce__()[1][0]
            if data[0] not in (0, 1) or data[13] != 1:
                raise _Unparsed(name)
            codes[name] = data[14]
        if len(set(codes.values())) != len(codes):
            raise _Unparsed("type codes")
        body = x.__reduce__()[1][0][15:]
        little = x.__reduce__()[1][0][0] == 1
        one = (1).to_bytes(8, "little" if little else "big") + b"x"
        if body == one:
            symbol_flag = False
        elif body == b"\x00" + one:
            symbol_flag = True             # symengine.py writes "is a Python subclass" first
        else:
            raise _Unparsed("symbol")
        candidate = {"codes": codes, "symbol_flag": symbol_flag,
                     "constants": {_constant_name(se.pi, codes): math.pi, _constant_name(se.E, codes): math.e}}
        z = se.Symbol("z")
        tests = [x, se.Integer(-3), se.Rational(-5, 7), se.RealDouble(-0.25), se.pi, 2 * x, -x, x - y, x / 2,
                 x ** -1, x ** se.Rational(1, 2) * y, (x + y) ** 2, se.sin(x) ** 3 * se.cos(y),
                 1.5 * x + 0.25, 2 * x * y + z, 3 * x ** 2 + z, 2 * (x + y) + z, x ** 1.0 * y,
                 se.sqrt(2) * x, se.pi * x + se.E, x * y - 0.5 * se.sin(x * y) ** -2, 1.0 * x, 1.0 * x * y + z,
                 1.0 * x + y, (x + y + 0.5) - 0.5, x ** se.pi, (x * y) ** se.Rational(1, 3) * z]
        builder = GraphBuilder()
        data = se.Function(_CONTAINER)(*tests).__reduce__()[1][0]
        if _same_graph(builder.graph(_parse_symengine(data, candidate, builder)), _symengine_walk(tests)):
            fmt = candidate
    except Exception:  # noqa: BLE001 - any surprise: the reader is not used, the walk is
        fmt = None
    _SE_FORMAT.append(fmt)
    return fmt


def _constant_name(c, codes) -> str:
    """The name a SymEngine ``Constant`` is serialized with."""
    data = c.__reduce__()[1][0]
    if data[14] != codes["constant"]:
        raise _Unparsed("constant")
    n = int.from_bytes(data[15:23], "little" if data[0] == 1 else "big")
    return data[23:23 + n].decode()


def _same_graph(a: Graph, b: Graph) -> bool:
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


def _parse_symengine(data: bytes, fmt: dict, builder: GraphBuilder) -> list[int]:
    """Read SymEngine's serialization of ``f(e1, e2, ...)`` into ``builder``; the node ids of the ``ei``.

    The format (``symengine/serialize-cereal.h``, ``RCPBasicAwareOutputArchive``, in
    cereal's portable binary archive; ``wrapper_dumps`` in symengine.py's
    ``pywrapper.cpp``): one byte endianness (1: little), the SymEngine version (two
    ``uint16``), then the object.  Every object reference is its address (``uint64``)
    and a ``uint8`` "first seen"; only a first-seen object is followed by its type code
    (``uint8``) and its content: Symbol — (symengine.py: a bool "Python subclass",
    with a pickle string and a bool after the name if set) the name; Integer — its
    decimal string; Rational — two Integer references; RealDouble — a double; Constant
    — its name; Add — the coefficient, then ``uint64 n`` and ``n`` (term, coefficient)
    pairs; Mul — the coefficient, then ``n`` (base, exponent) pairs; Pow — base,
    exponent; sin, cos — the argument; FunctionSymbol — the name, ``uint64 n`` and ``n``
    arguments.  A string is ``uint64`` length and bytes.

    Nodes are made exactly where the walk over ``.args`` makes them: ``Add(c, {t: k}).args``
    is ``[c if c ≠ 0] + [t if k is the integer 1 else Mul(k, factors of t)]`` (a product
    term ``k·(x·y)`` is the flat ``k·x·y``), ``Mul(c, {b: e}).args`` is
    ``[c if c is not the integer 1] + [b if e is the integer 1 else Pow(b, e)]``, and the
    walk visits a power's exponent, so every power makes the constant node of its exponent
    too.  The coefficients, exponents and Rationals' integers make nodes only there.
    """
    import struct

    codes = fmt["codes"]
    if len(data) < 5 or data[0] not in (0, 1):
        raise _Unparsed("header")
    end = "<" if data[0] == 1 else ">"
    ref = struct.Struct(end + "QB")
    size = struct.Struct(end + "Q")
    real = struct.Struct(end + "d")
    c_int, c_rat, c_real, c_sym = codes["integer"], codes["rational"], codes["real"], codes["symbol"]
    c_add, c_mul, c_pow, c_sin, c_cos = codes["add"], codes["mul"], codes["pow"], codes["sin"], codes["cos"]
    c_const, c_container = codes["constant"], codes["container"]
    symbol_flag, constants = fmt["symbol_flag"], fmt["constants"]
    node = builder.node

    # descriptors: ("n", value, is the integer) a number; ("x", id) a node made when it was read
    # (symbols, sums, powers, sin, cos: the walk visits every one it reaches); ["m", coef, pairs, id]
    # a product, made when first used (a product that is only a term k·(x·y) of a sum is not visited)
    def node_of(d) -> int:
        kind = d[0]
        if kind == "x":
            return d[1]
        if kind == "n":
            return node(CONST, value=d[1])
        if kind == "m":
            if d[3] is None:
                args = [] if d[1][2] and d[1][1] == 1 else [node_of(d[1])]
                args += [factor(b, e) for b, e in d[2]]
                d[3] = node(MUL, args)
            return d[3]
        raise _Unparsed(kind)

    def power(b, e) -> int:
        if e[0] != "n":
            raise _Unparsed("exponent")
        node_of(e)                                   # the walk visits the exponent
        return node(POW, [node_of(b)], e[1])

    def factor(b, e) -> int:
        return node_of(b) if e[0] == "n" and e[2] and e[1] == 1 else power(b, e)

    def finish(code, kids):
        if code == c_add:
            c, args = kids[0], []
            if c[0] != "n":
                raise _Unparsed("coefficient")
            if c[1] != 0:                           # is_zero: 0 and 0.0
                args.append(node_of(c))
            for t, k in zip(kids[1::2], kids[2::2]):
                if k[0] != "n":
                    raise _Unparsed("coefficient")
                if k[2] and k[1] == 1:
                    args.append(node_of(t))
                else:
                    factors = [factor(b, e) for b, e in t[2]] if t[0] == "m" else [node_of(t)]
                    args.append(node(MUL, [node_of(k)] + factors))
            return ("x", node(ADD, args))
        if code == c_mul:
            if kids[0][0] != "n":
                raise _Unparsed("coefficient")
            return ["m", kids[0], list(zip(kids[1::2], kids[2::2])), None]
        if code == c_pow:
            return ("x", power(kids[0], kids[1]))
        if code == c_sin or code == c_cos:
            return ("x", node(SIN if code == c_sin else COS, [node_of(kids[0])]))
        if code == c_rat:
            p, q = kids
            if p[0] != "n" or q[0] != "n" or not (p[2] and q[2]):
                raise _Unparsed("rational")
            return ("n", Fraction(p[1], q[1]), False)
        return ("f", kids)                            # the container

    def string(pos):
        n = size.unpack_from(data, pos)[0]
        pos += 8
        if pos + n > len(data):
            raise _Unparsed("string")
        return data[pos:pos + n], pos + n

    seen: dict = {}
    stack: list = []            # frames [code, address, kids, how many kids, pairs still to size]
    pos = 5
    try:
        while True:
            addr, first = ref.unpack_from(data, pos)
            pos += 9
            if not first:
                d = seen[addr]
            else:
                code = data[pos]
                pos += 1
                frame = None
                if code == c_sym:
                    if symbol_flag:
                        python_subclass = data[pos]
                        pos += 1
                    name, pos = string(pos)
                    if symbol_flag and python_subclass:
                        _, pos = string(pos)
                        pos += 1
                    d = ("x", node(SYM, value=name.decode()))
                elif code == c_int:
                    text, pos = string(pos)
                    d = ("n", int(text), True)
                elif code == c_real:
                    d = ("n", real.unpack_from(data, pos)[0], False)
                    pos += 8
                elif code == c_const:
                    name, pos = string(pos)
                    value = constants.get(name.decode())
                    if value is None:
                        raise _Unparsed("constant")
                    d = ("n", value, False)
                elif code in (c_add, c_mul):
                    frame = [code, addr, [], 1, True]
                elif code in (c_pow, c_rat):
                    frame = [code, addr, [], 2, False]
                elif code in (c_sin, c_cos):
                    frame = [code, addr, [], 1, False]
                elif code == c_container and not stack and pos == 15:
                    _, pos = string(pos)
                    n = size.unpack_from(data, pos)[0]
                    pos += 8
                    frame = [code, addr, [], n, False]
                else:
                    raise _Unparsed(f"type {code}")
                if frame is not None:
                    stack.append(frame)
                    if frame[3]:
                        continue
                    stack.pop()
                    d = finish(code, [])
                seen[addr] = d
            while True:                                 # hand d to its parent; finish the complete ones
                if not stack:
                    if d[0] != "f" or pos != len(data):
                        raise _Unparsed("end")
                    return [node_of(e) for e in d[1]]
                top = stack[-1]
                top[2].append(d)
                if top[4]:                              # a sum's or product's coefficient: then its pairs
                    top[4] = False
                    top[3] += 2 * size.unpack_from(data, pos)[0]
                    pos += 8
                if len(top[2]) < top[3]:
                    break
                stack.pop()
                d = finish(top[0], top[2])
                seen[top[1]] = d
    except (struct.error, KeyError, IndexError, ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise _Unparsed(str(exc)) from None


def from_casadi(exprs: Sequence) -> Graph:
    """The graph of casadi ``SX`` scalars, from the instructions of their ``SXFunction``.

    CasADi's binary operations are written in the graph's terms, so they count
    as in the other backends: ``a − b`` is ``a + (−1)·b``, ``a / b`` is
    ``a · b⁻¹``, ``−a`` is ``(−1)·a``, ``2a`` (``twice``) is ``2·a``, ``a²`` is ``a**2``.

    The instructions are read in bulk (:mod:`eombench.methods.casadi_reader`); when that
    reader cannot, one by one (:func:`_casadi_walk`), which gives the same graph.
    """
    import casadi as ca

    exprs = [ca.SX(e) for e in exprs]
    if not exprs:
        return GraphBuilder().graph([])
    f, names, n_outputs = _casadi_function(ca, exprs)
    from .casadi_reader import graph_of_function

    graph = graph_of_function(ca, f, names, n_outputs)
    return graph if graph is not None else _casadi_walk(ca, f, names, n_outputs)


def _casadi_function(ca, exprs):
    """The SX function of the expressions (one dense vector of their symbols in, one dense
    vector out; each instruction writes its own work entry), its input names, its output size."""
    out = ca.densify(ca.vertcat(*exprs))          # a structural zero is an entry too
    inputs = ca.symvar(out)
    f = ca.Function("graph", [ca.vertcat(*inputs)] if inputs else [], [out], {"live_variables": False})
    return f, [str(v) for v in inputs], out.numel()


def _casadi_walk(ca, f, names: list[str], n_outputs: int) -> Graph:
    """:func:`from_casadi` one instruction at a time, through casadi's accessors."""
    builder = GraphBuilder()
    node = builder.node
    minus_one, two = node(CONST, value=-1), node(CONST, value=2)
    work: dict[int, int] = {}
    outputs = [node(CONST, value=0)] * n_outputs
    # the instructions are read through casadi's own functions, without the Python wrappers' overhead
    # (this loop runs once per instruction: millions for a large canonical form)
    instruction_id, instruction_input, instruction_output = _casadi_instruction_readers(ca)
    binary = {ca.OP_ADD: ADD, ca.OP_MUL: MUL}
    unary = {ca.OP_SIN: SIN, ca.OP_COS: COS}
    OP_INPUT, OP_OUTPUT, OP_CONST, OP_SUB, OP_NEG, OP_TWICE, OP_DIV, OP_INV, OP_SQ, OP_CONSTPOW, OP_POW = (
        ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_SUB, ca.OP_NEG, ca.OP_TWICE, ca.OP_DIV, ca.OP_INV, ca.OP_SQ,
        ca.OP_CONSTPOW, ca.OP_POW)
    for k in range(f.n_instructions()):
        op = instruction_id(f, k)
        i = instruction_input(f, k)
        o = instruction_output(f, k)
        kind = binary.get(op)
        if kind is not None:
            work[o[0]] = node(kind, (work[i[0]], work[i[1]]))
        elif op == OP_SUB:
            work[o[0]] = node(ADD, (work[i[0]], node(MUL, (minus_one, work[i[1]]))))
        elif op in unary:
            work[o[0]] = node(unary[op], (work[i[0]],))
        elif op == OP_INPUT:
            work[o[0]] = node(SYM, value=names[i[1]])
        elif op == OP_OUTPUT:
            outputs[o[1]] = work[i[0]]
        elif op == OP_CONST:
            c = f.instruction_constant(k)
            work[o[0]] = node(CONST, value=int(c) if float(c).is_integer() else float(c))
        elif op == OP_NEG:
            work[o[0]] = node(MUL, (minus_one, work[i[0]]))
        elif op == OP_TWICE:
            work[o[0]] = node(MUL, (two, work[i[0]]))
        elif op == OP_DIV:
            work[o[0]] = node(MUL, (work[i[0]], node(POW, (work[i[1]],), -1)))
        elif op == OP_INV:
            work[o[0]] = node(POW, (work[i[0]],), -1)
        elif op == OP_SQ:
            work[o[0]] = node(POW, (work[i[0]],), 2)
        elif op in (OP_CONSTPOW, OP_POW) and builder.op[work[i[1]]] == CONST:
            work[o[0]] = node(POW, (work[i[0]],), builder.value[work[i[1]]])
        else:
            raise ValueError(f"cannot put the casadi operation {op} in an expression graph; "
                             "formed expressions may use + - * /, integer powers, sin and cos")
    return builder.graph(outputs)


def _casadi_instruction_readers(ca):
    """``(id, input, output)`` of an SX function's instruction ``k``, as ``reader(f, k)``: casadi's
    compiled functions where this casadi has them, else its methods."""
    native = getattr(ca, "_casadi", None)
    names = ("Function_instruction_id", "Function_instruction_input", "Function_instruction_output")
    if native is not None and all(hasattr(native, n) for n in names):
        return tuple(getattr(native, n) for n in names)
    return (ca.Function.instruction_id, ca.Function.instruction_input, ca.Function.instruction_output)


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
    if op in (SIN, COS):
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


def count_operation_groups(graph: Graph, groups: dict[str, Sequence[int]]) -> dict[str, OperationCounts]:
    """:class:`OperationCounts` of each group of output nodes (e.g. the whole canonical form, and
    ``a``, ``Γ``, ``Q`` apart), in one pass over the graph for all groups: each node's cost is
    worked out once, and which groups reach a node is a bit mask pushed from parents to children."""
    size = graph.size
    ops, args = graph.op, graph.args
    costs = [_node_costs(graph, k) for k in range(size)]
    tree = [0] * size                                  # the node's cost written out as a tree
    for k in range(size):
        a = args[k]
        t = sum(costs[k])
        for c in a:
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
    totals = {name: [0, 0, 0, 0] for name in names}
    single = [(1 << bit, totals[name]) for bit, name in enumerate(names)]
    for k in range(size):
        m = mask[k]
        if m and ops[k] not in (SYM, CONST):
            cost = costs[k]
            for bit, total in single:
                if m & bit:
                    total[0] += cost[0]
                    total[1] += cost[1]
                    total[2] += cost[2]
                    total[3] += cost[3]
    return {name: OperationCounts(sum(tree[o] for o in groups[name]), sum(totals[name]), *totals[name])
            for name in names}


def count_operations_by_kind(graph: Graph) -> dict[str, int]:
    """Operations after common-subexpression elimination, by kind: ``adds`` (additions and
    subtractions), ``muls`` (multiplications, with the squarings of integer powers), ``divs``
    (divisions: reciprocals of negative powers), ``calls`` (``sin``, ``cos``, non-integer powers).
    They add up to the ``after_cse`` count of :func:`count_operations`."""
    return count_operation_groups(graph, {"all": graph.outputs})["all"].by_kind()


def count_operations(graph: Graph) -> tuple[int, int]:
    """Operation count ``(before_cse, after_cse)`` of the graph's outputs.

    ``before_cse`` counts the expressions written out as trees (a shared
    subexpression counted every time it is used); ``after_cse`` counts each
    distinct subexpression once.  An ``n``-term sum costs ``n − 1`` adds, a
    ``k``-factor product ``k − 1`` multiplies (a factor −1 is a sign and free, so
    ``x − y`` is one add), ``x**n`` the multiplications of
    repeated squaring (plus one division if ``n < 0``), ``sin``/``cos`` one call.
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


__all__ = ["ADD", "COS", "CONST", "Graph", "GraphBuilder", "MUL", "NotExact", "POW", "SIN", "SYM",
           "OPERATION_KINDS", "OperationCounts", "count_operation_groups", "count_operations", "count_operations_by_kind", "from_casadi", "from_symengine", "from_sympy", "rational_angle", "to_sympy", "with_zeros"]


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
