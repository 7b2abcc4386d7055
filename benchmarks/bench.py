"""The formation benchmark: cells, each in a fresh process, with limits; a durable store; summaries.

A *cell* is ``(robot, method, backend, repetition)``; ``method`` is one of the
derivation methods or a peer (``sympy_kane``, ``sympy_lagrange``, on sympy
only).  Cells are grouped: the repetitions of one ``(robot, method, backend)``
in ``bench``, the sizes ``N`` of one ``(method, backend)`` in ``scale``.  The
cells of a group run one after the other; once one is killed for time or
memory, the rest of its group is recorded as ``skipped`` (a larger chain or
another repetition would only be killed again).  Groups run side by side on
``jobs`` workers: threads of this process (``--jobs``), or a dask.distributed
cluster (``--dask ADDRESS``) through its ``concurrent.futures`` executor.
Either way a worker only starts the cell's process
(``python -m eombench.benchmarks.cell``) and watches it: wall-clock limit
(the whole process: start-up, formation, canonical form and check), resident
memory limit (polled with psutil), and the process dies with its parent.

The parent alone writes the store (:mod:`eombench.benchmarks.store`), one row
as each cell finishes.  Before the cells, the *reference* (``newton_euler`` on
``sympy``) is formed once per robot; a cell is ``equivalent`` when its
residuals reduce to form (10.9) and its ``a``, ``Γ^s``, ``Q`` — read off its
residuals and, for the methods, its own canonical form — equal the
reference's at the check states within ``tol`` (relative, see
:func:`~eombench.benchmarks.compare.relative_difference`).  The check is in
float64 for every backend (CasADi has no exact numbers); ``eombench verify``
is the exact one.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Callable, Iterable

import numpy as np

from .store import Store

REFERENCE = ("newton_euler", "sympy")
STATUSES = ("ok", "timeout", "memory", "error", "skipped")
KILLED = ("timeout", "memory")
DEFAULT_TOL = 1e-8
REFERENCE_TIMEOUT = 600.0   # the reference is formed once per robot, whatever the cells' limit


@dataclass(frozen=True)
class Cell:
    robot: str
    method: str
    backend: str
    repetition: int = 0

    @property
    def key(self) -> tuple:
        return (self.robot, self.method, self.backend, self.repetition)

    def label(self) -> str:
        return f"{self.robot} · {self.method} · {self.backend} · #{self.repetition}"


@dataclass
class Plan:
    """What a command runs: groups of cells (each group in order) and where the rows go."""

    kind: str                       # "bench" | "scale"
    groups: list[list[Cell]]
    timeout: float
    memory_mb: float
    tol: float = DEFAULT_TOL
    force: bool = False
    run_id: str = field(default_factory=lambda: datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ-")
                        + uuid.uuid4().hex[:6])

    @property
    def cells(self) -> list[Cell]:
        return [c for g in self.groups for c in g]

    @property
    def robots(self) -> list[str]:
        return list(dict.fromkeys(c.robot for c in self.cells))


# ---------------------------------------------------------------------------
# One cell in its own process
# ---------------------------------------------------------------------------


def execute(spec: dict, timeout: float, memory_mb: float) -> dict:
    """Run ``python -m eombench.benchmarks.cell`` on ``spec`` under the limits; the child's result
    (or ``timeout``/``memory``/``error``) with ``wall_s``.  Runs on any worker: threads or dask."""
    import psutil

    from .cell import RESULT_MARKER

    start = time.perf_counter()
    spec = {**spec, "parent": os.getpid()}
    proc = subprocess.Popen([sys.executable, "-m", "eombench.benchmarks.cell"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdin.write(json.dumps(spec))
    proc.stdin.close()
    stdout_chunks: list[str] = []
    stderr_chunks: list[str] = []
    readers = [_drain(proc.stdout, stdout_chunks), _drain(proc.stderr, stderr_chunks)]
    watched = psutil.Process(proc.pid)
    killed, peak = None, 0.0
    while proc.poll() is None:
        elapsed = time.perf_counter() - start
        if elapsed > timeout:
            killed = "timeout"
        else:
            try:
                rss = watched.memory_info().rss / 2 ** 20
                peak = max(peak, rss)
                if rss > memory_mb:
                    killed = "memory"
            except psutil.Error:
                pass
        if killed:
            proc.kill()
            break
        time.sleep(0.05)
    proc.wait()
    for r in readers:
        r.join()
    wall = time.perf_counter() - start
    if killed == "timeout":
        return {"status": "timeout", "wall_s": wall,
                "error": f"killed after the time limit of {timeout:g} s (whole cell: start-up, formation, "
                         "canonical form, check)"}
    if killed == "memory":
        return {"status": "memory", "wall_s": wall, "peak_rss_mb": peak,
                "error": f"killed at {peak:.0f} MB resident, over the memory limit of {memory_mb:g} MB"}
    text = "".join(stdout_chunks)
    for line in reversed(text.splitlines()):
        if line.startswith(RESULT_MARKER):
            result = json.loads(line[len(RESULT_MARKER):])
            result["wall_s"] = wall
            return result
    err = "".join(stderr_chunks).strip().splitlines()
    return {"status": "error", "wall_s": wall,
            "error": f"the cell's process ended with exit code {proc.returncode} and no result"
                     + (f": {err[-1]}" if err else "")}


def _drain(stream, chunks: list):
    import threading

    thread = threading.Thread(target=lambda: chunks.extend(iter(lambda: stream.read(65536), "")), daemon=True)
    thread.start()
    return thread


# ---------------------------------------------------------------------------
# Equivalence with the reference
# ---------------------------------------------------------------------------


def compare_values(values: dict, reference: dict) -> tuple[float, str]:
    """Largest relative difference of ``a``, ``Γ^s``, ``Q`` (each scaled by its own size) and the
    entry where it is largest."""
    from .compare import relative_difference

    worst, where = 0.0, ""
    for name in ("a", "gamma", "Q"):
        x, y = np.asarray(values[name], dtype=float), np.asarray(reference[name], dtype=float)
        if x.shape != y.shape:
            return float("inf"), f"{name} has shape {x.shape}, the reference {y.shape}"
        d = relative_difference(x, y)
        if d > worst:
            worst = d
            k = np.unravel_index(int(np.argmax(np.abs(x - y))), x.shape)
            label = {"a": "a", "gamma": "Γ", "Q": "Q"}[name]
            where = (f"{label}[{','.join(map(str, k[1:]))}] at state {k[0]}: {x[k]:.17g}, "
                     f"reference {y[k]:.17g}")
    return worst, where


def engine_terms(values: dict, qd) -> dict:
    """``M``, ``h = C q̇`` and ``g`` at each state of a cell's values (:meth:`Canonical.engine_terms`)."""
    from .reduction import Canonical

    return Canonical(a=values["a"], gamma=values["gamma"], Q=values["Q"]).engine_terms(qd)


