"""The jobs of a bench cell in its own process: form the target's terms (timed), then check and count them (the
harness's own work, timed apart); and the reference every cell of a robot and target is compared with."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from eombench.benchmarks.engines import CELL_ENGINES, get_engine
from eombench.benchmarks.engines.base import ConstraintsUnsupported
from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.canonical import canonical_form, form_entries, mhg_expressions, mhg_terms
from eombench.benchmarks.harness.constrained import consistent_states, engine_dynamics, method_dynamics
from eombench.benchmarks.harness.reduction import Canonical
from eombench.benchmarks.harness.regressor import (
    LINEARITY,
    evaluate_regressor,
    linearity_check,
    regressor_expressions,
    regressor_terms,
)
from eombench.benchmarks.harness.states import random_states
from eombench.benchmarks.peers import NOT_APPLICABLE, PEERS, UNAVAILABLE, NotApplicable, PeerUnavailable, get_peer
from eombench.benchmarks.results.schema import TERMS
from eombench.benchmarks.runner.child import begin_formation, emit, error_text, memory_error, peak_rss_mb
from eombench.benchmarks.runner.protocol import PHASE_MARKER, out_of_memory
from eombench.graph import dag
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.inertial import inertial_parameters, with_inertial_symbols

STATES = 3
"""Float states of the check."""
STATE_SEED = 0


def formation_of(name: str):
    """The method or peer called ``name``."""
    return get_peer(name) if name in PEERS else get_method(name)


def _states(robot) -> list:
    return [list(map(float, q)) for q, _, _ in random_states(robot, STATES, STATE_SEED)]


def _values(canonical) -> dict:
    return {"a": canonical.a.tolist(), "gamma": canonical.gamma.tolist(), "Q": canonical.Q.tolist()}


def _count_fields(counts, prefix: str) -> dict:
    """``{prefix}before_cse``, ``{prefix}after_cse``, ``{prefix}adds_after_cse`` … of
    :class:`~eombench.graph.dag.OperationCounts`."""
    return {f"{prefix}before_cse": counts.before_cse, f"{prefix}after_cse": counts.after_cse,
            **{f"{prefix}{kind}_after_cse": count for kind, count in counts.by_kind().items()}}


class Formation:
    """What the formation phase of a cell hands to its check phase."""
    def __init__(self, spec: dict, robot, formed, form, out: dict):
        self.spec, self.robot, self.formed, self.form, self.out = spec, robot, formed, form, out


def form_cell(spec: dict) -> Formation:
    """Steps 1-3 of the module docstring: what ``--timeout`` bounds."""

    target = spec.get("target", "canonical")
    robot = get_robot(spec["robot"]).numeric()
    formation = formation_of(spec["method"])
    peer = bool(getattr(formation, "peer", False))
    if peer:
        formation.check_applicable(robot, target)       # before the clock: the peer's probes are not its formation
    begin_formation()
    formed = formation.form(robot, spec["backend"], target=target)
    out: dict = {"dof": robot.dof, "target": target, "terms": TERMS[target], "equations_s": formed.seconds,
                 "snapped": robot.snapped}
    if robot.constraints:
        out["mobility"] = robot.mobility
    if peer:
        out["import_s"] = formed.import_seconds          # the tool's import, timed apart from its formation
    form = None
    if target == "canonical":
        start = time.perf_counter()
        form = canonical_form(formed)
        out["canonical_s"] = formed.seconds + (time.perf_counter() - start)
    elif target == "mhg" and peer:
        form = formed.mhg                                 # the tool's own, formed in its timed formation
        out["mhg_s"] = formed.seconds
    elif target == "mhg":
        start = time.perf_counter()
        form = mhg_terms(formed)
        out["mhg_s"] = formed.seconds + (time.perf_counter() - start)
    elif target == "regressor":
        start = time.perf_counter()
        form = regressor_terms(formed)                    # its own route's Y, or read off its equations
        out["regressor_s"] = formed.seconds + (time.perf_counter() - start)
        out["parameters"] = len(form.Y[0]) if form.Y else 0
    out["peak_rss_mb"] = peak_rss_mb()
    return Formation(spec, robot, formed, form, out)


def check_cell(cell: Formation) -> dict:
    """Steps 4-5 of the module docstring: what ``--check-timeout`` bounds.  Each count is sent to
    the parent as soon as it is known, so a check that runs out of time keeps what it counted."""
    start = time.perf_counter()
    gc.freeze()     # what is alive now (the imports, the formed result) is no work for the check's collections
    robot, formed, form = cell.robot, cell.formed, cell.form
    b, n, target = formed.backend, robot.dof, cell.out["target"]
    out: dict = {}

    def partial(**fields):
        out.update(fields)
        emit(PHASE_MARKER, {"partial": fields})

    residual_graph = b.graph(formed.residuals)
    # the inverse dynamics τ(q, q̇, q̈) as formed: the residuals at τ = 0 (on the graph, the same for all backends)
    inverse_dynamics = dag.with_zeros(residual_graph, [f"tau{k + 1}" for k in range(n)])
    partial(**_count_fields(dag.count_operation_groups(inverse_dynamics, {"τ": inverse_dynamics.outputs})["τ"],
                            "ops_equations_"))
    target_graph = None
    if target == "canonical":
        target_graph = b.graph([e for _, e in form_entries(form)])
        canon = target_graph.outputs
        na, ng = n * n, n * n * (n + 1) // 2
        counts = dag.count_operation_groups(target_graph, {
            "all": canon, "a": canon[:na], "gamma": canon[na:na + ng], "Q": canon[na + ng:]})
        partial(**_count_fields(counts["all"], "ops_"), **{
            f"ops_{part}_after_cse": counts[part].after_cse for part in ("a", "gamma", "Q")})
    elif target == "mhg":
        target_graph = b.graph(mhg_expressions(form))
        terms = target_graph.outputs
        counts = dag.count_operation_groups(target_graph, {
            "all": terms, "M": terms[:n * n], "h": terms[n * n:n * n + n], "g": terms[n * n + n:]})
        partial(**_count_fields(counts["all"], "ops_"), **{
            f"ops_{part}_after_cse": counts[part].after_cse for part in ("M", "h", "g")})
    elif target == "regressor":
        target_graph = b.graph(regressor_expressions(form))
        partial(**_count_fields(dag.count_operation_groups(target_graph, {"Y": target_graph.outputs})["Y"], "ops_"))
    out["count_s"] = time.perf_counter() - start

    if target == "canonical":
        q_states = np.array(_states(robot)).reshape(STATES, n)
        read_off, checks = reduction.float_reduction(formed, q_states, graph=residual_graph)
        out["values"] = {"residuals": _values(read_off),
                         "canonical": _values(_evaluate_entries(target_graph, robot, q_states))}
        if reduction.has_friction(robot):     # the model's D at the check rates, for the fingerprint's h = C q̇ + D
            out["values"]["residuals"]["D"] = [robot.friction_forces(r).tolist() for r in check_rates(robot, STATES)]
    else:
        q, qd, qdd = (np.array(x) for x in zip(*tau_states(robot)))
        if target == "tau":          # the structure and τ at the states from one evaluation of the residuals
            checks, tau = reduction.float_structure_and_tau(formed, q, graph=residual_graph, rates=(qd, qdd))
            out["values"] = {"tau": tau.tolist()}
        elif target == "regressor":  # its equations' structure, τ = Y π, and Y at the states
            checks = reduction.float_structure(formed, q, graph=residual_graph)
            linear = regressor_linearity(cell)
            out["linear"] = linear.ok
            checks.append(linear)
            out["values"] = {"regressor": evaluate_regressor(target_graph, n, q, qd, qdd).tolist()}
        else:                        # at the canonical target's rates too: one fingerprint for both (bench.fingerprint)
            checks = reduction.float_structure(formed, q, graph=residual_graph)
            out["values"] = {"mhg": evaluate_mhg(target_graph, robot, q, check_rates(robot, STATES))}
    if robot.constraints and target != "regressor":       # (10.40): the KKT accelerations at consistent states
        out["values"]["qdd"] = _constrained_qdd(residual_graph, robot)
    failed = [c for c in checks if not c.ok]
    out["reduced"] = not [c for c in failed if c.name != LINEARITY]
    out["check"] = f"{failed[0].name}: {failed[0].detail}" if failed else ""
    out["check_s"] = time.perf_counter() - start
    if cell.spec.get("floor", True):
        out.update(floor(inverse_dynamics.live() if target == "tau" else target_graph, cell.spec["backend"]))
    return out


def regressor_linearity(cell: Formation):
    """The check ``τ − Y π ≡ 0`` of a ``regressor`` cell
    (:func:`~eombench.benchmarks.harness.regressor.linearity_check`): on an exact backend exactly, on the exactly
    rigid robot (:meth:`~eombench.robots.model.Robot.exact`) formed again for it; on CasADi in float64 on the cell's
    own formation.  ``τ`` is the method's equations — its ordinary formation where it has a route of its own to ``Y``
    (formed again for the check, not timed)."""
    formed, formation = cell.formed, formation_of(cell.spec["method"])
    backend = cell.spec["backend"]
    own = "regressor" in formation.own_routes
    if formed.backend.exact:
        robot = with_inertial_symbols(cell.robot.exact())
        routed = formation.form(robot, backend, target="regressor")
        ordinary = formation.form(robot, backend) if own else routed
        return linearity_check(ordinary, regressor_terms(routed))
    ordinary = formation.form(formed.robot, backend) if own else formed
    return linearity_check(ordinary, cell.form)


FLOOR_TIMEOUT = 600.0
"""The longest a floor may take (its process is the cell's descendant: the cell's check limit bounds it too)."""


def floor(graph, backend: str) -> dict:
    """``floor_s`` of the row's final expressions ``graph`` on ``backend``, in a fresh process
    (:mod:`~eombench.benchmarks.runner.floor_cell`), and ``floor_job_s``, what that process cost the harness in all
    (its start, imports and exit); ``floor_error`` instead where it could not be measured."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="eombench-floor-") as scratch:
        path = os.path.join(scratch, "graph.json")
        with open(path, "w", encoding="utf-8") as f:
            json.dump(graph.to_json(), f)
        try:
            done = subprocess.run([sys.executable, "-m", "eombench.benchmarks.runner.floor_cell"],
                                  input=json.dumps({"graph": path, "backend": backend}), capture_output=True,
                                  text=True, timeout=FLOOR_TIMEOUT)
        except subprocess.TimeoutExpired:
            return {"floor_error": f"the floor ran past {FLOOR_TIMEOUT:g} s",
                    "floor_job_s": time.perf_counter() - start}
    job = time.perf_counter() - start
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"floor_error": f"the floor's process failed (exit {done.returncode}): {last}", "floor_job_s": job}
    return {"floor_s": json.loads(lines[-1])["floor_s"], "floor_job_s": job}


