"""The formation benchmark: cells, each in a fresh process, with limits; a durable store; summaries.

A *cell* is ``(robot, method, backend, repetition, target)``; ``method`` is one of
the derivation methods or a peer (:mod:`eombench.benchmarks.peers`, each on its own
backend), ``target`` what is formed and timed (:mod:`eombench.benchmarks.results.schema`:
``canonical``, ``mhg``, ``tau``).  Cells are grouped: the repetitions of one
``(robot, method, backend, target)`` in ``bench``, the sizes ``N`` of one
``(method, backend, target)`` in ``scale``.  The
cells of a group run one after the other; once one is killed for time or
memory, the rest of its group is recorded as ``skipped`` (a larger chain or
another repetition would only be killed again).  In ``scale`` a group also stops
before a cell that would be killed: when the power law through its sizes from
half the last one on (:func:`predicted_formation`) puts the next size's formation over the time
limit, the rest is ``skipped`` with that prediction, and the limit is not spent
on a cell whose end is known; and after a size whose check ran past its own limit
(the harness's work, not the method's: said so in the rows and the summary).  Groups run side by side on
``jobs`` workers: threads of this process (``--jobs``), or a dask.distributed
cluster (``--dask ADDRESS``) through its ``concurrent.futures`` executor.
Either way a worker only starts the cell's process
(``python -m eombench.benchmarks.runner.cell``, or forked by a fork server:
:mod:`~eombench.benchmarks.runner.supervisor`) and watches it: wall-clock limits
(start-up, formation, check), the memory limit — the resident size polled
with psutil, and a hard limit the cell arms in itself as its formation begins
(:func:`~eombench.benchmarks.runner.child.arm_memory_limit`), so that a block taken
between two polls is refused, not granted — and the process dies with its
parent.  A peer's row for a target it has no route to (no peer forms ``Γ``) is written
by the parent as ``not applicable`` without a process; once a cell is ``not applicable``
or ``unavailable``, the rest of its group is too.  A cell process killed from outside (a user's ``kill -9``, the
kernel's out-of-memory killer) is a row that names the signal; the run goes
on.

The parent alone writes the store (:mod:`eombench.benchmarks.results.store`), one row
as each cell finishes.  Before the cells, the *reference* of each (robot, target)
is formed once: for ``canonical`` ``newton_euler`` on ``sympy``, for ``mhg`` and
``tau`` Pinocchio's ``M``, ``h``, ``g`` (and ``τ``) at seeded states.  A cell is
``equivalent`` when its residuals reduce to form (10.9) and the target's terms —
``a``, ``Γ^s``, ``Q`` read off its residuals and its own canonical form; its ``M``,
``h``, ``g``; its ``τ`` — equal the reference's at the check states within ``tol``
(relative, see :func:`~eombench.benchmarks.harness.compare.relative_difference`).  The check is in
float64 for every backend (CasADi has no exact numbers); ``eombench verify``
is the exact one.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from eombench.benchmarks.harness.verdict import DEFAULT_TOL, REFERENCE, judge
from eombench.benchmarks.peers import NOT_APPLICABLE, PEERS
from eombench.benchmarks.results.schema import CHECK_STOPPED, KILLED, PREDICTED, REFUSED, ROW_FIELDS, SECONDS, TERMS
from eombench.benchmarks.results.store import Store, write_atomically
from eombench.benchmarks.runner.protocol import DEFAULT_CHECK_TIMEOUT
from eombench.benchmarks.runner.provenance import environment, source_hash
from eombench.benchmarks.runner.supervisor import cells_end_with_the_run, execute
from eombench.methods.backends import BACKENDS
from eombench.robots.catalogue import get_robot

REFERENCE_TIMEOUT = 600.0   # the reference is formed once per robot, whatever the cells' limit


@dataclass(frozen=True)
class Cell:
    robot: str
    method: str
    backend: str
    repetition: int = 0
    target: str = "canonical"       # what is formed and timed: eombench.benchmarks.results.schema.TARGETS

    @property
    def key(self) -> tuple:
        return (self.robot, self.method, self.backend, self.repetition, self.target)

    def label(self) -> str:
        return f"{self.robot} · {self.method} · {self.backend} · #{self.repetition} · {self.target}"


@dataclass
class Plan:
    """What a command runs: groups of cells (each group in order) and where the rows go."""

    kind: str                       # "bench" | "scale"
    groups: list[list[Cell]]
    timeout: float                  # the formation of one cell
    memory_mb: float
    tol: float = DEFAULT_TOL
    force: bool = False
    check_timeout: float = DEFAULT_CHECK_TIMEOUT   # the check and counting of one cell
    floor: bool = True              # each cell's floor (benchmarks/runner/floor_cell.py), in a process of its own
    run_id: str = field(default_factory=lambda: datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ-")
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


# ---------------------------------------------------------------------------
# Equivalence with the reference
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Running a plan
# ---------------------------------------------------------------------------


def make_row(plan: Plan, cell: Cell, result: dict, verdict: dict, dof: int, source_hash: str = "") -> dict:
    row = {"robot": cell.robot, "method": cell.method, "backend": cell.backend, "repetition": cell.repetition,
           "target": cell.target, "kind": plan.kind, "status": result.get("status", "error"), "run_id": plan.run_id,
           "timeout_s": plan.timeout, "check_timeout_s": plan.check_timeout, "memory_limit_mb": plan.memory_mb,
           "tol": plan.tol, "peer": is_peer(cell.method)}
    for name in ROW_FIELDS:
        row[name] = result.get(name)
    row["source_hash"] = row["source_hash"] or source_hash
    row["dof"] = row["dof"] if row["dof"] is not None else dof
    if row["terms"] is None:                           # a row says what its target forms, even if it did not
        row["terms"] = TERMS[cell.target]
    row.update(verdict)
    row["finished"] = result.get("finished") or datetime.now(UTC).isoformat(timespec="seconds")
    row.update(result.get("environment") or parent_environment())
    return row


ENVIRONMENT_OF_PARENT: dict | None = None


def parent_environment() -> dict:
    """For rows the parent writes itself (killed or skipped cells)."""
    global ENVIRONMENT_OF_PARENT
    if ENVIRONMENT_OF_PARENT is None:
        ENVIRONMENT_OF_PARENT = environment()
    return ENVIRONMENT_OF_PARENT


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
                "repetition": cell.repetition, "target": cell.target, "floor": self.plan.floor}

    def _submit(self, cell: Cell, kind: str = "cell") -> cf.Future:
        if kind == "cell":
            return self.executor.submit(execute, self._spec(cell, kind), self.plan.timeout, self.plan.memory_mb,
                                        self.plan.check_timeout)
        return self.executor.submit(execute, self._spec(cell, kind), max(self.plan.timeout, REFERENCE_TIMEOUT),
                                    self.plan.memory_mb)

    def _ensure_references(self, needed: Iterable[tuple[str, str]]) -> None:
        """The reference of every ``(robot, target)``, formed once and kept in ``DIR/references/``."""
        folder = self.store.folder / "references"
        folder.mkdir(exist_ok=True)
        todo = {}
        for robot, target in needed:
            name = robot.replace(":", "_").replace("/", "_") + ("" if target == "canonical" else f".{target}")
            path = folder / (name + ".json")
            if path.exists():
                try:
                    self.references[robot, target] = json.loads(path.read_text())
                    continue
                except json.JSONDecodeError:
                    pass
            todo[robot, target] = path
        futures = {self._submit(Cell(robot, *REFERENCE, target=target), "reference"): (robot, target, path)
                   for (robot, target), path in todo.items()}
        for future in cf.as_completed(futures):
            robot, target, path = futures[future]
            result = future.result()
            self.references[robot, target] = result
            if result.get("status") == "ok":
                write_atomically(path, json.dumps(result))
            self.progress("reference", {"robot": robot, "target": target, "result": result})

    def run(self) -> list[dict]:
        """Run every missing cell; return the rows written by this run.  A row the store cannot take
        (:class:`~eombench.benchmarks.results.store.StoreWriteError`: a full disk) ends the run at once: the
        cells still running are stopped, those not started never start, and the error is raised."""
        running: dict[cf.Future, tuple[Cell, int]] = {}
        with cells_end_with_the_run(running):
            return self._run(running)

    def _run(self, running: dict) -> list[dict]:
        done = {} if self.plan.force else self.store.done()

        self.source_hashes = current = {m: source_hash(m) for m in dict.fromkeys(c.method for c in self.plan.cells)}
        stale = {k for k, r in done.items() if r.get("source_hash") and r["source_hash"] != current.get(k[1])}
        done = {k: r for k, r in done.items() if k not in stale}
        groups = [list(g) for g in self.plan.groups]
        total = sum(len(g) for g in groups)
        written: list[dict] = []
        already = 0
        pending: list[list[Cell]] = []
        history: list[list[tuple[int, float]]] = []       # (N, formation s) of each pending group's formed cells
        for g in groups:
            # Cells the store has are not run again; a group whose stored cell was killed (or refused) stays
            # stopped.  A peer with no route to the target is refused here, without a process.
            rest, stopped = [], self._refused_statically(g[0])
            for cell in g:
                row = done.get(cell.key)
                if row is not None:
                    already += 1
                    if row.get("status") in KILLED + REFUSED:
                        stopped = row
                elif stopped is not None:
                    written.append(self._skip(cell, stopped))
                else:
                    rest.append(cell)
            if rest:
                pending.append(rest)
                history.append([p for p in (formation_point(done.get(c.key)) for c in g) if p is not None])
        # "already": cells the store held before this run; "refused": rows this run has just written without a
        # process (a peer with no route to the target, the rest of a group stopped in the store) — not a resume
        self.progress("start", {"total": total, "already": already, "refused": len(written), "run_id": self.plan.run_id,
                                "stale": len(stale & {c.key for c in self.plan.cells}),
                                "repaired": self.store.repaired})
        needed = list(dict.fromkeys((c.robot, c.target) for g in pending for c in g))
        if needed:
            self._ensure_references(needed)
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
                reference = self.references.get((cell.robot, cell.target))
                verdict = judge(result, reference, self.plan.tol)
                row = make_row(self.plan, cell, result, verdict, self._dof(cell.robot),
                               self.source_hashes.get(cell.method, ""))
                self.store.append(row)
                written.append(row)
                self.progress("finished", {"cell": cell, "row": row})
                group = pending[gi]
                group.pop(0)
                if row["status"] in KILLED + REFUSED:
                    while group:
                        written.append(self._skip(group.pop(0), row))
                elif self.plan.kind == "scale" and row["status"] == "ok" and group:
                    cause = self._check_stopped(row) or self._prediction(history[gi], row, group[0])
                    while cause and group:
                        written.append(self._skip(group.pop(0), cause))
        return written

    def _dof(self, robot: str) -> int | None:
        if robot not in self.dofs:
            self.dofs[robot] = get_robot(robot).dof
        return self.dofs[robot]

    def _refused_statically(self, cell: Cell) -> dict | None:
        """The cause row of a peer that has no route to the cell's target (known without its tool), else ``None``."""

        peer = PEERS.get(cell.method)
        reason = peer.static_reason(cell.target) if peer is not None else None
        if reason is None:
            return None
        return {"status": NOT_APPLICABLE, "error": f"{cell.method} cannot form {TERMS[cell.target]}: {reason}"}

    def _prediction(self, history: list[tuple[int, float]], row: dict, following: Cell) -> dict | None:
        """Record ``row`` in its group's ``history``; the cause of skipping the rest of the group if the formation
        of ``following`` (a larger size) is predicted over the time limit (:func:`predicted_formation`), else None."""
        point = formation_point(row)
        if point is None:
            return None
        history.append(point)
        seconds = point[1]
        n = self._dof(following.robot)
        guess = predicted_formation(history, n) if n and n > row["dof"] else None
        if guess is None or seconds < PREDICTION_FLOOR * self.plan.timeout or guess[0] <= self.plan.timeout:
            return None
        predicted, k, sizes = guess
        return {"status": "stopped",
                "error": f"{PREDICTED} = {n} was predicted at {predicted:.3g} s, over the limit of "
                         f"{self.plan.timeout:g} s (N^{k:.2f} through N = {_sizes_text(sizes)}: "
                         f"{seconds:.3g} s at N = {row['dof']})"}

    def _check_stopped(self, row: dict) -> dict | None:
        """The cause of skipping the rest of a ``scale`` group whose check (the harness's own work) ran past its
        limit at this size, else ``None``: a larger size's check would only run past it again."""
        if row.get("check_status") not in KILLED:
            return None
        point = formation_point(row)
        formed = f": N = {row['dof']} formed in {point[1]:.3g} s" if point else ""
        limit = (f"its time limit of {self.plan.check_timeout:g} s" if row["check_status"] == "timeout"
                 else f"the memory limit of {self.plan.memory_mb:g} MB")
        return {"status": "stopped",
                "error": f"{CHECK_STOPPED} = {row['dof']} ran past {limit} (the harness's limit, not the "
                         f"formation's{formed})"}

    def _skip(self, cell: Cell, cause: dict) -> dict:
        """The row of a cell not run: ``skipped`` after a cell of its group was killed, or with the cause of a
        ``stopped`` series (:meth:`_prediction`, :meth:`_check_stopped`), or the same refusal (``not applicable``,
        ``unavailable``) as the cell that was refused."""
        if cause["status"] in REFUSED:
            result = {"status": cause["status"], "error": cause.get("error") or ""}
        elif cause["status"] == "stopped":
            result = {"status": "skipped", "error": cause["error"]}
        else:
            result = {"status": "skipped",
                      "error": f"not run: {cause['robot']} · {cause['method']} · {cause['backend']} "
                               f"#{cause['repetition']} was killed ({cause['status']}) earlier in its group"}
        row = make_row(self.plan, cell, result,
                       {"check_status": "skipped", "equivalent": None, "max_rel_error": None, "check": ""},
                       self._dof(cell.robot), self.source_hashes.get(cell.method, ""))
        self.store.append(row)
        self.progress("finished", {"cell": cell, "row": row})
        return row


