"""symengine → expression graph by reading SymEngine's serialization: the same graph as the
walk over ``.args`` (node for node), in time linear in the shared graph, not the tree."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import symengine as se
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from eombench.benchmarks.harness.canonical import canonical_form, form_entries
from eombench.graph import dag, symengine_reader, sympy_reader
from eombench.methods.backends import get_backend
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

x, y, z = se.symbols("x y z")

HAND_PICKED = [
    x, se.Integer(0), se.Integer(-3), se.Rational(-5, 7), se.RealDouble(0.5), se.RealDouble(-0.0), se.pi, se.E,
    x ** -1, 2 * x, -x, x - y, x / 2, (x + y) ** 2, se.sin(x) ** 3 * se.cos(y), 1.5 * x + 0.25,
    2 * x * y + z, 3 * x ** 2 + z, 2 * (x + y) + z, -(x * y) + z, x * y - y * z / 3, x ** se.Rational(1, 2) * y,
    x ** se.Rational(-3, 2) + 1, x ** 1.0 * y, 1.0 * x * y + z, se.sqrt(2) * x, se.pi * x + se.E, x ** se.pi,
    (x + y + 0.5) - 0.5, 0.5 * se.sin(x * y) ** -2 - x * y, se.cos(se.sin(x) * y - 2) ** 2 * (x - 1) ** -3,
    (x * y) ** se.Rational(1, 3) * z + 2 * (x * y) ** se.Rational(1, 3), se.sin(2 * x) + se.sin(x + x),
]


def _parsed(exprs) -> dag.Graph:
    """The graph read from the serialization (no fallback: fails if the reader cannot read it)."""
    fmt = symengine_reader._symengine_format()
    assert fmt is not None, "the serialization reader failed its self-test"
    exprs = [se.sympify(e) for e in exprs]
    data = se.Function(symengine_reader._CONTAINER)(*exprs).__reduce__()[1][0]
    builder = dag.GraphBuilder()
    return builder.graph(symengine_reader._parse_symengine(data, fmt, builder))


def _signatures(graphs: list[dag.Graph]) -> list[list]:
    """Each graph's sorted node signatures, with one numbering of structures for all graphs:
    a node is its type, its value (with the value's type) and the structures of its children."""
    ids: dict = {}
    out = []
    for g in graphs:
        canon: list = []
        for op, args, v in zip(g.op, g.args, g.value):
            kids = [canon[c] for c in args]
            kids = tuple(sorted(kids)) if op in (dag.ADD, dag.MUL) else tuple(kids)
            canon.append(ids.setdefault((op, type(v).__name__, v, kids), len(ids)))
        out.append((sorted(canon), [canon[o] for o in g.outputs]))
    return out


def _values(g: dag.Graph, points: dict):
    """The outputs at each point, at 256 bits (the two graphs add in different orders, and
    random expressions can cancel badly), or the error evaluating them."""
    n = len(next(iter(points.values())))
    try:
        with mpmath.workprec(256):
            return np.array([[complex(v) for v in g.evaluate({s: mpmath.mpf(float(p[i])) for s, p in points.items()},
                                                             "mp")] for i in range(n)])
    except (ZeroDivisionError, OverflowError, ValueError) as exc:
        return type(exc).__name__


def _assert_same(new: dag.Graph, old: dag.Graph, seed: int = 0, values: bool = True) -> None:
    """The same graph: counts, size and the multiset of node signatures with the outputs (exact); then,
    with ``values``, the outputs at random points (a second look, for inputs whose evaluation is
    well conditioned)."""
    assert dag.count_operations(new) == dag.count_operations(old)
    assert dag.count_operations_by_kind(new) == dag.count_operations_by_kind(old)
    assert new.size == old.size
    a, b = _signatures([new, old])
    assert a == b
    if not values:
        return
    names = sorted(old.symbol_names() | new.symbol_names())
    rng = np.random.default_rng(seed)
    points = {n: rng.uniform(0.3, 2, 5) for n in names} or {"_": np.zeros(5)}
    u, v = _values(new, points), _values(old, points)
    if isinstance(v, str) or isinstance(u, str):
        assert u == v
        return
    # evaluating the same graph in another order changes values by rounding only: entries of huge magnitude
    # (whose cancellations no working precision survives) are left to the signatures
    tame = np.isfinite(v) & np.isfinite(u) & (np.abs(v) < 1e30) & (np.abs(u) < 1e30)
    assert (np.isnan(u) == np.isnan(v)).all()
    scale = np.abs(v[tame]).max() if tame.any() else 0.0
    assert np.allclose(u[tame], v[tame], rtol=1e-12, atol=1e-12 * (1 + scale))


# ---------------------------------------------------------------------------
# The same graph as the walk
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("k", range(len(HAND_PICKED)))
def test_hand_picked_expressions_give_the_walks_graph(k):
    e = HAND_PICKED[k]
    _assert_same(_parsed([e]), symengine_reader._symengine_walk([e]))
    _assert_same(symengine_reader.from_symengine([e]), symengine_reader._symengine_walk([e]))


def test_all_hand_picked_together_share_nodes_as_the_walk_does():
    _assert_same(_parsed(HAND_PICKED), symengine_reader._symengine_walk(HAND_PICKED))


def test_the_signatures_tell_different_graphs_apart():
    """The comparison can fail: ``2·x·y`` written flat is not ``2·(x·y)``."""
    g = dag.GraphBuilder()
    gx, gy = g.node(dag.SYM, value="x"), g.node(dag.SYM, value="y")
    flat = g.graph([g.node(dag.MUL, [g.node(dag.CONST, value=2), gx, gy])])
    h = dag.GraphBuilder()
    hx, hy = h.node(dag.SYM, value="x"), h.node(dag.SYM, value="y")
    nested = h.graph([h.node(dag.MUL, [h.node(dag.CONST, value=2), h.node(dag.MUL, [hx, hy])])])
    a, b = _signatures([flat, nested])
    assert a != b
    assert not dag.same_graph(flat, nested)
    assert dag.same_graph(_parsed([2 * x * y + z]), symengine_reader._symengine_walk([2 * x * y + z]))
    # a term k·(x·y) of a sum is the flat product k·x·y, and x·y itself is not a node of it
    g = _parsed([2 * x * y + z])
    products = sorted(len(a) for op, a in zip(g.op, g.args) if op == dag.MUL)
    assert products == [3]
    # the walk visits a power's exponent: x**3 has the (unused) constant node 3, as in the walk
    g = _parsed([x ** 3])
    assert sorted(zip(g.op, g.value), key=str) == sorted([(dag.SYM, "x"), (dag.CONST, 3), (dag.POW, 3)], key=str)


SYMBOLS = [x, y, z]
NUMBERS = st.one_of(
    st.integers(-4, 4).map(se.Integer),
    st.tuples(st.integers(-5, 5), st.integers(1, 6)).map(lambda pq: se.Rational(*pq)),
    st.sampled_from([0.5, -0.25, 1.5, 2.0, 1.0, 0.1, -3.75]).map(se.RealDouble),
)
LEAVES = st.one_of(st.sampled_from(SYMBOLS), NUMBERS)


TREE_OPERATIONS = [lambda a, b, c, n: a + b, lambda a, b, c, n: a - b, lambda a, b, c, n: a * b,
                   lambda a, b, c, n: a / b, lambda a, b, c, n: a ** n, lambda a, b, c, n: a ** se.Rational(n, 2),
                   lambda a, b, c, n: a ** se.Rational(-1, 3), lambda a, b, c, n: c * a,
                   lambda a, b, c, n: se.sin(a), lambda a, b, c, n: se.cos(a), lambda a, b, c, n: -a]


@st.composite
def _trees(draw, depth: int = 0):
    """A random expression tree (a composite strategy: st.recursive's repr grows with the nesting)."""
    if depth >= 6 or draw(st.integers(0, 4)) == 0:
        return draw(LEAVES)
    op = draw(st.integers(0, len(TREE_OPERATIONS) - 1))
    a, b = draw(_trees(depth + 1)), draw(_trees(depth + 1)) if op < 4 else None
    try:
        return TREE_OPERATIONS[op](a, b, draw(NUMBERS), draw(st.sampled_from([-3, -2, -1, 2, 3, 4])))
    except RuntimeError:             # e.g. sin of an infinity
        return a


EXPRESSIONS = _trees()


OPERATIONS = [lambda a, b, c, n: a + b, lambda a, b, c, n: a - b, lambda a, b, c, n: a * b,
              lambda a, b, c, n: a / b, lambda a, b, c, n: a ** n, lambda a, b, c, n: c * a + b,
              lambda a, b, c, n: se.sin(a), lambda a, b, c, n: se.cos(a), lambda a, b, c, n: -a * c,
              lambda a, b, c, n: a ** se.Rational(n, 2), lambda a, b, c, n: (a + c) ** -1 * b]
PROGRAMS = st.lists(st.tuples(st.integers(0, len(OPERATIONS) - 1), st.integers(0, 10 ** 6), st.integers(0, 10 ** 6),
                              NUMBERS, st.sampled_from([-3, -2, -1, 2, 3, 4])), min_size=20, max_size=80)


def _run(program) -> list:
    """Shared expressions, as a formation makes them: each step combines earlier results."""
    pool = [x, y, z, se.Integer(2), se.RealDouble(0.5)]
    for op, i, j, c, n in program:
        try:
            pool.append(OPERATIONS[op](pool[-1 - i % min(len(pool), 4)], pool[j % len(pool)], c, n))
        except RuntimeError:         # e.g. sin of an infinity
            pass
    return pool[-4:]


def _compare_with_the_walk(exprs, seed, values: bool = True) -> None:
    try:
        old = symengine_reader._symengine_walk(exprs)
    except ValueError as exc:          # e.g. 1/0 is zoo: the walk says so, and so does from_symengine
        with pytest.raises(ValueError) as raised:
            symengine_reader.from_symengine(exprs)
        assert str(raised.value) == str(exc)
        event("the walk refuses")
        return
    event(f"graph of {min(old.size // 20 * 20, 100)}+ nodes")
    _assert_same(_parsed(exprs), old, seed, values)
    _assert_same(symengine_reader.from_symengine(exprs), old, seed, values)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(EXPRESSIONS, min_size=1, max_size=4), st.integers(0, 2 ** 16))