def consistent_check_states(robot) -> list:
    """Seeded consistent states (on the constraint manifold, admissible rates) of the (10.40) check."""

    return consistent_states(robot, STATES, STATE_SEED)


def _constrained_qdd(graph, robot) -> list:
    """``q̈[s]`` at the consistent states: the KKT system of the formed (10.40) (its residuals' graph)."""
    return method_dynamics(graph, robot, consistent_check_states(robot))[0].tolist()


def tau_states(robot) -> list:
    """Seeded ``(q, q̇, q̈)`` at which the inverse dynamics are compared with the reference."""

    return random_states(robot, STATES, STATE_SEED)


def _numeric_values(robot, columns: dict) -> dict:
    values = {name: np.asarray(v, dtype=float) for name, v in columns.items()}
    values.update({str(k): float(v) for k, v in robot.parameters.items()})
    return values


def evaluate_mhg(graph, robot, q, qd) -> dict:
    """``M[s]``, ``h[s]``, ``g[s]`` of the ``mhg`` target's graph
    (:func:`~eombench.benchmarks.harness.canonical.mhg_expressions`)
    at the states ``(q, q̇)``."""
    n, S = robot.dof, q.shape[0]
    columns = {}
    for i in range(n):
        columns[f"q{i + 1}"], columns[f"dq{i + 1}"] = q[:, i], qd[:, i]
    out = graph.evaluate(_numeric_values(robot, columns), "float")
    out = np.array([np.broadcast_to(np.asarray(v, dtype=float), (S,)) for v in out]).T     # (S, n² + 2n)
    return {"M": out[:, :n * n].reshape(S, n, n).tolist(), "h": out[:, n * n:n * n + n].tolist(),
            "g": out[:, n * n + n:].tolist()}


