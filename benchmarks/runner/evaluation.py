"""The evaluation benchmark: what the formed equations cost to evaluate, beside Pinocchio.

A cell is ``(robot, method, backend)``; it runs in a fresh process
(``python -m eombench.benchmarks.runner.cell``, limits as in ``bench``):

*Formation* (``--timeout``): the method forms (10.9) on the backend (``formation_s``) and the four
functions are read off it (:mod:`~eombench.benchmarks.codegen.terms`, ``terms_s``).

*Check and timing* (``--check-timeout``; the harness's and the compiler's work, timed apart):

1. the residuals pass the float reduction to form (10.9) (the same check as ``bench``);
2. the backend's printers write the C file and the NumPy module (``generate_s``);
3. each build of :data:`~eombench.benchmarks.codegen.timing.BUILDS` is compiled (``compile_s``, the
   object's ``object_bytes``), loaded, and all four functions are compared with Pinocchio at seeded
   states (``check_max_rel`` ≤ 1e-12); so is the NumPy module.  A difference fails the cell and
   names the function and the build;
4. under the folder's timing lock (no two timings at once), each build is timed by the C driver
   over ``BATCH_STATES`` seeded states, and the NumPy module likewise.

Before its cells, each robot's Pinocchio is timed on the same states in a process of its own: the
C++ program (:mod:`~eombench.benchmarks.codegen.pinocchio_cpp`) and from Python.  Every row of a cell
carries the Pinocchio C++ time of its function in the same run (``pinocchio_us``) and the ratio
``ratio = batch_us / pinocchio_us`` (below 1: the generated code is faster).

A floating robot (:attr:`~eombench.robots.model.Robot.floating`): the generated functions take the
robot's Euler coordinates (``n`` entries), Pinocchio's its free flyer's (``nq = n + 1``, a unit
quaternion).  The check compares values through the velocity map ``T`` (Pinocchio's brought to the
robot's coordinates, all four functions, ``C`` entry by entry: the mapped ``C`` is the Christoffel
matrix of the Euler coordinates); the timing times each side's own function on its own coordinates
at the same configurations and motions (:mod:`~eombench.benchmarks.codegen.pinocchio_cpp`).  Every
row whose child reported it says ``floating`` (true or false); a floating robot's rows say how they
compare in ``comparison`` (:data:`~eombench.benchmarks.codegen.pinocchio_cpp.FLOATING_NOTE`), and
Pinocchio's rows carry its model's ``nq`` and ``nv``.

Rows (``DIR/evaluation.jsonl``, the store of :mod:`~eombench.benchmarks.results.store`): one per
``(robot, method, backend, function, build)``, ``build`` ∈ ``O2``, ``O3-native``, ``numpy``; Pinocchio's
rows have ``method`` ``pinocchio``, ``backend`` ``c++`` (build ``O3-native``) or ``python``.  A cell
that ends without timings (error, time or memory limit, failed check) is one row with ``function``
and ``build`` ``*``.
"""

from __future__ import annotations

import concurrent.futures as cf
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from eombench.benchmarks.codegen.pinocchio_cpp import FLOATING_NOTE
from eombench.benchmarks.codegen.pinocchio_cpp import FUNCTIONS as PIN_NAMES
from eombench.benchmarks.codegen.pinocchio_cpp import REGRESSOR as PIN_REGRESSOR
from eombench.benchmarks.results.analysis import complete_cells, family_size
from eombench.benchmarks.results.schema import (
    EVALUATION_FILENAME,
    EVALUATION_KEY,
    KILLED,
    PINOCCHIO,
    PINOCCHIO_BACKENDS,
)
from eombench.benchmarks.results.store import Store
from eombench.benchmarks.runner.bench import parent_environment
from eombench.benchmarks.runner.protocol import DEFAULT_MAX_OPS
from eombench.benchmarks.runner.supervisor import cells_end_with_the_run, execute


def row_key(row: dict) -> tuple:
    return tuple(row.get(k) for k in EVALUATION_KEY)


def open_store(folder) -> Store:
    return Store(folder, EVALUATION_FILENAME, row_key)


def floating_fields(floating: bool | None) -> dict:
    """What a row says of a floating base: ``floating``, and for a floating robot how its values are compared and
    its functions timed (``comparison``); nothing where the child did not say (it ended before it loaded the
    robot)."""
    if floating is None:
        return {}
    return {"floating": bool(floating), **({"comparison": FLOATING_NOTE} if floating else {})}


@dataclass(frozen=True)
class EvalCell:
    robot: str
    method: str
    backend: str

    def label(self) -> str:
        return f"{self.robot} · {self.method} · {self.backend}"