def test_random_expressions_give_the_walks_graph(exprs, seed):
    _compare_with_the_walk(exprs, seed)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(PROGRAMS, st.integers(0, 2 ** 16))
def test_random_shared_expressions_give_the_walks_graph(program, seed):
    # values not compared: random programs nest powers and products until sin and cos take arguments of
    # 10^40 and more, whose value depends on rounding; the exact signatures are the comparison here
    _compare_with_the_walk(_run(program), seed, values=False)


@settings(max_examples=60, deadline=None)
@given(EXPRESSIONS, st.sampled_from(SYMBOLS))
def test_derivatives_full_of_equal_but_distinct_copies_give_the_walks_graph(e, s):
    exprs = [e, se.diff(e, s), se.diff(se.diff(e, s), x)]
    try:
        old = symengine_reader._symengine_walk(exprs)
    except ValueError:
        return
    _assert_same(_parsed(exprs), old)


def test_the_same_expression_counts_as_sympy_counts_it():
    """The expressions of tests/test_backends.py: the symengine graph is sympy's graph."""
    from test_backends import _same_expression

    exprs = _same_expression(get_backend("symengine"))
    sympy_exprs = _same_expression(get_backend("sympy"))
    ours, theirs = _parsed(exprs), sympy_reader.from_sympy(sympy_exprs)
    assert dag.count_operations(ours) == dag.count_operations(theirs) == (14, 11)
    a, b = _signatures([ours, theirs])
    assert a == b


