"""The jobs of an ``eombench evaluate`` cell in its own process: form a method's equations, read off the four
functions, generate, compile, check and time their code; and Pinocchio's own functions timed on the same states."""

from __future__ import annotations

import fcntl
import time
from pathlib import Path

import numpy as np

from eombench.benchmarks.codegen import build, evaluation_terms, generate, pinocchio_cpp, timing, with_base_regressor
from eombench.benchmarks.harness import reduction
from eombench.benchmarks.harness.base_parameters import study
from eombench.benchmarks.harness.regressor import regressor_terms
from eombench.benchmarks.harness.states import random_states
from eombench.benchmarks.runner.child import begin_formation, emit, peak_rss_mb
from eombench.benchmarks.runner.protocol import DEFAULT_MAX_OPS, PHASE_MARKER
from eombench.graph import dag
from eombench.methods.backends import get_backend
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

STATE_SEED = 0
"""The states of every evaluate cell and of Pinocchio's timing: the same for both."""


def _states(robot, count: int):
    chosen = random_states(robot, count, STATE_SEED)
    return tuple(np.array([s[k] for s in chosen]).reshape(count, robot.dof) for k in range(3))


class _TimingLock:
    """An exclusive lock on ``folder/.timing.lock``: timings of one folder never overlap."""

    def __init__(self, folder: Path):
        self.path = folder / ".timing.lock"

    def __enter__(self):
        self.handle = open(self.path, "a")
        fcntl.flock(self.handle, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        fcntl.flock(self.handle, fcntl.LOCK_UN)
        self.handle.close()


def run_pinocchio(spec: dict) -> dict:
    """Pinocchio's four functions on the robot's states, in C++ and from Python (child process); a floating
    robot's in Pinocchio's own coordinates (``nq = n + 1``,
    :func:`~eombench.benchmarks.codegen.pinocchio_cpp.engine_states`)."""
    robot = get_robot(spec["robot"]).numeric()
    q, qd, qdd = _states(robot, spec["states"])
    out: dict = {"dof": robot.dof, "floating": robot.floating, "pinocchio_version": None, "backends": {}}
    steps = {"c++": "timing Pinocchio in C++" + ("" if pinocchio_cpp.is_built() else
                                                 " (its C++ program is built first: once per machine, about 2 min)"),
             "python": "timing Pinocchio from Python"}
    with _TimingLock(Path(spec["folder"])):
        for backend, timer in (("c++", pinocchio_cpp.time_cpp), ("python", pinocchio_cpp.time_python)):
            step(steps[backend])
            try:
                result = timer(robot, q, qd, qdd, budget_s=spec["budget_s"])
            except Exception as error:  # noqa: BLE001 - an engine that cannot be timed is a row that says why
                out["backends"][backend] = {"status": "error", "error": " ".join(str(error).split())}
                continue
            out["pinocchio_version"] = result.get("pinocchio_version")
            out["nq"], out["nv"] = result.get("nq"), result.get("nv")
            out["backends"][backend] = {"status": "ok", "functions": result["functions"],
                                        "loop_overhead_us": result.get("loop_overhead_us"),
                                        "build_s": result.get("build_s")}
    return out


def step(text: str) -> None:
    """Say what the cell is doing within its phase (the parent shows it; no limit depends on it)."""
    emit(PHASE_MARKER, {"step": text})


def form_evaluation(spec: dict):
    """Formation: the method's (10.9) and the four functions (what ``--timeout`` bounds); with ``regressor`` (and an
    open tree) the method's regressor on the same backend and its base set, for ``base_regressor``."""
    robot = get_robot(spec["robot"]).numeric()
    method, backend = get_method(spec["method"]), get_backend(spec["backend"])   # one instance: the same symbols
    formed = method.form(robot, backend)
    terms = evaluation_terms(formed)
    out = {"dof": robot.dof, "floating": robot.floating, "formation_s": formed.seconds, "terms_s": terms.seconds}
    if spec.get("regressor") and not robot.constraints:
        step("forming the regressor and its base parameters")
        base = study(robot, spec["method"], spec["backend"]).base
        routed = method.form(robot, backend, target="regressor")
        terms = with_base_regressor(terms, regressor_terms(routed), base.base)
        out.update(regressor_s=routed.seconds, base_parameters=base.count, base=list(base.base))
    return robot, formed, terms, out


def check_and_time(spec: dict, robot, formed, terms) -> dict:
    """Steps 1-4 of the module docstring; ``{"rows": […]}`` per function and build, or a failure."""
    start = time.perf_counter()
    folder = Path(spec["folder"]) / "code" / spec["robot"].replace(":", "_").replace("/", "_") / \
        f"{spec['method']}-{spec['backend']}"
    q, qd, qdd = _states(robot, spec["states"])
    failed = [c for c in reduction.float_structure(formed, q[:3]) if not c.ok]
    if failed:
        return {"status": "failed", "check": f"not form (10.9): {failed[0].name}: {failed[0].detail}"}
    b = formed.backend
    ops = {}
    for name in terms.names:
        ops[name] = dag.count_operations(b.graph(terms.functions[name].expressions))[1]
    limit = spec.get("max_ops", DEFAULT_MAX_OPS)
    over = {name: count for name, count in ops.items() if count > limit}
    if over:
        name = max(over, key=over.get)
        return {"status": "skipped",
                "check": f"not generated: {name} has {over[name]:,} operations after CSE, over --max-ops "
                         f"{limit:,} (the largest function a cell compiles; "
                         + ", ".join(f"{n} {c:,}" for n, c in ops.items()) + ")"}
    folder.mkdir(parents=True, exist_ok=True)
    step("writing the C and NumPy code")
    c_code, py_code = generate(terms, "c"), generate(terms, "python")
    generate_s = c_code.seconds + py_code.seconds
    build.write(c_code, folder)
    build.write(py_code, folder)
    step("compiling the C code (" + ", ".join(timing.BUILDS) + ")")
    builds = timing.compile_builds(folder / f"{c_code.prefix}.c", c_code.prefix, folder)
    step("checking the code against Pinocchio")
    module = build.load_python(folder / f"{c_code.prefix}.py")
    base = tuple(spec["base"]) if spec.get("base") is not None else None
    reference = build.check_reference(robot, base=base)
    checks = {name: build.check(robot, build.Library(b_.library, c_code.prefix), reference=reference, base=base)
              for name, b_ in builds.items()}
    checks["numpy"] = build.check(robot, build.python_evaluator(module), reference=reference, base=base)
    bad = [f"{name}: {failure}" for name, result in checks.items() for failure in result.failures()]
    common = {"generate_s": generate_s, "printer": f"C: {c_code.printer}; NumPy: {py_code.printer}",
              "code_folder": str(folder)}
    if bad:
        return {"status": "failed", "check": bad[0], **common}
    states_path = folder / "states.bin"
    timing.write_states(states_path, q, qd, qdd)
    step("timing the code (waiting for the folder's timing lock first)")
    with _TimingLock(Path(spec["folder"])):
        timed = {name: timing.time_c(b_, states_path, spec["budget_s"]) for name, b_ in builds.items()}
        timed["numpy"] = timing.time_numpy(module, q, qd, qdd, spec["budget_s"])
    states_path.unlink()
    rows = []
    for build_name, result in timed.items():
        compiled = builds.get(build_name)
        for name in terms.names:
            rows.append({
                "function": name, "build": build_name, **result[name], "batch_states": result["batch_states"],
                "loop_overhead_us": (result.get("loop_overhead") or {}).get("batch_us"),
                "compile_s": compiled.compile_s if compiled else None,
                "object_bytes": compiled.object_bytes if compiled else None,
                "flags": " ".join(compiled.flags) if compiled else None,
                "code_bytes": (c_code if compiled else py_code).function_bytes[name],
                "ops_after_cse": ops[name], "check_max_rel": checks[build_name].differences[name],
            })
    return {"status": "ok", "rows": rows, **common, "check_s": time.perf_counter() - start}


def run_evaluation(spec: dict) -> dict:
    """The ``evaluate`` job (:mod:`eombench.benchmarks.runner.evaluation`): formation, then code, check, timing."""
    begin_formation()
    robot, formed, terms, out = form_evaluation(spec)
    out["peak_rss_mb"] = peak_rss_mb()
    emit(PHASE_MARKER, {"phase": "check", "formed": out})
    return {**out, **check_and_time({**spec, "base": out.get("base")}, robot, formed, terms)}


def run_pinocchio_job(spec: dict) -> dict:
    """The ``evaluate-pinocchio`` job: :func:`run_pinocchio`, its timing bounded as a formation."""
    begin_formation()
    return {**run_pinocchio(spec), "status": "ok"}


__all__ = ["STATE_SEED", "check_and_time", "form_evaluation", "run_evaluation", "run_pinocchio", "run_pinocchio_job"]
