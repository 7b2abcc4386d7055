"""The harness's passes over a graph in bulk give what the node-by-node passes give: the float evaluation level by
level, the operation counts from NumPy arrays, ``with_zeros`` rebuilding only the nodes the zeroed symbols reach,
and the inverse dynamics read in the structure check's one evaluation."""

from __future__ import annotations

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import given, settings

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.runner import bench_cell
from eombench.graph import dag
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

CASES = [("chain:8", "newton_euler", "symengine"), ("fourbar", "crba", "symengine"), ("scara", "lagrange", "casadi"),
         ("stanford", "kane", "sympy"), ("chain:3+floating", "gibbs_appell", "symengine")]


@pytest.fixture(scope="module", params=CASES, ids=["-".join(c) for c in CASES])
def formed(request):
    robot, method, backend = request.param
    return get_method(method).form(get_robot(robot).numeric(), backend)


def _node_by_node(graph, values):
    """The per-node evaluation (values of two dimensions take it)."""
    return [np.asarray(v, dtype=float).ravel()
            for v in graph.evaluate({k: np.asarray(v).reshape(-1, 1) for k, v in values.items()}, "float")]


def _reference_counts(graph, outputs):
    """Operation counts written as the definition reads: each reached non-leaf node's cost once, trees summed."""
    reached, stack = set(), list(outputs)
    while stack:
        k = stack.pop()
        if k not in reached:
            reached.add(k)
            stack.extend(graph.args[k])
    after = [0, 0, 0, 0]
    for k in reached:
        if graph.op[k] not in (dag.SYM, dag.CONST):
            after = [a + c for a, c in zip(after, dag._node_costs(graph, k))]
    tree = []
    for k in range(graph.size):
        tree.append(sum(dag._node_costs(graph, k)) + sum(tree[c] for c in graph.args[k]))
    return sum(tree[o] for o in outputs), sum(after), after


def test_the_level_evaluation_gives_the_node_by_node_values(formed):
    graph = formed.backend.graph(formed.residuals)
    rng = np.random.default_rng(1)
    values = {name: rng.uniform(-1.5, 1.5, 11) for name in graph.symbol_names()}
    fast = graph.evaluate(values, "float")
    slow = _node_by_node(graph, values)
    for a, b in zip(fast, slow):
        assert np.allclose(np.broadcast_to(a, (11,)), b, rtol=1e-12, atol=1e-12)


def test_the_counts_in_bulk_are_the_definitions(formed):
    graph = formed.backend.graph(formed.residuals)
    half = graph.outputs[: len(graph.outputs) // 2 or 1]
    counts = dag.count_operation_groups(graph, {"all": graph.outputs, "half": half})
    for name, outputs in (("all", graph.outputs), ("half", half)):
        before, after, kinds = _reference_counts(graph, outputs)
        c = counts[name]
        assert (c.before_cse, c.after_cse, [c.adds, c.muls, c.divs, c.calls]) == (before, after, kinds)


def _naive_with_zeros(graph, names):
    """Every node rebuilt through a fresh builder (the pass as it was first written)."""
    builder = dag.GraphBuilder()
    zero, one = builder.node(dag.CONST, value=0), builder.node(dag.CONST, value=1)
    new = []
    for op, a, v in zip(graph.op, graph.args, graph.value):
        args = [new[c] for c in a]
        if op == dag.SYM:
            new.append(zero if v in names else builder.node(dag.SYM, value=v))
        elif op == dag.CONST:
            new.append(builder.node(dag.CONST, value=v))
        elif op == dag.ADD:
            kept = [c for c in args if c != zero]
            new.append(builder.node(dag.ADD, kept) if kept else zero)
        elif op == dag.MUL:
            kept = [c for c in args if c != one]
            new.append(zero if zero in args else (builder.node(dag.MUL, kept) if kept else one))
        elif op == dag.POW:
            new.append(zero if args[0] == zero and v > 0 else builder.node(dag.POW, args, v))
        elif op == dag.SIN:
            new.append(zero if args[0] == zero else builder.node(dag.SIN, args))
        else:
            new.append(one if args[0] == zero else builder.node(dag.COS, args))
    return builder.graph([new[o] for o in graph.outputs]).live()


@pytest.mark.parametrize("zeroed", ["tau", "dq"])
def test_with_zeros_rebuilds_only_the_cone_and_gives_the_same_graph(formed, zeroed):
    graph = formed.backend.graph(formed.residuals)
    names = {f"{zeroed}{k + 1}" for k in range(formed.robot.dof)}
    fast, naive = dag.with_zeros(graph, names), _naive_with_zeros(graph, names)
    assert dag.count_operations(fast) == dag.count_operations(naive) and fast.size == naive.size
    assert not names & fast.symbol_names()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([dag.ADD, dag.MUL, dag.POW, dag.SIN, dag.COS]),
                          st.lists(st.integers(0, 10 ** 6), min_size=1, max_size=4), st.sampled_from([2, 3, -1, -2])),
                min_size=1, max_size=40),
       st.lists(st.sampled_from([-1, 2, 0.5, 3]), min_size=1, max_size=4))
def test_random_graphs_count_and_evaluate_as_the_definitions(nodes, constants):
    builder = dag.GraphBuilder()
    leaves = [builder.node(dag.SYM, value=f"x{k}") for k in range(3)] + \
        [builder.node(dag.CONST, value=c) for c in constants]
    ids = list(leaves)
    for op, picks, exponent in nodes:
        args = [ids[p % len(ids)] for p in picks]
        ids.append(builder.node(op, args[:1] if op in (dag.POW, dag.SIN, dag.COS) else args,
                                exponent if op == dag.POW else None))
    graph = builder.graph(ids[-3:])
    before, after, kinds = _reference_counts(graph, graph.outputs)
    c = dag.count_operation_groups(graph, {"all": graph.outputs})["all"]
    assert (c.before_cse, c.after_cse, [c.adds, c.muls, c.divs, c.calls]) == (before, after, kinds)
    values = {f"x{k}": np.linspace(0.3 + k, 1.1 + k, 5) for k in range(3)}
    fast, slow = graph.evaluate(values, "float"), _node_by_node(graph, values)
    for a, b in zip(fast, slow):
        assert np.allclose(np.broadcast_to(a, (5,)), b, rtol=1e-9, atol=1e-12, equal_nan=True)


def test_the_structure_checks_evaluation_gives_the_inverse_dynamics_too():
    for robot in ("chain:6", "fourbar", "chain:2+floating"):
        cell = bench_cell.form_cell({"robot": robot, "method": "newton_euler", "backend": "symengine",
                                     "target": "tau"})
        formed, n = cell.formed, cell.robot.dof
        graph = formed.backend.graph(formed.residuals)
        q, qd, qdd = (np.array(x) for x in zip(*bench_cell.tau_states(cell.robot)))
        checks, tau = reduction.float_structure_and_tau(formed, q, graph=graph, rates=(qd, qdd))
        assert all(c.ok for c in checks)
        inverse = dag.with_zeros(graph, [f"tau{k + 1}" for k in range(n)])
        columns = {f"q{i + 1}": q[:, i] for i in range(n)} | {f"dq{i + 1}": qd[:, i] for i in range(n)} | \
            {f"ddq{i + 1}": qdd[:, i] for i in range(n)} | {f"lam{k + 1}": np.zeros(len(q))
                                                            for k in range(cell.robot.constraint_rows)}
        expected = np.array([np.broadcast_to(v, (len(q),)) for v in inverse.evaluate(columns, "float")]).T
        assert np.allclose(tau, expected, rtol=1e-12, atol=1e-12)