FINGERPRINT_SEED = 11


def fingerprint(values: dict, qd) -> list[float]:
    """A short projection of a result, the same for every cell of a robot, to compare any two cells
    (reports' method × method matrix): at each state ``a·w``, ``h(q̇)`` and ``Q``."""
    terms = engine_terms(values, qd)
    n = terms["g"].shape[1]
    w = np.random.default_rng(FINGERPRINT_SEED).uniform(0.5, 1.5, n)
    return np.concatenate([terms["M"] @ w, terms["h"], -terms["g"]], axis=1).ravel().tolist()


def versus_engines(values: dict, reference: dict) -> dict:
    """``vs_<engine>``: largest relative difference of ``M``, ``h``, ``g`` from each engine."""
    from .compare import relative_difference

    if not reference.get("engines"):
        return {}
    ours = engine_terms(values, reference["qd"])
    return {f"vs_{name}": max(relative_difference(ours[k], np.asarray(theirs[k], dtype=float)) for k in ("M", "h", "g"))
            for name, theirs in reference["engines"].items()}


def judge(result: dict, reference: dict | None, tol: float) -> dict:
    """The row's check fields: ``equivalent``, ``max_rel_error``, ``check`` (what failed, by entry),
    and beside them ``vs_<engine>`` and the ``fingerprint`` (not part of the verdict)."""
    if result.get("status") != "ok":
        return {"equivalent": None, "max_rel_error": None, "check": ""}
    extra = {}
    values = result.get("values", {}).get("residuals")
    if values is not None and reference is not None and reference.get("status") == "ok" and "qd" in reference:
        extra = {**versus_engines(values, reference), "fingerprint": fingerprint(values, reference["qd"])}
    return {**_verdict(result, reference, tol), **extra}


