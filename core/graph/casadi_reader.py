"""CasADi ``SXFunction`` → expression graph, in bulk.

:func:`from_casadi` reads a function's instructions one by one
through casadi's accessors and hash-conses them in Python: about 5 µs an
instruction, and the canonical form of a 24-joint chain formed by Lagrange's
equations has tens of millions of them.  This module gives the same graph, node for
node, from arrays:

1. the instructions ``(op, i0, i1, i2)`` are read in one piece: by a small C++
   function (``casadi_rows.cpp``, compiled once per machine against the casadi wheel's
   headers and library, :func:`build`; ``make setup`` builds it) that calls casadi's
   public accessors for every instruction; where it cannot be built, from the
   function's own serialization (``SXFunction::serialize_body`` in casadi's
   ``sx_function.cpp`` writes each ``ScalarAtomic`` as four ``int32`` — a constant's
   ``double`` lies over ``i1, i2`` — and ``SerializingStream::pack(char)`` writes a
   byte as two letters ``'a' + low nibble``, ``'a' + high nibble``; the block is found
   by the encodings of the first and last instruction).  Either way the rows are
   checked against casadi's accessors at the first, the last and a sample of
   instructions;
2. each instruction becomes the nodes :func:`from_casadi` makes
   of it (``a − b`` is ``a + (−1)·b``, ``a / b`` is ``a · b⁻¹`` …);
3. hash-consing runs layer by layer (a node's layer is its longest path to a leaf,
   Kahn's order): structurally equal nodes are in one layer, so each layer is one
   ``numpy.unique`` over (type, children, value) rows; the nodes are numbered by their
   first occurrence, as :class:`~eombench.graph.dag.GraphBuilder` numbers them.

:func:`graph_of_function` returns ``None`` whenever anything does not fit (another
serialization format, an instruction outside the graph's operations, a NaN): the
caller then takes the instruction-by-instruction path, which decides.
"""

from __future__ import annotations

import ctypes
import os
import struct
from collections.abc import Sequence

import casadi
import casadi as ca
import numpy as np

from eombench.graph import compiled
from eombench.graph.dag import ADD, CONST, COS, MUL, POW, SIGN, SIN, SYM, Graph, GraphBuilder

SAMPLE = 256          # instructions checked against casadi's accessors besides the first and last


def _fields(ca, f, k: int) -> tuple:
    """``(op, i0, i1, i2)`` of instruction ``k`` as casadi's accessors give them (``None`` where
    they give nothing: a unary operation's ``i2``); a constant's ``i1, i2`` are its ``double``."""
    op = f.instruction_id(k)
    inputs, outputs = f.instruction_input(k), f.instruction_output(k)
    if op == ca.OP_CONST:
        return (op, outputs[0], f.instruction_constant(k))
    if op == ca.OP_OUTPUT:
        return (op, outputs[0], inputs[0], outputs[1])
    if len(inputs) == 2:
        return (op, outputs[0], inputs[0], inputs[1])
    if len(inputs) == 1:
        return (op, outputs[0], inputs[0], None)
    return (op, outputs[0], None, None)


def _rows_match(ca, f, rows, constants) -> bool:
    """Whether rows read in bulk say what casadi's accessors say, at the first and last
    instruction and a seeded sample of others."""
    n = rows.shape[0]
    for k in {0, n - 1, *np.random.default_rng(0).integers(0, n, min(SAMPLE, n)).tolist()}:
        fields = _fields(ca, f, int(k))
        if fields[0] == ca.OP_CONST:
            if rows[k, 0] != fields[0] or rows[k, 1] != fields[1] or not (
                    constants[k] == fields[2] or (np.isnan(constants[k]) and np.isnan(fields[2]))):
                return False
        elif any(want is not None and rows[k, j] != want for j, want in enumerate(fields)):
            return False
    return True


# -- the compiled reader -----------------------------------------------------------------------

_SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "casadi_rows.cpp")
_COMPILED: list = []       # [function or None] once tried