def evaluate_form(form, q_states):
    """``a``, ``Γ^s``, ``Q`` of a canonical form at the states ``q_states`` (S, n), in float64."""
    graph = form.formed.backend.graph([e for _, e in form_entries(form)])
    return _evaluate_entries(graph, form.formed.robot, np.asarray(q_states, dtype=float))


def _evaluate_entries(graph, robot, q_states):
    """``a``, ``Γ^s``, ``Q`` at the states, from the graph of the canonical form's entries
    (:func:`~eombench.benchmarks.harness.canonical._entries`: ``a``, then ``Γ`` for α ≤ β, then ``Q``)."""
    n, S = robot.dof, q_states.shape[0]
    out = graph.evaluate(_numeric_values(robot, {f"q{i + 1}": q_states[:, i] for i in range(n)}), "float")
    out = [np.broadcast_to(np.asarray(v, dtype=float), (S,)) for v in out]
    a = np.array(out[: n * n]).T.reshape(S, n, n)
    gamma = np.empty((S, n, n, n))
    k = n * n
    for al in range(n):
        for be in range(al, n):
            for g in range(n):
                gamma[:, al, be, g] = gamma[:, be, al, g] = out[k]
                k += 1
    Q = np.array(out[k:]).T.reshape(S, n)
    return Canonical(a=a, gamma=gamma, Q=Q)