# ---------------------------------------------------------------------------
# Linear in the shared graph, not the tree
# ---------------------------------------------------------------------------


def _nested(levels: int):
    e = x
    for i in range(levels):
        e = se.sin(e) * y + se.cos(e) * x + i
    return e


def _nested_value(levels: int, xv: float, yv: float) -> float:
    e = xv
    for i in range(levels):
        e = math.sin(e) * yv + math.cos(e) * xv + i
    return e


def test_a_huge_tree_of_shared_nodes_converts_node_by_node():
    levels = 40                                    # a tree of ~2**40 nodes; the walk would not finish
    e = _nested(levels)
    g = symengine_reader.from_symengine([e, se.diff(e, x)])
    assert g.size < 40 * levels                    # linear in the levels (the tree is 2**levels)
    before, after = dag.count_operations(g)
    assert before > 2 ** levels and after < 40 * levels
    value, slope = g.evaluate({"x": np.array([0.3]), "y": np.array([-0.7])})
    assert value[0] == pytest.approx(_nested_value(levels, 0.3, -0.7), rel=1e-9)
    h = 1e-6
    fd = (_nested_value(levels, 0.3 + h, -0.7) - _nested_value(levels, 0.3 - h, -0.7)) / (2 * h)
    assert slope[0] == pytest.approx(fd, rel=1e-4, abs=1e-4)