def build(ca=None, *, quiet: bool = True) -> str | None:
    """Compile the reader (``casadi_rows.cpp``) against this casadi's headers and library, once
    per machine; the library's path, or ``None`` if there is no compiler or the build fails
    (the serialization and the accessors are then read instead)."""

    ca = casadi if ca is None else ca
    home = os.path.dirname(os.path.abspath(ca.__file__))
    libraries = sorted(n for n in os.listdir(home) if n.startswith("libcasadi.so"))
    if not libraries or not os.path.isdir(os.path.join(home, "include")):
        return None
    return compiled.library(_SOURCE, identity=(home + ca.__version__).encode(), quiet=quiet,
                            flags=["-I", os.path.join(home, "include"), "-L", home, f"-l:{libraries[0]}",
                                   f"-Wl,-rpath,{home}"])


def _compiled_reader(ca):
    """The compiled reader's entry point, built if need be, or ``None``."""
    if _COMPILED:
        return _COMPILED[0]
    function = None
    try:
        path = build(ca)
        if path is not None:
            function = ctypes.CDLL(path).eombench_casadi_rows
            function.restype = ctypes.c_int
            function.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p]
    except (OSError, AttributeError):
        function = None
    _COMPILED.append(function)
    return function


def _rows_compiled(ca, f):
    function = _compiled_reader(ca)
    if function is None:
        return None
    n = f.n_instructions()
    rows = np.zeros((n, 4), dtype=np.int64)
    constants = np.zeros(n, dtype=np.float64)
    try:
        address = int(f.this)                     # SWIG: the address of the casadi::Function
    except (AttributeError, TypeError, ValueError):
        return None
    if function(address, n, rows.ctypes.data, constants.ctypes.data) != 0:
        return None
    return rows, constants


# -- the serialization --------------------------------------------------------------------------

def _letters(data: bytes) -> str:
    return "".join(chr(97 + (b & 15)) + chr(97 + (b >> 4)) for b in data)


def _known_bytes(fields) -> bytes:
    """The leading bytes of a ``ScalarAtomic`` that its accessor fields determine."""
    if len(fields) == 3 and isinstance(fields[2], float):
        return struct.pack("=iid", *fields)
    known = [v for v in fields if v is not None]
    return struct.pack("=" + "i" * len(known), *known)


def _rows_serialized(ca, f):
    """The rows from the function's serialization (see the module docstring), or ``None``."""
    n = f.n_instructions()
    try:
        text = f.serialize()
    except Exception:  # noqa: BLE001 - cannot serialize: the accessors decide
        return None
    first = _letters(_known_bytes(_fields(ca, f, 0)))
    last = _letters(_known_bytes(_fields(ca, f, n - 1)))
    width = 32
    pos, found = -1, None
    for _ in range(1000):                              # the first instruction's letters may occur earlier
        pos = text.find(first, pos + 1)
        if pos < 0:
            break
        if text.startswith(last, pos + width * (n - 1)) and pos + width * n <= len(text):
            found = pos
            break
    if found is None:
        return None
    letters = np.frombuffer(text[found:found + width * n].encode("ascii"), dtype=np.uint8) - np.uint8(97)
    del text
    if letters.max(initial=0) > 15:
        return None
    data = (letters[0::2] | (letters[1::2] << np.uint8(4))).reshape(n, 16)
    del letters
    rows = data.view(np.int32).reshape(n, 4).astype(np.int64)
    constants = data[:, 8:16].copy().view(np.float64).reshape(n)
    return rows, constants


def instruction_rows(ca, f):
    """``(int64 rows (n, 4) of op, i0, i1, i2; float64 constants (n,))`` of the SX function
    ``f``'s algorithm, read in bulk — by the compiled reader, else from the serialization —
    and checked against casadi's accessors at a sample; ``None`` if neither way reads it."""
    n = f.n_instructions()
    if n == 0:
        return None
    for read in (_rows_compiled, _rows_serialized):
        rows = read(ca, f)
        if rows is not None and _rows_match(ca, f, *rows):
            return rows
    return None


class _Values:
    """The node values of the graph (symbol names, constants, exponents), each once, by id."""

    def __init__(self):
        self.values: list = []
        self._ids: dict = {}

    def id(self, key, value) -> int:
        found = self._ids.get(key)
        if found is None:
            found = self._ids[key] = len(self.values)
            self.values.append(value)
        return found


def _number(d: float):
    """A casadi constant as :func:`from_casadi` stores it."""
    return int(d) if float(d).is_integer() else float(d)