def _verdict(result: dict, reference: dict | None, tol: float) -> dict:
    if not result.get("reduced", False):
        return {"equivalent": False, "max_rel_error": None,
                "check": f"does not reduce to form (10.9): {result.get('check', '')}"}
    if reference is None or reference.get("status") != "ok":
        why = reference.get("error", "") if reference else ""
        return {"equivalent": None, "max_rel_error": None,
                "check": f"no reference ({REFERENCE[0]} on {REFERENCE[1]}) to compare with{': ' + why if why else ''}"}
    worst, check = 0.0, ""
    for source, values in result.get("values", {}).items():
        d, where = compare_values(values, reference["values"])
        if d > worst:
            worst, check = d, f"{'its canonical form' if source == 'canonical' else 'its residuals'}: {where}"
    ok = worst <= tol
    return {"equivalent": bool(ok), "max_rel_error": worst,
            "check": "" if ok else f"differs from the reference by {worst:.3g} > tol {tol:g}; {check}"}


# ---------------------------------------------------------------------------
# Running a plan
# ---------------------------------------------------------------------------


ROW_FIELDS = ("source_hash", "dof", "equations_s", "canonical_s", "peak_rss_mb", "wall_s", "ops_before_cse", "ops_after_cse",
              "ops_equations_before_cse", "ops_equations_after_cse", "ops_a_after_cse", "ops_gamma_after_cse",
              "ops_Q_after_cse", "error")


def make_row(plan: Plan, cell: Cell, result: dict, verdict: dict, dof: int, source_hash: str = "") -> dict:
    row = {"robot": cell.robot, "method": cell.method, "backend": cell.backend, "repetition": cell.repetition,
           "kind": plan.kind, "status": result.get("status", "error"), "run_id": plan.run_id,
           "timeout_s": plan.timeout, "memory_limit_mb": plan.memory_mb, "tol": plan.tol,
           "peer": cell.method.startswith("sympy_")}
    for name in ROW_FIELDS:
        row[name] = result.get(name)
    row["source_hash"] = row["source_hash"] or source_hash
    row["dof"] = row["dof"] if row["dof"] is not None else dof
    row.update(verdict)
    row["finished"] = result.get("finished") or datetime.now(timezone.utc).isoformat(timespec="seconds")
    row.update(result.get("environment") or _parent_environment())
    return row


_ENVIRONMENT: dict | None = None


def _parent_environment() -> dict:
    """For rows the parent writes itself (killed or skipped cells)."""
    global _ENVIRONMENT
    if _ENVIRONMENT is None:
        from .cell import environment

        _ENVIRONMENT = environment()
    return _ENVIRONMENT


