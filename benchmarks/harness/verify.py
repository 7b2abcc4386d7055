"""``verify``: every method reduces to form (10.9), they agree, and they agree with the engines.

For one robot, each chosen method forms its equations in a child process of
its own (so a method that runs away is ended at ``timeout`` and reported as
timed out, never hanging the run) on the robot with exact rational parameters
(:meth:`~eombench.robots.model.Robot.exact`).  In the child the result is
reduced (:mod:`eombench.benchmarks.harness.reduction`): structure tests, read-off of
``a``, ``Γ^s``, ``Q`` at exact points, the method's own ``a``, ``Γ``, ``Q``
against the reduction, the identities; and ``a``, ``Γ^s``, ``Q`` in float64 at
the engine states.  The parent compares methods pairwise (exactly) and each
method with Pinocchio, MuJoCo and PyBullet (``M``, ``C q̇``, ``g``; and ``C``
itself against Pinocchio's Christoffel-consistent Coriolis matrix).

A robot whose joints have armature or friction (:class:`~eombench.robots.model.Joint`): the rotors' armature is
in every method's ``a`` and so in the ``M`` compared with each engine's (an engine without armature, PyBullet,
is left out, said why); the joints' friction ``D = f_v q̇ + f_c sgn q̇`` is checked exactly in each method's
residuals against the model's (:mod:`~eombench.benchmarks.harness.reduction`), and the engines' ``D`` is compared
with the model's, part by part: the parts each engine has a force law for
(:attr:`~eombench.benchmarks.engines.base.ReferenceEngine.friction_terms`) — MuJoCo's ``frictionloss`` is a
constraint, not a force law, so MuJoCo's dry friction is left out, and so is Drake's (it has none) — and the
report's ``friction`` says, per engine, what was compared and what was left out.

A constrained robot (closed loops, coupled joints; form (10.40)) gets, besides: in the child, the exact
check that the multiplier terms are ``−λ_ν ∂f^ν/∂q^γ`` (in the reduction), and at consistent states the
KKT forward dynamics ``q̈``, ``λ`` from the method's ``M``, ``h``, ``g``, that the reactions do no work,
the reduced form's identities and, for one method, a short motion's energy and constraint drift
(:mod:`eombench.benchmarks.harness.constrained`); in the parent, every method's ``q̈`` and ``λ`` against each
other, Pinocchio's constrained dynamics (:data:`PINOCCHIO_CONSTRAINED_TOL`) and MuJoCo's soft equality
constraints (:data:`MUJOCO_CONSTRAINED_TOL`).
"""

from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from dataclasses import dataclass, field

import numpy as np

from eombench.benchmarks.engines import CELL_ENGINES, engines_for, get_engine
from eombench.benchmarks.engines.base import ConstraintsUnsupported
from eombench.benchmarks.harness import constrained, reduction
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.constrained import ConsistentState, consistent_states, engine_dynamics
from eombench.benchmarks.harness.states import random_states
from eombench.methods.registry import get_method, method_names
from eombench.robots.constraints import has_nonlinear_coupling, row_labels
from eombench.robots.floating import describe_base

PINOCCHIO_CONSTRAINED_TOL = 1e-9
"""``q̈`` and ``λ`` against Pinocchio's constrained dynamics, relative (hard constraints, the same model)."""
MUJOCO_CONSTRAINED_TOL = 2e-2
"""``q̈`` against MuJoCo's equality constraints, relative: they are soft (impedance at most 0.9999, so a
regularizer of 1e-4 of the constraint-space inertia's diagonal); measured on the catalogue and test
mechanisms with the stiffest settings, 2e-5 (five_bar) to 1.3e-2 (a spatial weld) — see the README."""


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
    qdd: np.ndarray | None = None     # constrained robots: KKT accelerations at the consistent states
    lam: np.ndarray | None = None     # and multipliers
    motion: dict | None = None        # the simulated motion's drifts (one method per robot)
    at_rest: tuple | None = None      # (q̈, λ) at the same states with q̇ = 0


