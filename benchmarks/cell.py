"""One benchmark cell, in a fresh Python process: ``python -m eombench.benchmarks.cell``.

The parent (:mod:`eombench.benchmarks.bench`) writes the cell's spec as JSON
to stdin and reads one line ``EOMBENCH-RESULT {...}`` from stdout.  The child
imports only what the cell needs, so that nothing formed before (SymPy's
cache, a warm CasADi) makes a repetition meaningless.

What a cell does, for ``(robot, method, backend, repetition)``:

1. form the equations (10.9) of the robot (float parameters) on the backend:
   ``equations_s``;
2. form the full canonical form ``a``, ``Γ``, ``Q`` on the same backend
   (:func:`~eombench.benchmarks.canonical.canonical_form`): ``canonical_s`` is
   the time of 1 and 2 together (peers form ``M`` and the forcing only: no
   ``canonical_s``);
3. peak memory of the process so far (``ru_maxrss``);
4. operation counts, the same way for every backend (:mod:`eombench.methods.dag`);
5. the check, in float64 at seeded states: the residuals reduce to form (10.9)
   (derivative tests by probes), and ``a``, ``Γ^s``, ``Q`` read off the residuals
   and those of step 2 are sent back for the parent to compare with the
   reference method.

A ``reference`` spec forms the reference method and sends its values, and
each engine's (Pinocchio, MuJoCo, PyBullet) ``M``, ``h = C(q, q̇) q̇`` and
``g`` at the same states, so that the parent can compare every cell with the
engines too.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
import traceback
from datetime import datetime, timezone

RESULT_MARKER = "EOMBENCH-RESULT "
STATES = 3          # float states of the check
STATE_SEED = 0


def environment() -> dict:
    """Where and with what the cell ran (columns of every row)."""
    from importlib import metadata

    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return ""

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpus": os.cpu_count(),
        "host": platform.node(),
        "eombench_version": version("eombench"),
        "sympy_version": version("sympy"),
        "symengine_version": version("symengine"),
        "casadi_version": version("casadi"),
        "numpy_version": version("numpy"),
        "commit": _commit(),
    }


# The files whose code decides a cell's result, besides the method's own file (asv's habit: results of
# edited code never pass for results of the current code).
_SHARED_SOURCES = ("methods/algebra.py", "methods/backends.py", "methods/base.py", "methods/dag.py",
                   "methods/kinematics.py", "benchmarks/canonical.py", "benchmarks/cell.py", "benchmarks/reduction.py")


def source_hash(method: str) -> str:
    """A short hash of the source code that forms and checks ``method``'s cells."""
    import hashlib
    import inspect

    from .peers import PEERS

    if method in PEERS:
        own = inspect.getsourcefile(PEERS[method])
    else:
        from eombench.methods.registry import get_method

        own = inspect.getsourcefile(type(get_method(method)))
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    digest = hashlib.sha256()
    for path in (own, *(os.path.join(root, p) for p in _SHARED_SOURCES)):
        try:
            with open(path, "rb") as f:
                digest.update(f.read())
        except OSError:
            digest.update(path.encode())
    return digest.hexdigest()[:12]


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _commit() -> str:
    """The git commit of the eombench sources (``+dirty`` if they have local changes), or ``""``."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return ""
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # kB on Linux


def _formation(name: str):
    from .peers import PEERS, get_peer

    if name in PEERS:
        return get_peer(name)
    from eombench.methods.registry import get_method

    return get_method(name)


def _states(robot) -> list:
    from .states import random_states

    return [list(map(float, q)) for q, _, _ in random_states(robot, STATES, STATE_SEED)]


def _values(canonical) -> dict:
    return {"a": canonical.a.tolist(), "gamma": canonical.gamma.tolist(), "Q": canonical.Q.tolist()}


def _counts(graph, outputs) -> tuple[int, int]:
    from eombench.methods import dag

    return dag.count_operations(dag.Graph(graph.op, graph.args, graph.value, list(outputs)))


def run_cell(spec: dict) -> dict:
    """Steps 1-5 of the module docstring; returns the row's measured fields and the values to check."""
    import numpy as np

    from eombench.methods import dag
    from eombench.robots.catalogue import get_robot

    from . import reduction
    from .canonical import _entries, canonical_form

    robot = get_robot(spec["robot"]).numeric()
    formation = _formation(spec["method"])
    formed = formation.form(robot, spec["backend"])
    out: dict = {"dof": robot.dof, "equations_s": formed.seconds}
    form = None
    if not getattr(formation, "peer", False):
        start = time.perf_counter()
        form = canonical_form(formed)
        out["canonical_s"] = formed.seconds + (time.perf_counter() - start)
    out["peak_rss_mb"] = _peak_rss_mb()

    b, n = formed.backend, robot.dof
    residual_graph = b.graph(formed.residuals)
    # the inverse dynamics τ(q, q̇, q̈) as formed: the residuals at τ = 0 (on the graph, the same for all backends)
    inverse_dynamics = dag.with_zeros(residual_graph, [f"tau{k + 1}" for k in range(n)])
    out["ops_equations_before_cse"], out["ops_equations_after_cse"] = dag.count_operations(inverse_dynamics)
    if form is not None:
        graph = b.graph([e for _, e in _entries(form)])
        canon = graph.outputs
        na, ng = n * n, n * n * (n + 1) // 2
        out["ops_before_cse"], out["ops_after_cse"] = _counts(graph, canon)
        out["ops_a_after_cse"] = _counts(graph, canon[:na])[1]
        out["ops_gamma_after_cse"] = _counts(graph, canon[na:na + ng])[1]
        out["ops_Q_after_cse"] = _counts(graph, canon[na + ng:])[1]

    q_states = np.array(_states(robot)).reshape(STATES, n)
    read_off, checks = reduction.float_reduction(formed, q_states, graph=residual_graph)
    failed = [c for c in checks if not c.ok]
    out["reduced"] = not failed
    out["check"] = f"{failed[0].name}: {failed[0].detail}" if failed else ""
    out["values"] = {"residuals": _values(read_off)}
    if form is not None:
        out["values"]["canonical"] = _values(_evaluate_form(form, q_states))
    return out


