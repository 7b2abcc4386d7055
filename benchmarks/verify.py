"""``verify``: every method reduces to form (10.9), they agree, and they agree with the engines.

For one robot, each chosen method forms its equations in a child process of
its own (so a method that runs away is ended at ``timeout`` and reported as
timed out, never hanging the run) on the robot with exact rational parameters
(:meth:`~eombench.robots.model.Robot.exact`).  In the child the result is
reduced (:mod:`eombench.benchmarks.reduction`): structure tests, read-off of
``a``, ``Γ^s``, ``Q`` at exact points, the method's own ``a``, ``Γ``, ``Q``
against the reduction, the identities; and ``a``, ``Γ^s``, ``Q`` in float64 at
the engine states.  The parent compares methods pairwise (exactly) and each
method with Pinocchio, MuJoCo and PyBullet (``M``, ``C q̇``, ``g``; and ``C``
itself against Pinocchio's Christoffel-consistent Coriolis matrix).
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from eombench.methods.registry import get_method, method_names

from . import reduction
from .compare import relative_difference


@dataclass
class MethodOutcome:
    """What one method's child process sent back."""

    method: str
    status: str                    # "ok" | "timeout" | "error"
    seconds: float = float("nan")  # formation time (10.9 residuals)
    reduce_seconds: float = float("nan")
    error: str = ""
    reduction: reduction.Reduction | None = None
    numeric: reduction.Canonical | None = None
    checks: list = field(default_factory=list)


def _child(conn, method_name: str, robot, points, q_states, backend: str) -> None:
    try:
        method = get_method(method_name)
        formed = method.form(robot.exact(), backend)
        start = time.perf_counter()
        reduced = reduction.reduce_formed(formed, points)
        numeric = reduction.float_canonical(formed, q_states)
        reduced.checks.append(reduction.positive_definite(method_name, numeric))
        conn.send(MethodOutcome(method_name, "ok", formed.seconds, time.perf_counter() - start,
                                reduction=reduced, numeric=numeric, checks=reduced.checks))
    except Exception as error:  # noqa: BLE001 - reported as the method's error
        conn.send(MethodOutcome(method_name, "error", error=f"{type(error).__name__}: {error}",
                                checks=[reduction.Check(method_name, "formation", False,
                                                        traceback.format_exc(limit=3).splitlines()[-1])]))
    finally:
        conn.close()