def _child(conn, method_name: str, robot, points, q_states, backend: str, consistent=None,
           simulate: bool = False) -> None:
    try:
        method = get_method(method_name)
        formed = method.form(robot.exact(), backend)
        start = time.perf_counter()
        reduced = reduction.reduce_formed(formed, points)
        if "mhg" in method.own_routes and formed.mhg is None and reduced.canonical is not None:
            # the method's own route to M, h, g (another formation) against the reduction of its equations
            routed = method.form(robot.exact(), backend, target="mhg")
            reduced.checks.append(reduction.own_mhg_check(routed, points, robot.dof, reduced.canonical,
                                                          np.random.default_rng(7919),
                                                          "its route to M, h, g equals the reduction"))
        numeric = reduction.float_canonical(formed, q_states)
        reduced.checks.append(reduction.positive_definite(method_name, numeric))
        outcome = MethodOutcome(method_name, "ok", formed.seconds, reduce_seconds=float("nan"),
                                reduction=reduced, numeric=numeric, checks=reduced.checks)
        if consistent:
            _constrained_child(outcome, formed, consistent, simulate)
        outcome.reduce_seconds = time.perf_counter() - start
        conn.send(outcome)
    except Exception as error:  # noqa: BLE001 - reported as the method's error
        conn.send(MethodOutcome(method_name, "error", error=f"{type(error).__name__}: {error}",
                                checks=[reduction.Check(method_name, "formation", False,
                                                        traceback.format_exc(limit=3).splitlines()[-1])]))
    finally:
        conn.close()


def _constrained_child(outcome: MethodOutcome, formed, consistent, simulate: bool) -> None:
    """(10.40) at consistent states: KKT ``q̈``, ``λ`` from the method's own terms, the reactions' work,
    the reduced form's identities, and (``simulate``) a short motion under gravity."""

    name, robot = outcome.method, formed.robot
    graph = formed.backend.graph(formed.residuals)
    qdd, lam, terms = constrained.method_dynamics(graph, robot, consistent)
    outcome.qdd, outcome.lam = qdd, lam
    if has_nonlinear_coupling(robot):          # what MuJoCo is compared with (its joint equality, at rest)
        rest = [constrained.ConsistentState(s.q, 0 * s.qd, s.tau) for s in consistent]
        outcome.at_rest = constrained.method_dynamics(graph, robot, rest)[:2]
    checks = [constrained.reactions_do_no_work(name, robot, consistent, qdd, terms)]
    checks += constrained.reduced_form_checks(name, robot, lambda qs: reduction.float_canonical(formed, qs),
                                              consistent)
    if simulate:
        motion = constrained.simulate(graph, robot, consistent[0])
        checks += constrained.motion_checks(name, motion)
        outcome.motion = {"method": name, "seconds": constrained.SIMULATED_SECONDS,
                          "energy_drift": motion.energy_drift, "constraint_drift": motion.constraint_drift,
                          "energy_bound": constrained.ENERGY_BOUND, "drift_bound": constrained.DRIFT_BOUND}
    outcome.checks.extend(checks)


