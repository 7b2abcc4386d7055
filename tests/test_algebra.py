"""The algebra layer's 3-vectors and 3×3 matrices: with a backend's zeros and ones marked, every operation gives the
expressions the written-out arithmetic gives (the marks only leave out products with 0 and 1 and sums with 0), and
what it marks zero or one is zero or one; on every backend the same expressions and operation counts."""

from __future__ import annotations

import hypothesis.strategies as st
import sympy as sp
from hypothesis import given, settings

from eombench.methods.algebra import Mat, Vec, axis_rotation
from eombench.methods.backends import get_backend

SYMBOLS = sp.symbols("x0:9", real=True)
NAMES = {str(x): x for x in SYMBOLS}
ENTRY = st.sampled_from(["0", "1", "-1", "2", "s"])          # "s": a symbol


def _entries(draw_entries, backend, offset=0):
    """Backend scalars of the drawn kinds: the numbers, or a symbol for "s"."""
    return [backend.constant(int(kind)) if kind != "s" else SYMBOLS[(k + offset) % 9]
            for k, kind in enumerate(draw_entries)]


def _plain(v):
    """The sympy matrix of a Vec or Mat's entries, expanded."""
    if isinstance(v, Vec):
        return sp.Matrix([sp.sympify(str(e), locals=NAMES) for e in v.x])
    return sp.Matrix([[sp.sympify(str(e), locals=NAMES) for e in r] for r in v.rows])


def _marks_hold(v):
    entries = list(v.x) if isinstance(v, Vec) else [e for r in v.rows for e in r]
    for k, e in enumerate(entries):
        if v.z >> k & 1:
            assert sp.sympify(str(e), locals=NAMES) == 0
        if v.o >> k & 1:
            assert sp.sympify(str(e), locals=NAMES) == 1


@settings(max_examples=150, deadline=None)
@given(st.lists(ENTRY, min_size=3, max_size=3), st.lists(ENTRY, min_size=3, max_size=3),
       st.lists(ENTRY, min_size=9, max_size=9), st.lists(ENTRY, min_size=9, max_size=9))
def test_marked_arithmetic_equals_the_written_out_arithmetic(u_kinds, v_kinds, A_kinds, B_kinds):
    b = get_backend("sympy")
    u, v = Vec(_entries(u_kinds, b)), Vec(_entries(v_kinds, b, 3))
    A = Mat([_entries(A_kinds, b)[3 * r:3 * r + 3] for r in range(3)])
    B = Mat([_entries(B_kinds, b, 5)[3 * r:3 * r + 3] for r in range(3)])
    pu, pv, pA, pB = _plain(u), _plain(v), _plain(A), _plain(B)
    s = SYMBOLS[8]
    for result, expected in ((u + v, pu + pv), (u - v, pu - pv), (-u, -pu), (u * s, pu * s), (u.cross(v), pu.cross(pv)),
                             (A @ u, pA * pu), (A @ B, pA * pB), (A.T, pA.T), (A.T @ v, pA.T * pv)):
        assert (_plain(result) - expected).expand() == sp.zeros(*expected.shape), (result, expected)
        _marks_hold(result)
    assert sp.expand(sp.sympify(str(u.dot(v)), locals=NAMES) - pu.dot(pv)) == 0


def test_a_rotation_about_a_coordinate_axis_is_the_familiar_matrix_marked():
    b = get_backend("symengine")
    c, s = b.symbols("c", 1)[0], b.symbols("s", 1)[0]
    for k in range(3):
        axis = Vec([b.constant(int(k == j)) for j in range(3)])
        R = axis_rotation(b, axis, c, s)
        general = axis_rotation(b, Vec([b.constant(int(k == j)) + b.constant(0) * c for j in range(3)]), c, s)
        assert bin(R.z).count("1") == 4 and bin(R.o).count("1") == 1
        assert (_plain(R) - _plain(general)).expand() == sp.zeros(3, 3)


def _written_out(R, x):
    """``(R x) × x + Rᵀ x`` in scalar arithmetic, every product and sum written (no Vec, no marks)."""
    Rx = [R[r][0] * x[0] + R[r][1] * x[1] + R[r][2] * x[2] for r in range(3)]
    RTx = [R[0][r] * x[0] + R[1][r] * x[1] + R[2][r] * x[2] for r in range(3)]
    cross = [Rx[1] * x[2] - Rx[2] * x[1], Rx[2] * x[0] - Rx[0] * x[2], Rx[0] * x[1] - Rx[1] * x[0]]
    return [c + t for c, t in zip(cross, RTx)]


def test_the_marks_change_no_count_on_any_backend():
    """A rotated cross product built with the backend's marked zeros and ones costs what the written-out arithmetic
    costs on that backend, after CSE and before (the backend folds 0·x, 1·x and x + 0 itself)."""
    rows = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]
    for name in ("sympy", "symengine", "casadi"):
        b = get_backend(name)
        x = b.symbols("x", 3)
        R = [[b.constant(e) for e in r] for r in rows]
        marked = Mat(R)
        assert marked.z == sum(1 << k for k, e in enumerate(e for r in rows for e in r) if e == 0)
        assert marked.o == sum(1 << k for k, e in enumerate(e for r in rows for e in r) if e == 1)
        built = ((marked @ Vec(x)).cross(Vec(x)) + marked.T @ Vec(x)).x
        assert b.count_ops(list(built)) == b.count_ops(_written_out(R, x)), name