def run_method(method_name: str, robot, points, q_states, *, timeout: float, backend: str = "sympy") -> MethodOutcome:
    """Form and reduce one method in a fresh process, ended after ``timeout`` seconds."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, method_name, robot, points, q_states, backend), daemon=True)
    start = time.perf_counter()
    proc.start()
    child.close()
    outcome = None
    if parent.poll(timeout):
        try:
            outcome = parent.recv()
        except EOFError:
            outcome = None
    proc.join(timeout=max(0.1, timeout - (time.perf_counter() - start)))
    if proc.is_alive():
        proc.kill()
        proc.join()
    if outcome is None:
        if time.perf_counter() - start >= timeout:
            return MethodOutcome(method_name, "timeout", error=f"did not finish within {timeout:g} s",
                                 checks=[reduction.Check(method_name, "formation", False,
                                                         f"timed out after {timeout:g} s")])
        return MethodOutcome(method_name, "error", error=f"the process died (exit code {proc.exitcode})",
                             checks=[reduction.Check(method_name, "formation", False,
                                                     f"process died with exit code {proc.exitcode}")])
    return outcome


def _engine_values(robot, states, engine_names):
    from .engines import get_engine

    values = {}
    for name in engine_names:
        engine = get_engine(name)(robot.numeric())
        try:
            values[name] = [engine.evaluate(q, qd) for q, qd, _ in states]
        finally:
            engine.close()
    return values


def _method_vs_engine(numeric: reduction.Canonical, states, results) -> dict:
    """Largest relative differences of ``M``, ``C q̇``, ``g`` (and ``C``) over the states."""
    worst = {"M": 0.0, "h": 0.0, "g": 0.0}
    worst_C = None
    ours = numeric.engine_terms([qd for _, qd, _ in states])
    for s, ref in enumerate(results):
        for term in ("M", "h", "g"):
            worst[term] = max(worst[term], relative_difference(ours[term][s], getattr(ref, term)))
        if ref.C is not None:
            worst_C = max(worst_C or 0.0, relative_difference(ours["C"][s], ref.C))
    if worst_C is not None:
        worst["C"] = worst_C
    return worst


def verify(robot, methods: list[str] | None = None, *, states: int = 10, exact_states: int = 2, seed: int = 0,
           tol: float = 1e-9, timeout: float = 300.0, engines=("pinocchio", "mujoco", "pybullet"),
           progress=None) -> dict:
    """Run the whole check for one robot; returns the JSON-ready report."""
    from .states import random_states

    methods = methods or method_names()
    for m in methods:
        get_method(m)   # unknown or unavailable names fail before any work
    points = reduction.exact_points(robot, exact_states, seed)
    sampled = random_states(robot.numeric(), states, seed)
    q_states = np.array([q for q, _, _ in sampled]).reshape(len(sampled), robot.dof)

    outcomes: dict[str, MethodOutcome] = {}
    for m in methods:
        if progress:
            progress(f"forming {m}")
        outcomes[m] = run_method(m, robot, points, q_states, timeout=timeout)

    identities = [c.as_dict() for o in outcomes.values() for c in o.checks]
    formed = [o for o in outcomes.values() if o.status == "ok"]
    reduced = [o for o in formed if o.reduction.canonical is not None]   # not if E cannot be evaluated exactly
    pairs = []
    for i, x in enumerate(reduced):
        for y in reduced[i + 1:]:
            pairs.append(reduction.agreement(x.reduction, y.reduction, points))
    engine_rows = []
    if formed and engines:
        if progress:
            progress("evaluating the engines")
        refs = _engine_values(robot, sampled, engines)
        for o in formed:
            for name, results in refs.items():
                worst = _method_vs_engine(o.numeric, sampled, results)
                max_rel = max(worst.values())
                engine_rows.append({"method": o.method, "engine": name, "max_rel_error": max_rel,
                                    "max_rel": worst, "ok": bool(max_rel <= tol)})
    report = {
        "robot": robot.name,
        "dof": robot.dof,
        "backend": "sympy",
        "exact_states": exact_states,
        "states": states,
        "seed": seed,
        "tol": tol,
        "methods": [{"name": o.method, "status": o.status, "formation_s": o.seconds,
                     "reduction_s": o.reduce_seconds, "error": o.error} for o in outcomes.values()],
        "pairs": pairs,
        "engines": engine_rows,
        "identities": identities,
    }
    report["ok"] = bool(all(o.status == "ok" for o in outcomes.values())
                        and all(c["ok"] for c in identities)
                        and all(p["equal"] for p in pairs)
                        and all(e["ok"] for e in engine_rows))
    return report


def failures(report: dict) -> list[str]:
    """One sentence per failed item, naming method, entry, state and values."""
    out = []
    for m in report["methods"]:
        if m["status"] != "ok":
            out.append(f"method '{m['name']}' {m['status']}: {m['error']}")
    for c in report["identities"]:
        if not c["ok"] and c["name"] != "formation":
            out.append(f"method '{c['method']}': {c['name']} fails: {c['detail']}")
    for p in report["pairs"]:
        if not p["equal"]:
            out.append(f"methods '{p['a']}' and '{p['b']}' disagree: {p['detail']}")
    for e in report["engines"]:
        if not e["ok"]:
            parts = ", ".join(f"{k} {v:.3g}" for k, v in e["max_rel"].items())
            out.append(f"method '{e['method']}' disagrees with {e['engine']} beyond tol {report['tol']:g}: {parts}")
    return out
