"""SymEngine expressions to graphs: :func:`from_symengine`, from SymEngine's own serialization (one pass over the
shared graph), or by a walk over ``.args`` where that reader cannot; and back, :func:`to_symengine`."""

from __future__ import annotations

import ctypes
import math
import os
import struct
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import symengine as se

from eombench.graph import compiled
from eombench.graph.dag import (
    ADD,
    CONST,
    COS,
    MUL,
    POW,
    SIGN,
    SIN,
    SYM,
    Graph,
    GraphBuilder,
    graph_of_tree,
    same_graph,
    tree_kind,
)


def _symengine_constant(x):
    """The number of a symengine atom, as the graph stores it (the old walk's ``constant``)."""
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


def to_symengine(graph: Graph) -> list:
    """The outputs of ``graph`` as SymEngine expressions, each node built once by one SymEngine constructor (an
    ``n``-ary sum or product in one call)."""
    built: list = [None] * graph.size
    Add, Mul, Pow, sin, cos, Symbol, Integer, Rational, Real = (se.Add, se.Mul, se.Pow, se.sin, se.cos, se.Symbol,
                                                                se.Integer, se.Rational, se.RealDouble)
    sign = se.sign
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        if op == ADD:
            built[k] = Add(*[built[c] for c in a])
        elif op == MUL:
            built[k] = Mul(*[built[c] for c in a])
        elif op == SYM:
            built[k] = Symbol(v)
        elif op == CONST:
            built[k] = Real(v) if isinstance(v, float) else Integer(v) if isinstance(v, int) else \
                Rational(v.numerator, v.denominator)
        elif op == POW:
            built[k] = Pow(built[a[0]], Real(v) if isinstance(v, float) else Integer(v) if isinstance(v, int)
                           else Rational(v.numerator, v.denominator))
        elif op == SIN:
            built[k] = sin(built[a[0]])
        elif op == SIGN:
            built[k] = sign(built[a[0]])
        else:
            built[k] = cos(built[a[0]])
    return [built[o] for o in graph.outputs]


def _symengine_walk(exprs: Sequence) -> Graph:
    """The graph of symengine expressions by walking ``.args`` with a memo keyed by the
    expressions: exact, but as slow as the tree on the shared graphs of a formation."""
    return graph_of_tree(exprs, _symengine_constant, tree_kind(se.sin, se.cos, se.sign))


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
            graph = _parse_compiled(data, fmt)
            if graph is not None:
                return graph
            builder = GraphBuilder()
            try:
                return builder.graph(_parse_symengine(data, fmt, builder))
            except _Unparsed:
                pass
    return _symengine_walk(exprs)


# -- the compiled reader -----------------------------------------------------------------------

_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "symengine_graph.cpp")
_COMPILED: list = []       # [library or None] once tried
_CODES = ("integer", "rational", "real", "symbol", "add", "mul", "pow", "sin", "cos", "constant", "container", "sign")


def build(*, quiet: bool = True) -> str | None:
    """Compile the reader (``symengine_graph.cpp``: no SymEngine header, only the bytes' format), once per
    machine; the library's path, or ``None`` without a compiler (the Python reader is then used)."""
    return compiled.library(_SOURCE, quiet=quiet)


def _compiled_library():
    if not _COMPILED:
        lib = None
        try:
            path = build()
            if path is not None:
                lib = ctypes.CDLL(path)
                lib.eombench_se_read.restype = ctypes.c_void_p
                lib.eombench_se_read.argtypes = [ctypes.c_char_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int,
                                                 ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int]
                lib.eombench_se_sizes.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
                lib.eombench_se_copy.argtypes = [ctypes.c_void_p] + [ctypes.c_void_p] * 8
                lib.eombench_se_free.argtypes = [ctypes.c_void_p]
        except (OSError, AttributeError):
            lib = None
        _COMPILED.append(lib)
    return _COMPILED[0]