def graph_of_function(ca, f, names: list[str], n_outputs: int) -> Graph | None:
    """The graph :func:`from_casadi` makes of the SX function ``f`` (one
    dense vector input whose entries are the symbols ``names``, one dense output of
    ``n_outputs`` entries; built with ``live_variables=False``, so that each instruction
    writes its own work entry), or ``None`` (see the module docstring)."""
    read = instruction_rows(ca, f)
    if read is None:
        return None
    rows, constants = read
    op, i0, i1, i2 = (np.ascontiguousarray(rows[:, j]) for j in range(4))

    supported = {ca.OP_ADD, ca.OP_MUL, ca.OP_SUB, ca.OP_SIN, ca.OP_COS, ca.OP_SIGN, ca.OP_INPUT, ca.OP_OUTPUT,
                 ca.OP_CONST, ca.OP_NEG, ca.OP_TWICE, ca.OP_DIV, ca.OP_INV, ca.OP_SQ, ca.OP_CONSTPOW, ca.OP_POW}
    if not np.isin(op, list(supported)).all():
        return None
    is_output = op == ca.OP_OUTPUT
    writes = np.flatnonzero(~is_output)
    slots = i0[writes]
    if slots.size and (slots.min() < 0 or np.bincount(slots).max() > 1):
        return None                                    # work entries reused: not what was asked for
    producer = np.full(int(slots.max()) + 1 if slots.size else 0, -1, dtype=np.int64)
    producer[slots] = writes
    is_const = op == ca.OP_CONST
    if np.isnan(constants[is_const]).any():
        return None

    # 2. the nodes of each instruction, in the order from_casadi makes them; nodes 0, 1, 2 are its
    # constants −1, 2 and the 0 of outputs without an instruction
    two_nodes = (op == ca.OP_SUB) | (op == ca.OP_DIV)
    count = np.where(is_output, 0, np.where(two_nodes, 2, 1))
    start = 3 + np.concatenate([[0], np.cumsum(count)[:-1]])
    result = start + count - 1                         # the node holding the instruction's value
    m = 3 + int(count.sum())
    values = _Values()
    kind = np.empty(m, dtype=np.int64)
    left = np.full(m, -1, dtype=np.int64)
    right = np.full(m, -1, dtype=np.int64)
    value = np.full(m, -1, dtype=np.int64)
    for node, number in enumerate((-1, 2, 0)):
        kind[node], value[node] = CONST, values.id(("c", "int", number), number)
    minus_one, two = 0, 1

    def of_slot(slot):
        """The node of the instruction that wrote the work entries ``slot``."""
        if slot.size and (slot.min() < 0 or slot.max() >= producer.size):
            raise IndexError("work entry")
        p = producer[slot]
        if (p < 0).any():
            raise IndexError("work entry")
        return result[p]

    def put(mask, op_kind, a=None, b=None, offset=0, val=None):
        at = start[mask] + offset
        kind[at] = op_kind
        if a is not None:
            left[at] = a
        if b is not None:
            right[at] = b
        if val is not None:
            value[at] = val

    try:
        for code, op_kind in ((ca.OP_ADD, ADD), (ca.OP_MUL, MUL)):
            k = op == code
            put(k, op_kind, of_slot(i1[k]), of_slot(i2[k]))
        k = op == ca.OP_SUB                            # a − b: (−1)·b, then a + that
        put(k, MUL, minus_one, of_slot(i2[k]))
        put(k, ADD, of_slot(i1[k]), start[k], offset=1)
        for code, op_kind in ((ca.OP_SIN, SIN), (ca.OP_COS, COS), (ca.OP_SIGN, SIGN)):
            k = op == code
            put(k, op_kind, of_slot(i1[k]))
        k = op == ca.OP_INPUT
        if k.any() and (i2[k].min() < 0 or i2[k].max() >= len(names)):
            return None
        symbol_ids = np.array([values.id(("s", s), s) for s in names] or [0], dtype=np.int64)
        put(k, SYM, val=symbol_ids[i2[k]])
        unique, inverse = np.unique(constants[is_const], return_inverse=True)
        numbers = [_number(d) for d in unique.tolist()]
        const_ids = np.array([values.id(("c", type(v).__name__, v), v) for v in numbers] or [0], dtype=np.int64)
        put(is_const, CONST, val=const_ids[inverse])
        exponent_ids = np.array([values.id(("p", v), v) for v in numbers] or [0], dtype=np.int64)
        k = op == ca.OP_NEG
        put(k, MUL, minus_one, of_slot(i1[k]))
        k = op == ca.OP_TWICE
        put(k, MUL, two, of_slot(i1[k]))
        k = op == ca.OP_DIV                            # a / b: b⁻¹, then a · that
        put(k, POW, of_slot(i2[k]), val=values.id(("p", -1), -1))
        put(k, MUL, of_slot(i1[k]), start[k], offset=1)
        k = op == ca.OP_INV
        put(k, POW, of_slot(i1[k]), val=values.id(("p", -1), -1))
        k = op == ca.OP_SQ
        put(k, POW, of_slot(i1[k]), val=values.id(("p", 2), 2))
        k = (op == ca.OP_CONSTPOW) | (op == ca.OP_POW)
        if k.any():
            base = of_slot(i1[k])
            exponent = producer[i2[k]] if i2[k].max() < producer.size else np.array([-1])
            if (i2[k].min() < 0) or (exponent < 0).any() or not is_const[exponent].all():
                return None                            # a power with a non-constant exponent
            # the exponent's constant, as its CONST node's value (from_casadi's builder.value)
            where = np.searchsorted(unique, constants[exponent])
            put(k, POW, base, val=exponent_ids[where])
        out_slots = i1[is_output]
        out_index = i2[is_output]
        if out_index.size and (out_index.min() < 0 or out_index.max() >= n_outputs):
            return None
        outputs = np.full(n_outputs, 2, dtype=np.int64)
        outputs[out_index] = of_slot(out_slots)
    except IndexError:
        return None

    # 3. hash-consing, layer by layer
    cls = _hash_cons(kind, left, right, value)
    classes = int(cls.max()) + 1
    first = np.full(classes, m, dtype=np.int64)
    np.minimum.at(first, cls, np.arange(m, dtype=np.int64))
    order = np.argsort(first, kind="stable")           # classes by first occurrence: the builder's numbering
    final = np.empty(classes, dtype=np.int64)
    final[order] = np.arange(classes, dtype=np.int64)
    rep = first[order]
    a = np.where(left[rep] >= 0, final[cls[np.maximum(left[rep], 0)]], -1)
    b = np.where(right[rep] >= 0, final[cls[np.maximum(right[rep], 0)]], -1)
    lo, hi = np.where(b >= 0, np.minimum(a, b), a), np.where(b >= 0, np.maximum(a, b), -1)
    args = [() if x < 0 else ((x,) if y < 0 else (x, y)) for x, y in zip(lo.tolist(), hi.tolist())]
    table = values.values
    node_values = [None if v < 0 else table[v] for v in value[rep].tolist()]
    return Graph(kind[rep].tolist(), args, node_values, final[cls[outputs]].tolist())


