"""The floor of a row: its final expressions rebuilt once, node by node from their graph, on the row's backend, in a
fresh process (``floor_s``).  The writers give back the graph's expressions (the same graph, the same values), the
floor's process measures a build, a bench row carries its floor and ``--no-floor`` leaves it out."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sympy.core.parameters import distribute
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app
from eombench.benchmarks.results.load import load_results
from eombench.benchmarks.runner.bench_cell import floor
from eombench.benchmarks.runner.floor_cell import WRITERS
from eombench.graph import casadi_reader, dag, symengine_reader, sympy_reader
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

READERS = {"sympy": sympy_reader.from_sympy, "symengine": symengine_reader.from_symengine,
           "casadi": casadi_reader.from_casadi}
WRITTEN = {"sympy": sympy_reader.to_sympy, "symengine": symengine_reader.to_symengine,
           "casadi": casadi_reader.to_casadi}


@pytest.fixture(scope="module")
def tau_graph():
    """τ of the puma560 by Newton–Euler, as the τ row's graph (the drives at zero, folded, live nodes only)."""
    formed = get_method("newton_euler").form(get_robot("puma560").numeric(), "symengine")
    return dag.with_zeros(formed.backend.graph(formed.residuals), [f"tau{k + 1}" for k in range(6)]).live()


def _values(graph, seed=0):
    rng = np.random.default_rng(seed)
    columns = {name: rng.uniform(-1.5, 1.5, 4) for name in graph.symbol_names()}
    return np.array([np.broadcast_to(np.asarray(v, dtype=float), (4,)) for v in graph.evaluate(columns, "float")]), \
        columns


@pytest.mark.parametrize("backend", ["sympy", "symengine", "casadi"])
def test_each_writer_builds_the_graphs_expressions(backend, tau_graph):
    with distribute(False):
        built = WRITTEN[backend](tau_graph)
    again = READERS[backend](built)
    expected, columns = _values(tau_graph)
    values = np.array([np.broadcast_to(np.asarray(v, dtype=float), (4,)) for v in again.evaluate(columns, "float")])
    assert np.allclose(values, expected, rtol=1e-12, atol=1e-12)
    if backend != "casadi":                       # CasADi folds some constants on its own: fewer nodes, not more
        assert dag.count_operations(again) == dag.count_operations(tau_graph)
    else:
        assert dag.count_operations(again)[1] <= dag.count_operations(tau_graph)[1]


def test_the_graph_goes_through_json_unchanged():
    formed = get_method("crba").form(get_robot("planar_2r").exact(), "sympy")       # rational constants
    graph = formed.backend.graph(formed.residuals)
    assert any(isinstance(v, dag.Fraction) for v in graph.value)
    again = dag.Graph.from_json(json.loads(json.dumps(graph.to_json())))
    assert dag.same_graph(graph, again) and again.value == graph.value


@pytest.mark.parametrize("backend", ["symengine", "casadi", "sympy"])
def test_the_floor_is_measured_in_a_process_of_its_own(backend, tau_graph):
    out = floor(tau_graph, backend)
    assert "floor_error" not in out, out
    assert 0 < out["floor_s"] < out["floor_job_s"]


def test_a_backend_without_a_writer_is_a_floor_error_not_a_failed_cell(tau_graph):
    out = floor(tau_graph, "no-such-backend")
    assert "floor_s" not in out and "KeyError" in out["floor_error"]
    assert set(WRITERS) >= {"sympy", "symengine", "casadi", "drake"}


def test_bench_rows_carry_their_floor_and_no_floor_leaves_it_out(tmp_path):
    runner = CliRunner()
    for flag, store in (("--floor", "with"), ("--no-floor", "without")):
        done = runner.invoke(app, ["bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends",
                                   "symengine", "--target", "tau", "--repeat", "1", "--quiet", flag, "--out",
                                   str(tmp_path / store)])
        assert done.exit_code == 0, done.output
    with_floor, without = load_results(tmp_path / "with"), load_results(tmp_path / "without")
    assert (with_floor.floor_s > 0).all() and (with_floor.floor_job_s > with_floor.floor_s).all()
    assert without.floor_s.isna().all()