def _parse_compiled(data: bytes, fmt: dict) -> Graph | None:
    """The graph of the serialized ``f(e1, e2, ...)`` by the compiled reader, node for node the one
    :func:`_parse_symengine` builds; ``None`` where it is not built or does not know the bytes (the Python reader
    then decides).  About 50 times faster: the Python reader costs ~20 µs an object, and a SymEngine formation
    makes millions of them for a few seconds of its own work."""
    lib = _compiled_library()
    if lib is None:
        return None
    codes = np.array([fmt["codes"][name] for name in _CODES], dtype=np.int64)
    names = list(fmt["constants"])
    values = np.array([fmt["constants"][name] for name in names], dtype=np.float64)
    handle = lib.eombench_se_read(data, len(data), codes.ctypes.data, int(fmt["symbol_flag"]),
                                  b"".join(name.encode() + b"\0" for name in names), values.ctypes.data, len(names))
    if not handle:
        return None
    try:
        sizes = np.zeros(4, dtype=np.int64)
        lib.eombench_se_sizes(handle, sizes.ctypes.data)
        n, m, t, o = (int(x) for x in sizes)
        op, offsets = np.empty(n, np.int8), np.empty(n + 1, np.int64)
        args, kind, text_end = np.empty(max(m, 1), np.int32), np.empty(n, np.int8), np.empty(n, np.int64)
        text, real, outputs = np.empty(max(t, 1), np.uint8), np.empty(n, np.float64), np.empty(max(o, 1), np.int32)
        lib.eombench_se_copy(handle, *(a.ctypes.data for a in (op, offsets, args, kind, text_end, text, real,
                                                                 outputs)))
    finally:
        lib.eombench_se_free(handle)
    flat, bounds = args[:m].tolist(), offsets.tolist()
    value: list = [None] * n
    texts, ends, reals, kinds = text[:t].tobytes(), text_end.tolist(), real.tolist(), kind.tolist()
    try:
        for k in np.flatnonzero(kind).tolist():
            raw = texts[ends[k - 1] if k else 0:ends[k]]
            kk = kinds[k]
            if kk == 1:
                value[k] = raw.decode()
            elif kk == 2:
                value[k] = int(raw)
            elif kk == 3:
                p, q = raw.split(b"/")
                value[k] = Fraction(int(p), int(q))
            else:
                value[k] = reals[k]
    except (ValueError, UnicodeDecodeError):
        return None
    return Graph(op.tolist(), [tuple(flat[a:b]) for a, b in zip(bounds, bounds[1:])], value, outputs[:o].tolist())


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
        x, y = se.symbols("x y")
        samples = {"integer": se.Integer(7), "rational": se.Rational(3, 4), "real": se.RealDouble(0.5),
                   "symbol": x, "add": x + y, "mul": x * y, "pow": x ** 3, "sin": se.sin(x),
                   "cos": se.cos(x), "constant": se.pi, "container": se.Function(_CONTAINER)(x), "sign": se.sign(x)}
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
                 1.0 * x + y, (x + y + 0.5) - 0.5, x ** se.pi, (x * y) ** se.Rational(1, 3) * z,
                 2 * se.sign(x) + 0.5 * se.sign(x * y) * x]
        builder = GraphBuilder()
        data = se.Function(_CONTAINER)(*tests).__reduce__()[1][0]
        if same_graph(builder.graph(_parse_symengine(data, candidate, builder)), _symengine_walk(tests)):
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
    exponent; sin, cos, sign — the argument; FunctionSymbol — the name, ``uint64 n`` and ``n``
    arguments.  A string is ``uint64`` length and bytes.

    Nodes are made exactly where the walk over ``.args`` makes them: ``Add(c, {t: k}).args``
    is ``[c if c ≠ 0] + [t if k is the integer 1 else Mul(k, factors of t)]`` (a product
    term ``k·(x·y)`` is the flat ``k·x·y``), ``Mul(c, {b: e}).args`` is
    ``[c if c is not the integer 1] + [b if e is the integer 1 else Pow(b, e)]``, and the
    walk visits a power's exponent, so every power makes the constant node of its exponent
    too.  The coefficients, exponents and Rationals' integers make nodes only there.
    """
    codes = fmt["codes"]
    if len(data) < 5 or data[0] not in (0, 1):
        raise _Unparsed("header")
    end = "<" if data[0] == 1 else ">"
    ref = struct.Struct(end + "QB")
    size = struct.Struct(end + "Q")
    real = struct.Struct(end + "d")
    c_int, c_rat, c_real, c_sym = codes["integer"], codes["rational"], codes["real"], codes["symbol"]
    c_add, c_mul, c_pow, c_sin, c_cos = codes["add"], codes["mul"], codes["pow"], codes["sin"], codes["cos"]
    c_const, c_container, c_sign = codes["constant"], codes["container"], codes["sign"]
    unary = {c_sin: SIN, c_cos: COS, c_sign: SIGN}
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
        if code in unary:
            return ("x", node(unary[code], [node_of(kids[0])]))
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
                elif code in unary:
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


if __name__ == "__main__":          # `make setup`: build the compiled reader once
    import sys

    if build(quiet=False) is None:
        print("eombench: the compiled symengine reader could not be built; symengine graphs are read in Python "
              "instead (slower)", file=sys.stderr)