def _evaluate_form(form, q_states):
    """``a``, ``Γ^s``, ``Q`` of a canonical form evaluated at the states."""
    import numpy as np

    from .reduction import Canonical

    b, n = form.formed.backend, len(form.Q)
    graph = b.graph(form.expressions())
    values = {f"q{i + 1}": q_states[:, i].astype(float) for i in range(n)}
    values.update({str(k): float(v) for k, v in form.formed.robot.parameters.items()})
    S = q_states.shape[0]
    out = np.array([np.broadcast_to(np.asarray(v, dtype=float), (S,)) for v in graph.evaluate(values, "float")])
    a = out[: n * n].T.reshape(S, n, n)
    gamma = out[n * n: n * n + n ** 3].T.reshape(S, n, n, n)
    Q = out[n * n + n ** 3:].T
    return Canonical(a=a, gamma=gamma, Q=Q)


def run_reference(spec: dict) -> dict:
    """The reference method's values at the check states, and the engines' at the same states."""
    import numpy as np

    from eombench.robots.catalogue import get_robot

    from . import reduction
    robot = get_robot(spec["robot"]).numeric()
    formed = _formation(spec["method"]).form(robot, spec["backend"])
    n = robot.dof
    q_states = np.array(_states(robot)).reshape(STATES, n)
    values, checks = reduction.float_reduction(formed, q_states)
    failed = [c for c in checks if not c.ok]
    out = {"dof": n, "values": _values(values), "reduced": not failed,
           "check": f"{failed[0].name}: {failed[0].detail}" if failed else ""}
    out["qd"] = _check_rates(robot, STATES).tolist()
    out["engines"], out["engine_errors"] = {}, {}
    from .engines import ENGINES, get_engine

    for name in ENGINES:                     # M, h = C(q, q̇) q̇ and g of each engine at the check states
        try:
            with get_engine(name)(robot) as engine:
                results = [engine.evaluate(q, qd) for q, qd in zip(q_states, out["qd"])]
            out["engines"][name] = {"M": [r.M.tolist() for r in results], "h": [r.h.tolist() for r in results],
                                    "g": [r.g.tolist() for r in results]}
        except Exception as error:  # noqa: BLE001 - an engine that cannot take the robot is reported, not fatal
            out["engine_errors"][name] = f"{type(error).__name__}: {error}"
    return out


def _check_rates(robot, count: int):
    """Seeded joint rates ``q̇`` of the check states (for ``h = C q̇`` against the engines)."""
    import numpy as np

    return np.random.default_rng(STATE_SEED + 1).uniform(-1.5, 1.5, (count, robot.dof))


def _set_parent_death_signal() -> None:
    """Linux: die with the parent (a SIGKILLed run leaves no orphan cells)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def main() -> int:
    _set_parent_death_signal()
    spec = json.loads(sys.stdin.read())
    if spec.get("parent") and os.getppid() != spec["parent"]:
        return 1                                    # the parent died before the signal was armed
    result: dict = {}
    try:
        result = run_reference(spec) if spec.get("kind") == "reference" else run_cell(spec)
        result["status"] = "ok"
        result["source_hash"] = source_hash(spec["method"])
    except MemoryError:
        result = {"status": "memory", "error": "MemoryError in the cell"}
    except Exception as error:  # noqa: BLE001 - the cell's error is its result
        tb = traceback.extract_tb(error.__traceback__)
        where = f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})" if tb else ""
        result = {"status": "error", "error": f"{type(error).__name__}: {error}{where}"}
    result["environment"] = environment()
    result["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    sys.stdout.write("\n" + RESULT_MARKER + json.dumps(result, allow_nan=True) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