def run_method(method_name: str, robot, points, q_states, *, timeout: float, backend: str = "sympy",
               consistent=None, simulate: bool = False) -> MethodOutcome:
    """Form and reduce one method in a fresh process, ended after ``timeout`` seconds."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, method_name, robot, points, q_states, backend, consistent,
                                            simulate), daemon=True)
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


FRICTION_PARTS = {"viscous": "f_v q̇", "dry": "f_c sgn q̇"}
"""The parts of a joint's friction, by the names of :attr:`~eombench.benchmarks.engines.base.ReferenceEngine.
friction_terms`."""


def friction_notes(robot, engine_names) -> dict:
    """For a robot with joint friction, per engine: the parts of ``D`` compared with the model's and those left
    out, with why (the engine has no force law for them); ``{}`` without friction."""
    notes = {}
    for name in engine_names:
        engine = get_engine(name)
        compared, left = engine.friction_parts(robot)
        if compared or left:
            notes[name] = {"compared": [FRICTION_PARTS[p] for p in compared],
                           "left out": [FRICTION_PARTS[p] for p in left],
                           **({"why": engine.friction_left_out or f"{name} has no such force law"} if left else {})}
    return notes


def _engine_values(robot, states, engine_names):

    values = {}
    for name in engine_names:
        engine = get_engine(name)(robot.numeric())
        try:
            values[name] = [engine.evaluate(q, qd) for q, qd, _ in states]
        finally:
            engine.close()
    return values


def _method_vs_engine(numeric: reduction.Canonical, states, results, robot=None, friction_terms=()) -> dict:
    """Largest relative differences of ``M``, ``C q̇``, ``g`` (and ``C``) over the states; and, for a robot with
    joint friction, of the model's ``D`` (the parts ``friction_terms`` of the engine: the method's friction was
    checked exactly to be the model's) against the engine's (``D``)."""
    worst = {"M": 0.0, "h": 0.0, "g": 0.0}
    worst_C = worst_D = None
    ours = numeric.engine_terms([qd for _, qd, _ in states])
    for s, ref in enumerate(results):
        for term in ("M", "h", "g"):
            worst[term] = max(worst[term], relative_difference(ours[term][s], getattr(ref, term)))
        if ref.C is not None:
            worst_C = max(worst_C or 0.0, relative_difference(ours["C"][s], ref.C))
        if ref.friction is not None and robot is not None:
            D = robot.friction_forces(states[s][1], viscous="viscous" in friction_terms, dry="dry" in friction_terms)
            worst_D = max(worst_D or 0.0, relative_difference(D, ref.friction))
    if worst_C is not None:
        worst["C"] = worst_C
    if worst_D is not None:
        worst["D"] = worst_D
    return worst


def verify(robot, methods: list[str] | None = None, *, states: int = 10, exact_states: int = 2, seed: int = 0,
           tol: float = 1e-9, timeout: float = 300.0, engines=CELL_ENGINES,
           progress=None) -> dict:
    """Run the whole check for one robot; returns the JSON-ready report."""

    methods = methods or method_names()
    for m in methods:
        get_method(m)   # unknown or unavailable names fail before any work
    # an engine that cannot take the robot at all (a library's or the machine's limit) is left out, said why
    engines, skipped = engines_for(robot.numeric(), engines)
    points = reduction.exact_points(robot, exact_states, seed)
    sampled = random_states(robot.numeric(), states, seed)
    q_states = np.array([q for q, _, _ in sampled]).reshape(len(sampled), robot.dof)

    consistent = None
    if robot.constraints:

        consistent = consistent_states(robot, states, seed)
    simulated = "newton_euler" if "newton_euler" in methods else methods[0]
    outcomes: dict[str, MethodOutcome] = {}
    for m in methods:
        if progress:
            progress(f"forming {m}")
        outcomes[m] = run_method(m, robot, points, q_states, timeout=timeout, consistent=consistent,
                                 simulate=consistent is not None and m == simulated)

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
        numeric_robot = robot.numeric()
        for o in formed:
            for name, results in refs.items():
                worst = _method_vs_engine(o.numeric, sampled, results, numeric_robot, get_engine(name).friction_terms)
                max_rel = max(worst.values())
                engine_rows.append({"method": o.method, "engine": name, "max_rel_error": max_rel,
                                    "max_rel": worst, "ok": bool(max_rel <= tol)})
    constrained_report = None
    if consistent is not None:
        if progress:
            progress("constrained dynamics: methods and engines")
        constrained_report = _constrained_report(robot, consistent, formed, engines)
    report = {
        "robot": robot.name,
        "dof": robot.dof,
        "base": describe_base(robot),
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
        **({"engines_skipped": skipped} if skipped else {}),
        **({"friction": notes} if (notes := friction_notes(robot, engines)) else {}),
        **({"armature": "in a, and so in each engine's M"} if robot.has_joint_dynamics("armature") else {}),
    }
    if constrained_report is not None:
        report["constrained"] = constrained_report
    report["ok"] = bool(all(o.status == "ok" for o in outcomes.values())
                        and all(c["ok"] for c in identities)
                        and all(p["equal"] for p in pairs)
                        and all(e["ok"] for e in engine_rows)
                        and (constrained_report is None or constrained_report["ok"]))
    return report


def _constrained_report(robot, consistent, formed: list[MethodOutcome], engines) -> dict:
    """Every method's KKT ``q̈``, ``λ`` against the first method's, Pinocchio's and MuJoCo's."""

    numeric = robot.numeric() if robot.is_parametric else robot
    nonlinear_coupling = has_nonlinear_coupling(robot)
    rows = []
    solved = [o for o in formed if o.qdd is not None]
    if solved:
        reference = solved[0]
        for o in solved[1:]:
            rows.append({"method": o.method, "against": reference.method, **_worst(o.qdd, o.lam, reference.qdd,
                                                                                 reference.lam),
                         "tol": PINOCCHIO_CONSTRAINED_TOL, "how": "KKT of each method's own M, h, g"})
    engine_rows = []
    for name in engines or ():
        tol = PINOCCHIO_CONSTRAINED_TOL if name == "pinocchio" else MUJOCO_CONSTRAINED_TOL
        # MuJoCo's joint equality leaves out a nonlinear coupling's p''(q_i) q̇_i²: compare it at rest
        at_rest = name == "mujoco" and nonlinear_coupling
        states = [ConsistentState(s.q, 0 * s.qd, s.tau) for s in consistent] if at_rest else consistent
        try:
            with get_engine(name)(numeric) as engine:
                qdd, lam, how = engine_dynamics(engine, states)
        except ConstraintsUnsupported as error:
            engine_rows.append({"engine": name, "status": "not applicable", "detail": str(error)})
            continue
        for o in solved:
            worst = _worst(*(o.at_rest if at_rest else (o.qdd, o.lam)), qdd, lam)
            engine_rows.append({"engine": name, "method": o.method, "status": "ok", **worst, "tol": tol,
                                "ok": bool(worst["qdd"] <= tol and (name != "pinocchio" or worst["lam"] <= tol)),
                                "how": how + (" at rest (q̇ = 0)" if at_rest else "")})
    for r in rows:
        r["ok"] = bool(r["qdd"] <= r["tol"] and r["lam"] <= r["tol"])
    motion = next((o.motion for o in formed if o.motion is not None), None)
    return {"rows": row_labels(robot), "mobility": robot.mobility, "states": len(consistent),
            "methods": rows, "engines": engine_rows, "motion": motion,
            "ok": all(r["ok"] for r in rows) and all(e.get("ok", True) for e in engine_rows)}


def _worst(qdd, lam, ref_qdd, ref_lam) -> dict:
    return {"qdd": max(relative_difference(a, b) for a, b in zip(qdd, ref_qdd)),
            "lam": max(relative_difference(a, b) for a, b in zip(lam, ref_lam))}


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
            parts = ", ".join(f"{k} {v:.3g}" for k, v in e["max_rel"].items())   # D: the joints' friction
            out.append(f"method '{e['method']}' disagrees with {e['engine']} beyond tol {report['tol']:g}: {parts}")
    constrained = report.get("constrained") or {}
    for r in constrained.get("methods", []):
        if not r["ok"]:
            out.append(f"constrained dynamics (10.40): methods '{r['method']}' and '{r['against']}' differ: q̈ "
                       f"{r['qdd']:.3g}, λ {r['lam']:.3g} (tol {r['tol']:g})")
    for e in constrained.get("engines", []):
        if e["status"] == "ok" and not e["ok"]:
            out.append(f"constrained dynamics (10.40): method '{e['method']}' and {e['engine']} differ: q̈ "
                       f"{e['qdd']:.3g}, λ {e['lam']:.3g} (tol {e['tol']:g}; {e['how']})")
    return out