def _row_classes(kind, a, b, value, bound: int, values: int):
    """Which of the rows ``(kind, a, b, value)`` are equal: ``inverse[i]`` numbers the distinct
    rows (``−1 ≤ a, b < bound``, ``−1 ≤ value < values``), by one integer key per row when the
    key fits in 63 bits."""
    span = (bound + 1) * (bound + 1) * 8 * (values + 1)
    if span < 2 ** 62:
        key = ((a + 1) * (bound + 1) + (b + 1)) * (8 * (values + 1)) + kind * (values + 1) + (value + 1)
        _, inverse = np.unique(key, return_inverse=True)
    else:                                               # pragma: no cover - more than ~10^7 classes
        _, inverse = np.unique(np.stack([kind, a, b, value], axis=1), axis=0, return_inverse=True)
    return inverse.reshape(-1)


def _hash_cons(kind, left, right, value):
    """Class ids of the nodes: equal type, value and (for sums and products, unordered)
    children classes make one class.  Nodes are taken a layer at a time (those whose
    children all have classes), so that equal nodes meet in one ``numpy.unique``."""
    m = kind.size
    has_left, has_right = left >= 0, right >= 0
    pending = has_left.astype(np.int64) + has_right
    child = np.concatenate([left[has_left], right[has_right]])
    parent = np.concatenate([np.flatnonzero(has_left), np.flatnonzero(has_right)])
    by_child = np.argsort(child)
    parents = parent[by_child]
    begin = np.concatenate([[0], np.cumsum(np.bincount(child, minlength=m))])
    values = int(value.max(initial=0)) + 1
    cls = np.full(m, -1, dtype=np.int64)
    commutative = (kind == ADD) | (kind == MUL)
    layer = np.flatnonzero(pending == 0)
    classes = 0
    while layer.size:
        a = np.where(has_left[layer], cls[np.maximum(left[layer], 0)], -1)
        b = np.where(has_right[layer], cls[np.maximum(right[layer], 0)], -1)
        swap = commutative[layer] & (a > b)
        a, b = np.where(swap, b, a), np.where(swap, a, b)
        inverse = _row_classes(kind[layer], a, b, value[layer], classes + 1, values)
        cls[layer] = classes + inverse
        classes += int(inverse.max()) + 1
        sizes = begin[layer + 1] - begin[layer]
        total = int(sizes.sum())
        if not total:
            break
        offsets = np.repeat(begin[layer] - np.concatenate([[0], np.cumsum(sizes)[:-1]]), sizes)
        above = parents[offsets + np.arange(total)]
        touched, hits = np.unique(above, return_counts=True)
        pending[touched] -= hits
        layer = touched[pending[touched] == 0]
    if (cls < 0).any():                                # pragma: no cover - the instructions form a DAG
        raise ValueError("the instructions do not form a graph")
    return cls