@dataclass
class EvalPlan:
    robots: list[str]
    methods: list[str]
    backends: list[str]
    timeout: float
    check_timeout: float
    memory_mb: float
    states: int
    budget_s: float
    force: bool = False
    max_ops: int = DEFAULT_MAX_OPS
    """``--max-ops``: a cell whose largest function has more operations after CSE is not generated
    (:data:`~eombench.benchmarks.runner.protocol.DEFAULT_MAX_OPS`)."""
    regressor: bool = False
    """``--regressor``: the cells generate, check and time ``base_regressor`` too (Y_b of the base parameters)."""
    run_id: str = field(default_factory=lambda: datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ-")
                        + uuid.uuid4().hex[:6])

    @property
    def cells(self) -> list[EvalCell]:
        return [EvalCell(r, m, b) for r in self.robots for m in self.methods for b in self.backends]


# ---------------------------------------------------------------------------
# In the cell's process
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# In the parent
# ---------------------------------------------------------------------------


class EvalRunner:
    """Runs an :class:`EvalPlan`: Pinocchio per robot, then the cells; each row written as it comes."""

    def __init__(self, plan: EvalPlan, store: Store, jobs: int = 1,
                 progress: Callable[[str, dict], None] | None = None):
        self.plan, self.store, self.jobs = plan, store, max(1, jobs)
        self.progress = progress or (lambda event, info: None)
        self.pinocchio: dict[tuple[str, str], dict] = {}

    def _spec(self, **fields) -> dict:
        return {"folder": str(self.store.folder), "states": self.plan.states, "budget_s": self.plan.budget_s,
                "max_ops": self.plan.max_ops, "regressor": self.plan.regressor, **fields}

    def _base(self, robot: str, method: str, backend: str, dof) -> dict:
        return {"robot": robot, "method": method, "backend": backend, "dof": dof, "kind": "evaluate",
                "run_id": self.plan.run_id, "timeout_s": self.plan.timeout, "check_timeout_s": self.plan.check_timeout,
                "memory_limit_mb": self.plan.memory_mb, "max_ops": self.plan.max_ops, **parent_environment(),
                "finished": datetime.now(UTC).isoformat(timespec="seconds")}

    def _record(self, rows: list[dict]) -> list[dict]:
        """The rows of one cell (or of Pinocchio on one robot), in one append: each says how many
        rows its cell wrote (``cell_rows``), so a cell torn by a crash is known and run again."""
        rows = [{**row, "cell_rows": len(rows)} for row in rows]
        self.store.append_many(rows)
        return rows

    def _time_pinocchio(self, robot: str) -> list[dict]:
        """Pinocchio's rows of ``robot``, measured in this run (the cells' ratios are to these)."""

        self.progress("pinocchio-start", {"robot": robot})
        result = execute(self._spec(kind="evaluate-pinocchio", robot=robot, method=PINOCCHIO, backend="c++"),
                         max(self.plan.timeout, 1800.0), self.plan.memory_mb, self.plan.check_timeout,
                         on_event=lambda event: self.progress("pinocchio-step", {"robot": robot, "event": event}))
        rows = []
        backends = result.get("backends") or {b: {"status": result.get("status", "error"), "error": result.get("error")}
                                              for b in PINOCCHIO_BACKENDS}
        for backend, measured in backends.items():
            base = self._base(robot, PINOCCHIO, backend, result.get("dof"))
            base.update(floating_fields(result.get("floating")), pinocchio_version=result.get("pinocchio_version"))
            if measured.get("status") != "ok":
                rows.append({**base, "function": "*", "build": "*", "status": "error", "error": measured.get("error")})
                continue
            names = {**PIN_NAMES, **PIN_REGRESSOR}
            for name in [f for f in names if f in measured["functions"]]:
                rows.append({**base, "function": name, "build": PINOCCHIO_BACKENDS[backend], "status": "ok",
                             "pinocchio_function": names[name], "nq": result.get("nq"), "nv": result.get("nv"),
                             **measured["functions"][name],
                             "loop_overhead_us": measured.get("loop_overhead_us"),
                             "compile_s": measured.get("build_s")})
        rows = self._record(rows)
        for row in rows:
            if row["method"] == PINOCCHIO and row.get("backend") == "c++" and row["status"] == "ok":
                self.pinocchio[robot, row["function"]] = row
        self.progress("pinocchio", {"robot": robot, "rows": rows})
        return rows

    def _cell_rows(self, cell: EvalCell, result: dict) -> list[dict]:
        base = self._base(cell.robot, cell.method, cell.backend, result.get("dof"))
        for name in ("formation_s", "terms_s", "generate_s", "check_s", "printer", "code_folder", "peak_rss_mb",
                     "check_peak_rss_mb", "wall_s", "source_hash"):
            base[name] = result.get(name)
        base.update(result.get("environment") or {})
        base.update(floating_fields(result.get("floating")))
        if result.get("status") != "ok" or not result.get("rows"):
            status = result.get("status") if result.get("status") not in (None, "ok") else "error"
            message = result.get("check") or result.get("error") or result.get("check_error") or "no timings"
            if result.get("check_status") in ("timeout", "memory"):
                status = result["check_status"]
                limit = (f"the time limit of {self.plan.check_timeout:g} s (--check-timeout)" if status == "timeout"
                         else f"the memory limit of {self.plan.memory_mb:g} MB (--memory; "
                              f"{result.get('check_peak_rss_mb') or float('nan'):.0f} MB resident, the cell and its "
                              "compilers)")
                message = (f"the code, its compiles, check and timing ran past {limit}; the formation had "
                           f"finished in {result.get('formation_s', float('nan')):.3g} s")
            return self._record([{**base, "function": "*", "build": "*", "status": status, "error": message}])
        rows = []
        for part in result["rows"]:
            pin = self.pinocchio.get((cell.robot, part["function"]))
            reference = pin.get("batch_us") if pin else None
            single = pin.get("single_us") if pin else None
            rows.append({**base, **part, "status": "ok", "pinocchio_us": reference, "pinocchio_single_us": single,
                         "ratio": part["batch_us"] / reference if reference else None,
                         "single_ratio": part["single_us"] / single if single else None})
        return self._record(rows)

    def run(self) -> list[dict]:
        """Pinocchio for each robot with cells to run, then the cells, ``jobs`` at a time.  ``progress`` hears, as they
        happen: ``start``; per robot ``pinocchio-start``, ``pinocchio-step`` (what its process is doing) and
        ``pinocchio``; per cell ``started`` (its number, of how many, how many left), ``step`` (each phase and step of
        its process: formation, check, compiling, timing) and ``finished``.  Once a
        ``(method, backend)`` is killed (time, memory) on ``chain:N``, its larger chains are recorded as
        skipped: they would only be killed again."""

        running: dict[cf.Future, EvalCell] = {}
        with cf.ThreadPoolExecutor(self.jobs, thread_name_prefix="eombench-evaluate") as pool, \
                cells_end_with_the_run(running):                    # the cells stopped before the pool waits
            return self._run(running, pool)

    def _run(self, running: dict, pool: cf.ThreadPoolExecutor) -> list[dict]:
        done_cells = set() if self.plan.force else complete_cells(self.store.rows())
        written: list[dict] = []
        todo = [c for c in self.plan.cells if (c.robot, c.method, c.backend) not in done_cells]
        self.progress("start", {"total": len(self.plan.cells), "already": len(self.plan.cells) - len(todo),
                                "run_id": self.plan.run_id, "repaired": self.store.repaired})
        for robot in dict.fromkeys(c.robot for c in todo):
            written += self._time_pinocchio(robot)
        killed: dict[tuple[str, str, str], tuple[int, str]] = {}       # (family, method, backend) -> (N, status)
        count, started = len(todo), 0
        while todo or running:
            while todo and len(running) < self.jobs:
                cell = todo.pop(0)
                family, size = family_size(cell.robot)
                stop = killed.get((family, cell.method, cell.backend)) if family else None
                if stop is not None and size > stop[0]:
                    rows = self._record([{**self._base(cell.robot, cell.method, cell.backend, size),
                                          "function": "*", "build": "*", "status": "skipped",
                                          "error": f"not run: {family}:{stop[0]} was killed ({stop[1]}) before"}])
                    written += rows
                    self.progress("finished", {"cell": cell, "rows": rows})
                    continue
                spec = self._spec(kind="evaluate", robot=cell.robot, method=cell.method, backend=cell.backend)
                started += 1
                where = {"cell": cell, "number": started, "of": count, "left": count - started}
                self.progress("started", where)
                running[pool.submit(execute, spec, self.plan.timeout, self.plan.memory_mb, self.plan.check_timeout,
                                    on_event=lambda event, where=where: self.progress("step", {**where,
                                                                                               "event": event}))] = cell
            if not running:
                break
            finished, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
            for future in finished:
                cell = running.pop(future)
                try:
                    result = future.result()
                except Exception as error:  # noqa: BLE001 - a worker that failed is a row that says so
                    result = {"status": "error", "error": f"the worker failed: {type(error).__name__}: {error}"}
                rows = self._cell_rows(cell, result)
                written += rows
                family, size = family_size(cell.robot)
                if family and rows[0]["status"] in KILLED:
                    key = (family, cell.method, cell.backend)
                    killed[key] = min(killed.get(key, (size, "")), (size, rows[0]["status"]))
                self.progress("finished", {"cell": cell, "rows": rows})
        return written


# ---------------------------------------------------------------------------
# Summaries
# ---------------------------------------------------------------------------


__all__ = ["EvalCell", "EvalPlan", "EvalRunner", "floating_fields", "open_store", "row_key"]