def test_a_small_nested_expression_and_its_derivatives_give_the_walks_graph():
    e = _nested(7)
    exprs = [e, se.diff(e, x), se.diff(e, y), se.diff(se.diff(e, x), y)]
    _assert_same(_parsed(exprs), symengine_reader._symengine_walk(exprs))


# ---------------------------------------------------------------------------
# Real input: a formed canonical form
# ---------------------------------------------------------------------------


def test_a_formed_canonical_form_gives_the_walks_graph():
    robot = get_robot("chain:4").numeric()
    formed = get_method("newton_euler").form(robot, "symengine")
    form = canonical_form(formed)
    exprs = [e for _, e in form_entries(form)]
    new = _parsed(exprs)
    _assert_same(new, symengine_reader._symengine_walk(exprs))
    _assert_same(symengine_reader.from_symengine(exprs), new)


def test_from_symengine_reads_the_serialization_without_walking(monkeypatch):
    def walk(exprs):
        raise AssertionError("walked")

    monkeypatch.setattr(symengine_reader, "_symengine_walk", walk)
    e = _nested(30)
    assert symengine_reader.from_symengine([e, x * y, 3]).size < 400


# ---------------------------------------------------------------------------
# What the reader does not know: the walk decides, with its errors
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("make", [lambda: se.tan(x) + y, lambda: se.exp(x) * 2, lambda: x ** y,
                                  lambda: se.Function("g")(x) + 1, lambda: se.log(x + y) * se.sin(x),
                                  lambda: se.EulerGamma * x, lambda: se.I * x, lambda: se.oo + x])
def test_what_cannot_be_a_graph_raises_the_walks_error(make):
    e = make()
    with pytest.raises(ValueError) as walked:
        symengine_reader._symengine_walk([e, x])
    with pytest.raises(ValueError) as ours:
        symengine_reader.from_symengine([e, x])
    assert str(ours.value) == str(walked.value)
    assert "cannot put" in str(ours.value)
    with pytest.raises(symengine_reader._Unparsed):
        _parsed([e, x])


def test_a_dummy_symbol_falls_back_to_the_walk():
    d = se.Dummy("d")
    e = se.sin(d) * x + d ** 2
    with pytest.raises(symengine_reader._Unparsed):
        _parsed([e])
    _assert_same(symengine_reader.from_symengine([e]), symengine_reader._symengine_walk([e]))