def from_casadi(exprs: Sequence) -> Graph:
    """The graph of casadi ``SX`` scalars, from the instructions of their ``SXFunction``.

    CasADi's binary operations are written in the graph's terms, so they count
    as in the other backends: ``a − b`` is ``a + (−1)·b``, ``a / b`` is
    ``a · b⁻¹``, ``−a`` is ``(−1)·a``, ``2a`` (``twice``) is ``2·a``, ``a²`` is ``a**2``.

    The instructions are read in bulk (:mod:`eombench.graph.casadi_reader`); when that
    reader cannot, one by one (:func:`_casadi_walk`), which gives the same graph.
    """
    exprs = [ca.SX(e) for e in exprs]
    if not exprs:
        return GraphBuilder().graph([])
    f, names, n_outputs = _casadi_function(ca, exprs)
    graph = graph_of_function(ca, f, names, n_outputs)
    return graph if graph is not None else _casadi_walk(ca, f, names, n_outputs)


def to_casadi(graph: Graph) -> list:
    """The outputs of ``graph`` as casadi ``SX`` scalars, each node built once: an ``n``-ary sum or product as its
    ``n − 1`` binary operations (an ``SX`` node is binary), an integer power by ``constpow``."""
    built: list = [None] * graph.size
    SX, sin, cos, power = ca.SX, ca.sin, ca.cos, ca.constpow
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        if op == ADD:
            total = built[a[0]]
            for c in a[1:]:
                total = total + built[c]
            built[k] = total
        elif op == MUL:
            total = built[a[0]]
            for c in a[1:]:
                total = total * built[c]
            built[k] = total
        elif op == SYM:
            built[k] = SX.sym(v)
        elif op == CONST:
            built[k] = SX(float(v))
        elif op == POW:
            built[k] = power(built[a[0]], float(v))
        elif op == SIN:
            built[k] = sin(built[a[0]])
        elif op == SIGN:
            built[k] = ca.sign(built[a[0]])
        else:
            built[k] = cos(built[a[0]])
    return [built[o] for o in graph.outputs]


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
    unary = {ca.OP_SIN: SIN, ca.OP_COS: COS, ca.OP_SIGN: SIGN}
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
                             "formed expressions may use + - * /, integer powers, sin, cos and sign")
    return builder.graph(outputs)


def _casadi_instruction_readers(ca):
    """``(id, input, output)`` of an SX function's instruction ``k``, as ``reader(f, k)``: casadi's
    compiled functions where this casadi has them, else its methods."""
    native = getattr(ca, "_casadi", None)
    names = ("Function_instruction_id", "Function_instruction_input", "Function_instruction_output")
    if native is not None and all(hasattr(native, n) for n in names):
        return tuple(getattr(native, n) for n in names)
    return (ca.Function.instruction_id, ca.Function.instruction_input, ca.Function.instruction_output)


if __name__ == "__main__":          # `make setup`: build the compiled reader once
    import sys

    if build(ca, quiet=False) is None:
        print("eombench: the compiled casadi reader could not be built; casadi graphs are read from "
              "casadi's serialization instead (slower)", file=sys.stderr)