def run_reference(spec: dict) -> dict:
    """The reference's values at the check states, and the engines' at the same states.

    ``canonical`` target: the reference method's ``a``, ``Γ^s``, ``Q`` and each engine's ``M``,
    ``h = C(q, q̇) q̇``, ``g``.  ``tau`` and ``mhg`` targets: no symbolic formation — each engine's
    ``M``, ``h``, ``g`` at the tau states (and its inverse dynamics ``τ = M q̈ + h + g``), the first
    engine that takes the robot (Pinocchio) as the reference.  For a robot with joint friction those targets'
    ``h`` is ``C q̇ + D`` (:func:`~eombench.benchmarks.harness.canonical.mhg_terms`), the engine's friction ``D``
    added; an engine without a force law for a part of the robot's friction (MuJoCo's ``frictionloss``) has no
    ``h`` or ``τ`` to compare, and is left out of them with its reason.
    engine that takes the robot (Pinocchio) as the reference.  ``regressor``: Pinocchio's
    ``computeJointTorqueRegressor`` at the tau states, its columns those of eombench's standard parameters.
    """
    begin_formation()
    robot = get_robot(spec["robot"]).numeric()
    n = robot.dof
    target = spec.get("target", "canonical")
    out: dict = {"dof": n, "target": target, "engines": {}, "engine_errors": {}}
    if target == "canonical":
        formed = formation_of(spec["method"]).form(robot, spec["backend"])
        q = np.array(_states(robot)).reshape(STATES, n)
        qd = check_rates(robot, STATES)
        values, checks = reduction.float_reduction(formed, q, graph=formed.backend.graph(formed.residuals))
        failed = [c for c in checks if not c.ok]
        out.update({"values": _values(values), "reduced": not failed,
                    "check": f"{failed[0].name}: {failed[0].detail}" if failed else ""})
        out["qd"] = qd.tolist()
    else:
        q, qd, qdd = (np.array(x) for x in zip(*tau_states(robot)))
        if target == "mhg":                 # the rates of the canonical target's check (one fingerprint for both)
            qd = check_rates(robot, STATES)
            out["qd"] = qd.tolist()
    if target == "regressor":               # Pinocchio alone has a regressor: its computeJointTorqueRegressor
        parameters = inertial_parameters(robot)
        with get_engine("pinocchio")(robot) as engine:
            Y = [engine.regressor(qs, qds, qdds, parameters).tolist() for qs, qds, qdds in zip(q, qd, qdd)]
        out.update(engines={"pinocchio": {"regressor": Y}}, reference="pinocchio", values={"regressor": Y},
                   reduced=True, check="")
        return out
    consistent = consistent_check_states(robot) if robot.constraints else None
    for name in CELL_ENGINES:                     # M, h = C(q, q̇) q̇ and g of each engine at the check states
        lacking = _friction_lacking(robot, name) if target != "canonical" else None
        if lacking:
            out["engine_errors"][name] = lacking
            continue
        try:
            with get_engine(name)(robot) as engine:
                results = [engine.evaluate(qs, qds) for qs, qds in zip(q, qd)]
                h = [r.h if target == "canonical" or r.friction is None else r.h + r.friction for r in results]
                terms = {"M": [r.M.tolist() for r in results], "h": [x.tolist() for x in h],
                         "g": [r.g.tolist() for r in results]}
                if target == "tau":
                    terms["tau"] = [(r.M @ a + x + r.g).tolist() for r, a, x in zip(results, qdd, h)]
                if consistent is not None:
                    terms["qdd"] = _engine_qdd(engine, consistent)
            out["engines"][name] = terms
        except Exception as error:  # noqa: BLE001 - an engine that cannot take the robot is reported, not fatal
            out["engine_errors"][name] = f"{type(error).__name__}: {error}"
    if target != "canonical":
        if not out["engines"]:
            raise RuntimeError("no engine could take the robot: " + "; ".join(
                f"{k}: {v}" for k, v in out["engine_errors"].items()))
        out["reference"] = next(iter(out["engines"]))
        first = out["engines"][out["reference"]]
        out["values"] = ({"tau": first["tau"]} if target == "tau" else
                         {"mhg": {k: first[k] for k in ("M", "h", "g")}})
        out["reduced"], out["check"] = True, ""
    if consistent is not None:           # (10.40): Pinocchio's hard constrained dynamics is the reference q̈
        out["values"]["qdd"] = out["engines"].get("pinocchio", {}).get("qdd")
    return out