# ---------------------------------------------------------------------------
# Predicting the formation time of the next size
# ---------------------------------------------------------------------------

PREDICTION_POINTS = 3
"""Sizes of a ``scale`` group the prediction of the next one is fitted on, at least: those from half the last size
on (sizes close together, as 48, 49, 50, leave the slope to the timing noise: N^31 was fitted there once), and
never fewer than the last three."""

PREDICTION_FLOOR = 0.1
"""The prediction stops a group only once its last formation took this share of the time limit at least:
below it the small times are noise and no extrapolation is trusted."""


def _sizes_text(sizes: list[int]) -> str:
    """``5, 6, 7`` — or ``26..50 (25 sizes)`` for more than four."""
    return ", ".join(map(str, sizes)) if len(sizes) <= 4 else f"{sizes[0]}..{sizes[-1]} ({len(sizes)} sizes)"


def formation_point(row: dict | None) -> tuple[int, float] | None:
    """``(N, seconds)`` of a formed row — the time the ``--timeout`` limit is compared with: the equations and the
    target's terms —, or ``None`` for a row that did not form (or none)."""
    if row is None or row.get("status") != "ok" or not row.get("dof"):
        return None
    value = row.get(SECONDS.get(row.get("target", "canonical"), "canonical_s"))
    return (row["dof"], float(value)) if isinstance(value, (int, float)) and value > 0 else None