class Runner:
    """Runs a :class:`Plan` on an executor, writing each row as it finishes."""

    def __init__(self, plan: Plan, store: Store, executor: cf.Executor, jobs: int,
                 progress: Callable[[str, dict], None] | None = None):
        self.plan, self.store, self.executor, self.jobs = plan, store, executor, max(1, jobs)
        self.progress = progress or (lambda event, info: None)
        self.references: dict[str, dict] = {}
        self.source_hashes: dict[str, str] = {}
        self.dofs: dict[str, int] = {}

    def _spec(self, cell: Cell, kind: str = "cell") -> dict:
        return {"kind": kind, "robot": cell.robot, "method": cell.method, "backend": cell.backend,
                "repetition": cell.repetition}

    def _submit(self, cell: Cell, kind: str = "cell") -> cf.Future:
        timeout = self.plan.timeout if kind == "cell" else max(self.plan.timeout, REFERENCE_TIMEOUT)
        return self.executor.submit(execute, self._spec(cell, kind), timeout, self.plan.memory_mb)

    def _ensure_references(self, robots: Iterable[str]) -> None:
        folder = self.store.folder / "references"
        folder.mkdir(exist_ok=True)
        todo = {}
        for robot in robots:
            path = folder / (robot.replace(":", "_").replace("/", "_") + ".json")
            if path.exists():
                try:
                    self.references[robot] = json.loads(path.read_text())
                    continue
                except json.JSONDecodeError:
                    pass
            todo[robot] = path
        futures = {self._submit(Cell(robot, *REFERENCE), "reference"): (robot, path) for robot, path in todo.items()}
        for future in cf.as_completed(futures):
            robot, path = futures[future]
            result = future.result()
            self.references[robot] = result
            if result.get("status") == "ok":
                tmp = path.with_suffix(".tmp")
                tmp.write_text(json.dumps(result))
                os.replace(tmp, path)
            self.progress("reference", {"robot": robot, "result": result})

    def run(self) -> list[dict]:
        """Run every missing cell; return the rows written by this run."""
        done = {} if self.plan.force else self.store.done()
        from .cell import source_hash

        self.source_hashes = current = {m: source_hash(m) for m in dict.fromkeys(c.method for c in self.plan.cells)}
        stale = {k for k, r in done.items() if r.get("source_hash") and r["source_hash"] != current.get(k[1])}
        done = {k: r for k, r in done.items() if k not in stale}
        groups = [list(g) for g in self.plan.groups]
        total = sum(len(g) for g in groups)
        written: list[dict] = []
        already = 0
        pending: list[list[Cell]] = []
        for g in groups:
            # Cells the store has are not run again; a group whose stored cell was killed stays stopped.
            rest, stopped = [], None
            for cell in g:
                row = done.get(cell.key)
                if row is not None:
                    already += 1
                    if row.get("status") in KILLED:
                        stopped = row
                elif stopped is not None:
                    written.append(self._skip(cell, stopped))
                else:
                    rest.append(cell)
            if rest:
                pending.append(rest)
        self.progress("start", {"total": total, "already": already + len(written), "run_id": self.plan.run_id,
                                "stale": len(stale & {c.key for c in self.plan.cells})})
        needed = list(dict.fromkeys(c.robot for g in pending for c in g))
        if needed:
            self._ensure_references(needed)
        running: dict[cf.Future, tuple[Cell, int]] = {}
        while running or any(pending):
            busy = {gi for _, gi in running.values()}
            for gi, g in enumerate(pending):
                if len(running) >= self.jobs:
                    break
                if gi not in busy and g:
                    cell = g[0]
                    running[self._submit(cell)] = (cell, gi)
                    busy.add(gi)
                    self.progress("started", {"cell": cell})
            if not running:
                break
            finished, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
            for future in finished:
                cell, gi = running.pop(future)
                try:
                    result = future.result()
                except Exception as error:  # noqa: BLE001 - a worker that failed (e.g. a lost dask worker)
                    result = {"status": "error", "error": f"the worker failed: {type(error).__name__}: {error}"}
                reference = self.references.get(cell.robot)
                verdict = judge(result, reference, self.plan.tol)
                row = make_row(self.plan, cell, result, verdict, self._dof(cell.robot),
                               self.source_hashes.get(cell.method, ""))
                self.store.append(row)
                written.append(row)
                self.progress("finished", {"cell": cell, "row": row})
                group = pending[gi]
                group.pop(0)
                if row["status"] in KILLED:
                    while group:
                        written.append(self._skip(group.pop(0), row))
        return written

    def _dof(self, robot: str) -> int | None:
        if robot not in self.dofs:
            from eombench.robots.catalogue import get_robot

            self.dofs[robot] = get_robot(robot).dof
        return self.dofs[robot]

    def _skip(self, cell: Cell, cause: dict) -> dict:
        row = make_row(self.plan, cell, {"status": "skipped",
                                         "error": f"not run: {cause['robot']} · {cause['method']} · {cause['backend']} "
                                                  f"#{cause['repetition']} was killed ({cause['status']}) earlier in "
                                                  "its group"},
                       {"equivalent": None, "max_rel_error": None, "check": ""}, self._dof(cell.robot),
                       self.source_hashes.get(cell.method, ""))
        self.store.append(row)
        self.progress("finished", {"cell": cell, "row": row})
        return row


# ---------------------------------------------------------------------------
# Plans
# ---------------------------------------------------------------------------


def bench_plan(robots: list[str], methods: list[str], backends: list[str], repeat: int, **options) -> Plan:
    """Groups = the repetitions of each (robot, method, backend); peers only on sympy."""
    groups = []
    for robot in robots:
        for method in methods:
            for backend in _backends_of(method, backends):
                groups.append([Cell(robot, method, backend, r) for r in range(repeat)])
    return Plan("bench", groups, **options)


def scale_plan(family: str, sizes: list[int], methods: list[str], backends: list[str], repeat: int = 1,
               **options) -> Plan:
    """Groups = the sizes (ascending) of each (method, backend), repetitions inside."""
    groups = []
    for method in methods:
        for backend in _backends_of(method, backends):
            groups.append([Cell(f"{family}:{n}", method, backend, r) for n in sorted(sizes) for r in range(repeat)])
    return Plan("scale", groups, **options)


def _backends_of(method: str, backends: list[str]) -> list[str]:
    from .peers import PEERS

    if method in PEERS:
        return [b for b in backends if b in PEERS[method].backends]
    return list(backends)