def _friction_lacking(robot, name: str) -> str | None:
    """Why engine ``name`` has no ``h = C q̇ + D`` of ``robot`` (a part of its joints' friction it has no force law
    for), or ``None``."""
    engine = get_engine(name)
    _, parts = engine.friction_parts(robot)
    if not parts:
        return None
    return (f"{name} has no {' or '.join(parts)} friction force law ({engine.friction_left_out or 'none'}): no h "
            "or τ of this robot's joints to compare with")


def _engine_qdd(engine, states) -> list | None:
    """An engine's constrained ``q̈`` at the consistent states, ``None`` if it has no constraints."""

    try:
        return engine_dynamics(engine, states)[0].tolist()
    except ConstraintsUnsupported:
        return None


def check_rates(robot, count: int):
    """Seeded joint rates ``q̇`` of the check states (for ``h = C q̇`` against the engines)."""

    return np.random.default_rng(STATE_SEED + 1).uniform(-1.5, 1.5, (count, robot.dof))


def run_cell(spec: dict) -> dict:
    """Formation, then check; a peer that cannot run here (unavailable, not applicable) is a row that
    says so, with no check."""
    try:
        cell = form_cell(spec)
    except (PeerUnavailable, NotApplicable) as why:
        return {"status": UNAVAILABLE if isinstance(why, PeerUnavailable) else NOT_APPLICABLE, "error": str(why),
                "terms": TERMS[spec.get("target", "canonical")], "check_status": "skipped"}
    result = {**cell.out, "status": "ok"}
    emit(PHASE_MARKER, {"phase": "check", "formed": cell.out})
    try:
        result.update(check_cell(cell))
        result["check_status"] = "done"          # the parent judges it: ok or failed
    except Exception as error:  # noqa: BLE001 - the check's error is its result
        if out_of_memory(error):
            result.update(check_status="memory", check_error=memory_error(error, "check"))
        else:
            result.update(check_status="error", check_error=error_text(error))
    return result


def run_reference_job(spec: dict) -> dict:
    """The ``reference`` job: :func:`run_reference`, with its status."""
    return {**run_reference(spec), "status": "ok"}


__all__ = ["FLOOR_TIMEOUT", "STATES", "STATE_SEED", "Formation", "check_cell", "check_rates", "consistent_check_states",
           "evaluate_form", "floor", "evaluate_mhg", "form_cell", "formation_of", "regressor_linearity", "run_cell",
           "run_reference", "run_reference_job", "tau_states"]
