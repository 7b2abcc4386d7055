"""The floor of a row, in a fresh process: ``python -m eombench.benchmarks.runner.floor_cell``.

A row's *floor* is the time its backend takes to build the row's final expressions once, node by node from their
hash-consed graph after CSE (each distinct subexpression by one constructor call of the backend, its symbols and
constants included): the least any procedure could spend to produce that output on that backend.  A method's time
over its floor says how much of it is work beyond its own output — expressions formed and cancelled, subexpressions
formed twice, terms that swell and shrink, and the Python around each backend call.

The cell that formed the row writes the graph (:meth:`~eombench.graph.dag.Graph.to_json`) to a file and starts this
process, which imports only the graph core and the backend's writer (:data:`WRITERS`), times the build as a cell
times its formation (``perf_counter`` around it, the first build in the process) and prints one line
``{"floor_s": …}``.  Nothing here imports the supervisor, a runner or the methods.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import sys
import time

from eombench.graph.dag import Graph

WRITERS = {"sympy": ("eombench.graph.sympy_reader", "to_sympy"),
           "symengine": ("eombench.graph.symengine_reader", "to_symengine"),
           "casadi": ("eombench.graph.casadi_reader", "to_casadi"),
           "drake": ("eombench.benchmarks.peers.drake", "to_drake")}
"""Each backend's writer of a graph: the module and function (imported when its floor is asked for)."""


def floor_seconds(graph: Graph, backend: str) -> float:
    """The time of the first build of ``graph``'s outputs on ``backend`` in this process."""
    module, function = WRITERS[backend]
    write = getattr(importlib.import_module(module), function)
    context = _context(backend)
    start = time.perf_counter()
    with context:
        built = write(graph)
    seconds = time.perf_counter() - start
    del built
    return seconds


def _context(backend: str):
    """sympy distributes a number over a sum unless told not to (its formation context): the floor builds the
    graph's own nodes."""
    if backend == "sympy":
        from sympy.core.parameters import distribute  # sympy: 0.9 s to import, only for its own floors

        return distribute(False)
    return contextlib.nullcontext()


def main() -> int:
    spec = json.loads(sys.stdin.read())
    with open(spec["graph"], encoding="utf-8") as f:
        graph = Graph.from_json(json.load(f))
    print(json.dumps({"floor_s": floor_seconds(graph, spec["backend"]), "nodes": graph.size}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
