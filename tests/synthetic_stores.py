"""Stores made for a purpose: rows written through the real schema (every field of ``ROW_FIELDS``) and the real
store (:class:`~eombench.benchmarks.results.store.Store`), with the times, counts and verdicts a test chooses —
for the findings and the papers' formats, which must say what the rows say and nothing the rows do not."""

from __future__ import annotations

from pathlib import Path

from eombench.benchmarks.results.schema import EVALUATION_FILENAME, EVALUATION_KEY, ROW_FIELDS, SECONDS, TERMS
from eombench.benchmarks.results.store import Store

FINISHED = "2026-01-02T03:04:05+00:00"
ENVIRONMENT = {"python": "3.11.7", "platform": "Linux", "cpu": "Test CPU", "cpus": 2, "host": "testhost",
               "eombench_version": "0.1.0", "sympy_version": "1.14", "symengine_version": "0.16",
               "casadi_version": "3.8", "numpy_version": "2.4", "commit": "abcdef0123456789"}
PEERS = {"sympy_kane", "sympy_lagrange", "drake_symbolic", "urdf2casadi", "adam_casadi", "rtb_sympy"}


def row(robot: str, method: str, backend: str, target: str = "mhg", seconds: float | None = 0.01, *,
        repetition: int = 0, dof: int = 2, status: str = "ok", ops: float | None = None, check: str = "",
        equivalent: bool | None = True, kind: str = "bench", **more) -> dict:
    """One row of a ``bench``/``scale`` cell as the runner writes it: ``seconds`` is the time of the target's terms
    (its :data:`~eombench.benchmarks.results.schema.SECONDS` column), ``ops`` the operations after CSE of them."""
    out = {"robot": robot, "method": method, "backend": backend, "repetition": repetition, "target": target,
           "kind": kind, "status": status, "run_id": "synthetic-run", "timeout_s": 60.0, "check_timeout_s": 30.0,
           "memory_limit_mb": 8000.0, "tol": 1e-8, "peer": method in PEERS}
    out.update({name: None for name in ROW_FIELDS})
    out.update({"dof": dof, "terms": TERMS[target], "source_hash": "0123456789ab"})
    formed = status == "ok"
    if formed and seconds is not None:
        out[SECONDS[target]] = seconds
        out["equations_s"] = seconds if target == "tau" else seconds / 2
    if formed and ops is not None:
        out["ops_equations_after_cse" if target == "tau" else "ops_after_cse"] = ops
    out.update({"check_status": ("ok" if equivalent else "failed") if formed and equivalent is not None else
                ("skipped" if not formed else "timeout"),
                "equivalent": equivalent if formed else None, "check": check, "check_s": 0.01 if formed else None,
                "vs_pinocchio": 1e-15 if formed else None, "vs_mujoco": 2e-15 if formed else None,
                "vs_pybullet": 3e-15 if formed else None, "finished": FINISHED, **ENVIRONMENT})
    out.update(more)
    return out


def write(folder: Path, rows: list[dict]) -> Path:
    """``rows`` appended to the store of ``folder`` (created), as a run appends them."""
    with Store(folder) as store:
        for r in rows:
            store.append(r)
    return folder


def evaluation_row(robot: str, method: str, backend: str, function: str, build: str, batch_us: float, *,
                   pinocchio_us: float | None = None, dof: int = 6, ops: int | None = None) -> dict:
    """One row of an ``evaluate`` cell (``method`` ``pinocchio`` for Pinocchio's own, backend ``c++``/``python``)."""
    ratio = batch_us / pinocchio_us if pinocchio_us else None
    return {"robot": robot, "dof": dof, "method": method, "backend": backend, "function": function, "build": build,
            "status": "ok", "error": None, "batch_us": batch_us, "single_us": batch_us * 1.1, "batch_states": 10000,
            "pinocchio_us": pinocchio_us, "ratio": ratio, "ops_after_cse": ops, "compile_s": 0.5,
            "object_bytes": 10000, "loop_overhead_us": 0.001, "check_max_rel": 1e-15, "flags": "-O2",
            "pinocchio_version": "4.1.0", "run_id": "synthetic-evaluation", "finished": FINISHED, "cell_rows": 1,
            **ENVIRONMENT}


def write_evaluation(folder: Path, rows: list[dict]) -> Path:
    with Store(folder, EVALUATION_FILENAME, key=lambda r: tuple(r[k] for k in EVALUATION_KEY)) as store:
        for r in rows:
            store.append(r)
    return folder