def predicted_formation(history: list[tuple[int, float]], n: int) -> tuple[float, float, list[int]] | None:
    """The formation time at size ``n`` extrapolated from ``history`` (``(N, seconds)`` of the group's formed cells):
    the least-squares power law ``t = c N^k`` in log-log through its sizes from half the last one on, and at least
    its last :data:`PREDICTION_POINTS` (each size its median).  ``(seconds, k, sizes)``, or ``None`` with fewer
    sizes or ``N`` below 2."""
    by_size: dict[int, list[float]] = {}
    for size, seconds in history:
        by_size.setdefault(size, []).append(seconds)
    formed = sorted(size for size in by_size if size >= 2)
    sizes = [size for size in formed if 2 * size >= formed[-1]] if formed else []
    sizes = sizes if len(sizes) >= PREDICTION_POINTS else formed[-PREDICTION_POINTS:]
    if len(sizes) < PREDICTION_POINTS:
        return None
    x = [math.log(size) for size in sizes]
    y = [math.log(sorted(by_size[size])[len(by_size[size]) // 2]) for size in sizes]
    mx, my = sum(x) / len(x), sum(y) / len(y)
    k = sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)
    return math.exp(my + k * (math.log(n) - mx)), k, sizes


# ---------------------------------------------------------------------------
# Plans
# ---------------------------------------------------------------------------


def bench_plan(robots: list[str], methods: list[str], backends: list[str], repeat: int,
               target: str | list[str] = "canonical", peer_backends: dict | None = None, **options) -> Plan:
    """Groups = the repetitions of each (robot, target, method, backend); peers on their own backends only, and on
    ``peer_backends[peer]`` besides (the engine of a peer named without it)."""
    groups = []
    for robot in robots:
        for t in _targets(target):
            for method in methods:
                for backend in _backends_of(method, backends, peer_backends):
                    groups.append([Cell(robot, method, backend, r, t) for r in range(repeat)])
    return Plan("bench", groups, **options)


def scale_plan(family: str, sizes: list[int], methods: list[str], backends: list[str], repeat: int = 1,
               target: str | list[str] = "canonical", peer_backends: dict | None = None, **options) -> Plan:
    """Groups = the sizes (ascending) of each (target, method, backend), repetitions inside (``peer_backends`` as in
    :func:`bench_plan`)."""
    groups = []
    for t in _targets(target):
        for method in methods:
            for backend in _backends_of(method, backends, peer_backends):
                groups.append([Cell(f"{family}:{n}", method, backend, r, t) for n in sorted(sizes)
                               for r in range(repeat)])
    return Plan("scale", groups, **options)


def _targets(target: str | list[str]) -> list[str]:
    return [target] if isinstance(target, str) else list(target)


def _backends_of(method: str, backends: list[str], peer_backends: dict | None = None) -> list[str]:
    """The backends of ``backends`` that ``method`` runs on: a peer its own (and ``peer_backends[method]``), a method
    eombench's."""

    if method in PEERS:
        return list(dict.fromkeys([b for b in backends if b in PEERS[method].backends]
                                  + (peer_backends or {}).get(method, [])))
    return [b for b in backends if b in BACKENDS]


def is_peer(method: str) -> bool:
    return method in PEERS


# ---------------------------------------------------------------------------
# Summaries (pandas)
# ---------------------------------------------------------------------------


__all__ = ["Cell", "Plan", "REFERENCE_TIMEOUT", "Runner", "bench_plan", "is_peer", "make_row", "scale_plan"]