def test_damaged_bytes_are_refused_not_misread():
    fmt = symengine_reader._symengine_format()
    data = se.Function(symengine_reader._CONTAINER)(_nested(3), x * y).__reduce__()[1][0]
    for broken in (data[:-1], data + b"\x00", data[:len(data) // 2]):
        with pytest.raises(symengine_reader._Unparsed):
            symengine_reader._parse_symengine(broken, fmt, dag.GraphBuilder())


def test_type_codes_are_read_from_this_symengine():
    fmt = symengine_reader._symengine_format()
    for name, e in {"integer": se.Integer(2), "rational": se.Rational(1, 3), "real": se.RealDouble(2.5),
                    "symbol": y, "add": x + 1, "mul": 2 * x, "pow": x ** 2, "sin": se.sin(y),
                    "cos": se.cos(y), "constant": se.E}.items():
        assert e.__reduce__()[1][0][14] == fmt["codes"][name], name
    assert fmt["constants"] == {"pi": math.pi, "E": math.e}


# ---------------------------------------------------------------------------
# The compiled reader: node for node the Python reader's graph
# ---------------------------------------------------------------------------


def _compiled(exprs) -> dag.Graph | None:
    fmt = symengine_reader._symengine_format()
    assert symengine_reader.build() is not None, "the compiled symengine reader was not built (make setup builds it)"
    data = se.Function(symengine_reader._CONTAINER)(*[se.sympify(e) for e in exprs]).__reduce__()[1][0]
    return symengine_reader._parse_compiled(data, fmt)


def _assert_identical(new: dag.Graph, old: dag.Graph) -> None:
    """The same lists: every node's type, children, value and the value's type, in the same order."""
    assert new.op == old.op
    assert new.args == old.args
    assert [(type(v), v) for v in new.value] == [(type(v), v) for v in old.value]
    assert new.outputs == old.outputs


def _float_exponent(g: dag.Graph) -> bool:
    """A power with a floating exponent (x**1.0, x**pi): the compiled reader leaves those to Python, whose keys
    equate 2 and 2.0."""
    return any(op == dag.POW and isinstance(v, float) for op, v in zip(g.op, g.value))


@pytest.mark.parametrize("k", range(len(HAND_PICKED)))
def test_the_compiled_reader_gives_the_python_readers_graph(k):
    e = HAND_PICKED[k]
    old = _parsed([e])
    if _float_exponent(old):
        assert _compiled([e]) is None
        _assert_identical(symengine_reader.from_symengine([e]), old)
    else:
        _assert_identical(_compiled([e]), old)


def test_the_compiled_reader_shares_nodes_as_the_python_reader_does():
    exprs = [e for e in HAND_PICKED if not _float_exponent(_parsed([e]))]
    _assert_identical(_compiled(exprs), _parsed(exprs))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(PROGRAMS)
def test_random_shared_expressions_read_compiled_give_the_python_readers_graph(program):
    exprs = _run(program)
    try:
        old = _parsed(exprs)
    except symengine_reader._Unparsed:
        assert _compiled(exprs) is None
        return
    new = _compiled(exprs)
    if _float_exponent(old):
        assert new is None
    else:
        _assert_identical(new, old)


def test_a_formed_result_read_compiled_is_the_python_readers_graph():
    robot = get_robot("chain:5").numeric()
    for method in ("kane", "lagrange"):
        exprs = get_method(method).form(robot, "symengine").residuals
        _assert_identical(_compiled(exprs), _parsed(exprs))


def test_damaged_bytes_are_refused_by_the_compiled_reader():
    fmt = symengine_reader._symengine_format()
    assert symengine_reader.build() is not None
    data = se.Function(symengine_reader._CONTAINER)(_nested(3), x * y).__reduce__()[1][0]
    assert symengine_reader._parse_compiled(data, fmt) is not None
    for broken in (data[:-1], data + b"\x00", data[:len(data) // 2], data[:5], b"\x00" + data[1:]):
        assert symengine_reader._parse_compiled(broken, fmt) is None