# ---------------------------------------------------------------------------
# Summaries (pandas)
# ---------------------------------------------------------------------------


def latest(frame):
    """The newest row of each cell."""
    return frame.sort_values("finished", kind="stable").groupby(["robot", "method", "backend", "repetition"],
                                                                as_index=False).tail(1)


def summary(frame):
    """One row per (robot, method, backend): status, medians over the repetitions, counts, check."""
    import pandas as pd

    frame = latest(frame)
    rows = []
    for (robot, method, backend), g in frame.groupby(["robot", "method", "backend"], sort=False):
        ok = g[g.status == "ok"]
        statuses = g.status.value_counts().to_dict()
        status = "ok" if statuses.get("ok", 0) == len(g) else ", ".join(f"{k} {v}" for k, v in statuses.items())
        rows.append({
            "robot": robot, "dof": int(g.dof.dropna().iloc[0]) if g.dof.notna().any() else None,
            "method": method, "backend": backend, "status": status, "runs": len(ok),
            "equations_s": ok.equations_s.median() if len(ok) else float("nan"),
            "canonical_s": ok.canonical_s.median() if len(ok) else float("nan"),
            "canonical_s_spread": (ok.canonical_s.max() - ok.canonical_s.min()) if len(ok) > 1 else float("nan"),
            "peak_rss_mb": ok.peak_rss_mb.median() if len(ok) else float("nan"),
            "ops_before_cse": ok.ops_before_cse.median() if len(ok) else float("nan"),
            "ops_after_cse": ok.ops_after_cse.median() if len(ok) else float("nan"),
            "ops_equations_after_cse": ok.ops_equations_after_cse.median() if len(ok) else float("nan"),
            "equivalent": (bool(ok.equivalent.fillna(False).astype(bool).all()) if len(ok) else None),
            "max_rel_error": ok.max_rel_error.max() if len(ok) else float("nan"),
            "error": next((e for e in g.error if isinstance(e, str) and e), ""),
        })
    return pd.DataFrame(rows)


def formation_seconds(frame):
    """The time rows are ranked by: the full canonical form, or for a peer its ``M`` and forcing."""
    return frame["canonical_s"].where(frame["canonical_s"].notna(), frame["equations_s"])


def fit_exponent(n: Iterable[float], y: Iterable[float], n_min: int = 3) -> float:
    """Least-squares ``k`` of ``y ≈ c N^k`` over the points with ``N ≥ n_min`` (NaN with fewer than 3)."""
    n, y = np.asarray(list(n), dtype=float), np.asarray(list(y), dtype=float)
    keep = (n >= n_min) & np.isfinite(y) & (y > 0)
    if keep.sum() < 3:
        return float("nan")
    return float(np.polyfit(np.log(n[keep]), np.log(y[keep]), 1)[0])


def scale_summary(frame, n_min: int = 3):
    """One row per (method, backend): largest N formed, time there, fitted exponents, how it stopped."""
    import pandas as pd

    frame = latest(frame)
    table = summary(frame)
    rows = []
    for (method, backend), g in table.groupby(["method", "backend"], sort=False):
        ok = g[g.status == "ok"].sort_values("dof")
        seconds = formation_seconds(ok)
        stop = g[g.status != "ok"].sort_values("dof")
        first_bad = stop.iloc[0] if len(stop) else None
        rows.append({
            "method": method, "backend": backend,
            "n_max": int(ok.dof.max()) if len(ok) else None,
            "seconds_at_n_max": float(seconds.iloc[-1]) if len(ok) else float("nan"),
            "slowest_cell_s": float(seconds.max()) if len(ok) else float("nan"),
            "time_exponent": fit_exponent(ok.dof, seconds, n_min),
            "size_exponent": fit_exponent(ok.dof, ok.ops_after_cse if ok.ops_after_cse.notna().any()
                                          else ok.ops_equations_after_cse, n_min),
            "equivalent": bool(ok.equivalent.all()) if len(ok) else None,
            "stopped": (f"{first_bad.status.split(' ')[0]} at N = {int(first_bad.dof)}"
                        if first_bad is not None and first_bad.dof == first_bad.dof else ""),
        })
    return pd.DataFrame(rows)


__all__ = ["Cell", "Plan", "REFERENCE", "Runner", "bench_plan", "compare_values", "execute", "fit_exponent",
           "judge", "latest", "scale_plan", "scale_summary", "summary"]
