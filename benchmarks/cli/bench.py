"""Verbs of the formation benchmark: ``bench`` and ``scale``."""

from __future__ import annotations

import concurrent.futures as cf
import functools
import math
import os
import re
import time
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from eombench.benchmarks.cli.common import JsonOption, make_folder, print_json, stdout_console, writable_folder
from eombench.benchmarks.engines.base import available_memory
from eombench.benchmarks.harness.verdict import reference_differences, reference_name
from eombench.benchmarks.peers import PEER_ENGINES, PEERS, default_peers
from eombench.benchmarks.results.analysis import formation_seconds, peer_comparison, scale_summary, summary
from eombench.benchmarks.results.analysis import normalized as _normalized
from eombench.benchmarks.results.schema import (
    CELL_COLUMNS,
    DEFAULT_BENCH_TARGETS,
    REFUSED,
    TERMS,
    TITLES,
    parse_targets,
)
from eombench.benchmarks.results.store import FILENAME as STORE_FILE
from eombench.benchmarks.results.store import Store, load
from eombench.benchmarks.runner.bench import Runner, bench_plan, is_peer, scale_plan
from eombench.benchmarks.runner.protocol import DEFAULT_CHECK_TIMEOUT
from eombench.errors import InputError
from eombench.methods.backends import BACKENDS
from eombench.methods.registry import method_names
from eombench.robots.catalogue import get_robot, robot_files_header, short_names
from eombench.robots.chains import MAX_CHAIN_DOF

DEFAULT_OUT = "results"
MAX_CELLS = 100_000
"""The most cells one ``bench`` or ``scale`` runs (each is a fresh process of a second or more: 100,000 cells are
more than a day); a larger plan is refused before it is built."""
MIN_MEMORY_MB = 64
"""Below this resident-memory limit every cell is killed before it forms anything: Python with numpy, sympy and
eombench's cell takes about this much to start."""


def _names(text: str | None, option: str, known: list[str], default: list[str]) -> list[str]:
    if text is None:
        return default
    names = list(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    if not names:
        raise InputError(f"{option} is empty; give names separated by commas (known: {', '.join(known)})")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"{option}: unknown name{'s' if len(unknown) > 1 else ''} "
                               f"{', '.join(repr(u) for u in unknown)}; known: {', '.join(known)}")
    return names


def _methods(text: str | None) -> list[str]:
    known = method_names() + list(PEERS)
    return _names(text, "--methods", known, method_names() + default_peers())


def _backends(text: str | None) -> list[str]:
    known = list(BACKENDS) + list(PEER_ENGINES)
    return _names(text, "--backends", known, known)


def _robots(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise InputError("--robots is empty; give robots separated by commas, e.g. planar_2r,iiwa")
    for name in names:
        get_robot(name)       # a ModelError names the robot and the known ones (exit 2)
    return list(dict.fromkeys(names))


_RANGE = re.compile(r"^\s*(\d+)\s*(?:\.\.\s*(\d+)\s*(?::\s*(\d+)\s*)?)?$")


def parse_sizes(text: str, largest: int | None = None, family: str = "chain") -> list[int]:
    """``1..30``, ``1..30:2`` (step), ``5``, or a comma list of these, e.g. ``1..10,15,20``.

    With ``largest``, a size beyond ``1..largest`` (the range of ``family``) is refused before any range
    is expanded, so ``1..99999999999`` costs nothing."""
    valid = f"; give sizes with 1 <= N <= {largest}" if largest is not None else ""
    ranges = []
    for part in text.split(","):
        m = _RANGE.match(part)
        if not m:
            raise InputError(f"--n {text!r} does not parse; give a range A..B (e.g. 1..30), A..B:STEP, "
                                   "or numbers separated by commas (e.g. 2,4,8)"
                                   + (f", with 1 <= N <= {largest}" if largest is not None else ""))
        low = int(m.group(1))
        high = int(m.group(2)) if m.group(2) else low
        step = int(m.group(3)) if m.group(3) else 1
        if high < low or step < 1 or (low < 1 and largest is None):
            raise InputError(f"--n {text!r}: a range A..B needs 1 <= A <= B and a step of at least 1{valid}")
        if largest is not None and not 1 <= low <= high <= largest:
            raise InputError(f"--n {text!r}: N = {low if low < 1 else high} is out of range for the {family} "
                                   f"family{valid}")
        ranges.append(range(low, high + 1, step))
    return sorted({size for r in ranges for size in r})


def _positive(value: float, option: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{option} must be a positive number, got {value:g}")


def _memory(memory: float) -> None:
    _positive(memory, "--memory")
    if memory < MIN_MEMORY_MB:
        raise InputError(f"--memory {memory:g} MB is less than a cell takes to start (about {MIN_MEMORY_MB} MB: "
                               f"Python, numpy, sympy and eombench); give --memory >= {MIN_MEMORY_MB}")


def _jobs(jobs: int | None, local: bool = True) -> None:
    """``--jobs`` is at least 1 and, for cells on this machine, no more cell processes than its memory
    holds at their smallest (:data:`MIN_MEMORY_MB` each); under ``--dask`` the cluster's workers hold them."""
    if jobs is None:
        return
    if jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}")

    if local and (available := available_memory()) is not None and jobs * MIN_MEMORY_MB * 2**20 > available:
        most = max(1, available // (MIN_MEMORY_MB * 2**20))
        raise InputError(f"--jobs {jobs} would run up to {jobs:,} cell processes at once, each of at least "
                               f"{MIN_MEMORY_MB} MB, and {available / 1e9:.1f} GB of memory are available; "
                               f"give --jobs <= {most:,}")


def _runs_on(method: str) -> list[str]:
    """The backends ``method`` runs on: a peer its own, a method eombench's."""

    return list(PEERS[method].backends) if method in PEERS else list(BACKENDS)


def _peer_engines(methods: list[str], backends: list[str], methods_text: str | None) -> tuple[dict, list[str]]:
    """The engine of each peer named in ``--methods`` that none of ``backends`` is (a user who names a peer wants it
    run, and it runs on its own engine only) — ``{peer: [engine]}``, for that peer alone, not for the methods — and
    one sentence per engine so added."""
    if methods_text is None:
        return {}, []
    added, notes = {}, []
    for method in methods:
        if method in PEERS and not any(b in _runs_on(method) for b in backends):
            engine = _runs_on(method)[0]
            added[method] = [engine]
            notes.append(f"--backends: added {engine} for the peer {method}, which runs on it only")
    return added, notes


def _check_plan(units: int, unit: str, methods: list[str], backends: list[str], repeat: int,
                methods_text: str | None, backends_text: str | None, targets: int = 1,
                peer_backends: dict | None = None) -> None:
    """The plan has cells, each named method a backend to run on, each named backend a method, and not
    more than :data:`MAX_CELLS` cells; checked from the counts alone, before the plan is built."""
    pairs = {m: [b for b in backends if b in _runs_on(m)] + (peer_backends or {}).get(m, []) for m in methods}
    if methods_text is not None:
        for method, chosen in pairs.items():
            if not chosen:
                raise InputError(f"--methods {method}: it runs on {', '.join(_runs_on(method))} only, and "
                                       f"--backends gives {', '.join(backends)}; add one of its backends to "
                                       f"--backends or leave {method} out")
    if backends_text is not None:
        for backend in backends:
            if not any(backend in chosen for chosen in pairs.values()):
                peers = "".join(f" ({m} runs on {', '.join(_runs_on(m))} only: its engine is added for it)"
                                for m in methods if m in (peer_backends or {}))
                raise InputError(f"--backends {backend}: none of --methods {','.join(methods)} runs on it{peers}; "
                                 f"add a method that does or leave {backend} out")
    per_repeat = units * targets * sum(len(chosen) for chosen in pairs.values())
    if not per_repeat:
        raise InputError(f"no method of --methods {','.join(methods)} runs on --backends "
                               f"{','.join(backends)}, so there is nothing to run; give methods and backends "
                               "that go together (see 'eombench methods')")
    if per_repeat * repeat > MAX_CELLS:
        plural = "s" if units != 1 else ""
        raise InputError(f"the run would have {per_repeat * repeat:,} cells ({units} {unit}{plural} × "
                               f"{targets} target{'s' if targets != 1 else ''} × {per_repeat // units // targets} "
                               f"method-backend pairs × {repeat:,} repetitions), more than the "
                               f"{MAX_CELLS:,} one command runs; give --repeat <= {max(1, MAX_CELLS // per_repeat):,} "
                               f"or fewer {unit}s, methods or backends")


def _dask_address(dask: str | None) -> None:
    if dask is not None and not dask.strip():
        raise InputError("--dask is empty; give the address of a running scheduler, e.g. tcp://host:8786, "
                               "or leave --dask out to run the cells here")


class _Executor:
    """Threads of this process, or the concurrent.futures executor of a dask.distributed client."""

    def __init__(self, jobs: int | None, dask: str | None):
        self.client = None
        if dask:
            try:
                from distributed import Client  # dask.distributed: 0.36 s, only with --dask

                self.client = Client(dask, timeout="5s")
            except (OSError, TimeoutError, ValueError) as error:
                raise InputError(f"--dask {dask}: cannot reach the dask scheduler ({error}); "
                                       "give the address of a running scheduler, e.g. tcp://host:8786") from None
            self.executor = self.client.get_executor(pure=False)
            self.jobs = jobs or max(1, sum(self.client.nthreads().values()))
        else:
            self.jobs = jobs or (os.cpu_count() or 1)
            self.executor = cf.ThreadPoolExecutor(self.jobs, thread_name_prefix="eombench-cell")

    def close(self) -> None:
        self.executor.shutdown(wait=True)
        if self.client is not None:
            self.client.close()


class _Progress:
    """Rich progress on stderr: cells done / total, the running cells, elapsed time; a robot file by its name
    (``names``: :func:`~eombench.robots.catalogue.short_names`)."""

    def __init__(self, quiet: bool, names: dict[str, str] | None = None):
        self.names = names or {}
        self.console = Console(stderr=True)
        self.quiet = quiet or not self.console.is_terminal
        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), console=self.console, disable=self.quiet)
        self.task = None
        self.running: list[str] = []
        self.start = time.perf_counter()

    def __enter__(self):
        self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        self.progress.__exit__(*exc)

    def _label(self, cell) -> str:
        return f"{self.names.get(cell.robot, cell.robot)} · {cell.method} · {cell.backend} · #{cell.repetition} · " \
               f"{cell.target}"

    def _describe(self) -> str:
        return "running " + "; ".join(self.running) if self.running else "waiting"

    def __call__(self, event: str, info: dict) -> None:
        if event == "start":
            self.task = self.progress.add_task("starting", total=info["total"],
                                               completed=info["already"] + info.get("refused", 0))
            for text in info.get("repaired", ()):
                self._line(text)
            if info["already"]:
                self._line(f"resuming: {info['already']} of {info['total']} cells are in the store already")
            if info.get("stale"):
                self._line(f"{info['stale']} cells in the store were formed by other code (their source hash "
                           "differs) and run again")
        elif event == "reference":
            r = info["result"]
            text = (f"reference ({reference_name(info['target'])}) for {self.names.get(info['robot'], info['robot'])}: "
                    f"{r.get('status')}")
            if r.get("status") == "ok":
                differences = reference_differences(r)
                text += "; largest relative difference from " + ", ".join(
                    f"{k[3:]} {v:.1e}" for k, v in differences.items())
                text += "".join(f"; {k} unavailable: {v}" for k, v in r.get("engine_errors", {}).items())
            else:
                text += f" ({r.get('error')})"
            self._line(text)
        elif event == "started":
            self.running.append(self._label(info["cell"]))
            self.progress.update(self.task, description=self._describe())
        elif event == "finished":
            label = self._label(info["cell"])
            if label in self.running:
                self.running.remove(label)
            row = info["row"]
            if self.task is None:                # rows written before the run starts (refused, or after a kill)
                return                           # are counted in its "already" and "refused"
            self.progress.update(self.task, advance=1, description=self._describe())
            if self.quiet:
                seconds = row.get("canonical_s") if row.get("canonical_s") is not None else row.get("equations_s")
                extra = f"{seconds:.3g} s" if seconds is not None else (row.get("error") or "")
                if row.get("check_s") is not None:
                    extra += f"; check {row.get('check_status')} {row['check_s']:.3g} s"
                self._line(f"[{time.perf_counter() - self.start:7.1f} s] {label}: {row['status']} {extra}")

    def line(self, text: str) -> None:
        """One line on stderr, above the live display."""
        self.console.print(escape(text), highlight=False)

    _line = line


def _check_and_run(make_plan, units, unit: str, methods: str | None, backends: str | None, repeat: int,
                   target: str, out: str, jobs: int | None, dask: str | None, quiet: bool, **limits):
    """The checks ``bench`` and ``scale`` share, after their own, then the plan and its run.

    ``units()`` gives the robots (or sizes) once the options before them have passed; the plan is
    ``make_plan(units, methods, backends, repeat, target, **limits)``, built after the last check."""

    target = _target(target)
    folder = writable_folder(out, store=STORE_FILE)
    _dask_address(dask)
    method_list, backend_list = _methods(methods), _backends(backends)
    peer_backends, notes = _peer_engines(method_list, backend_list, methods)
    unit_list = units()
    _check_plan(len(unit_list), unit, method_list, backend_list, repeat, methods, backends, len(target),
                peer_backends)
    executor = _Executor(jobs, dask)             # an unreachable --dask is refused here
    try:
        make_folder(folder)                      # the last check, before the plan
        plan = make_plan(unit_list, method_list, backend_list, repeat, target, peer_backends=peer_backends, **limits)
        return (*_run(plan, out, executor, quiet, notes), notes)
    finally:
        executor.close()


def _run(plan, out: str, executor: _Executor, quiet: bool, notes: list[str] = ()):
    names = short_names(plan.robots)
    with Store(out) as store:
        with _Progress(quiet, names) as progress:
            for line in robot_files_header(plan.robots, names) + list(notes):
                progress.line(line)
            written = Runner(plan, store, executor.executor, executor.jobs, progress).run()
        frame = load(store.path)

    keys = {c.key for c in plan.cells}
    frame = _normalized(frame)
    frame = frame[[k in keys for k in zip(*(frame[c] for c in CELL_COLUMNS))]]
    return frame, written, store.path


def _failures(written: list[dict], strict_peers: bool = False) -> tuple[list[str], list[str]]:
    """``(failures, peer failures)``: the rows that fail the run — eombench's own methods and checks, and the
    peers' with ``strict_peers`` — and the peers' that do not (their rows and a line in the summary)."""
    out, peers = [], []
    for r in written:
        where = f"{r['robot']} · {r['method']} · {r['backend']} · #{r['repetition']} · {r.get('target', 'canonical')}"
        if r["status"] == "error":
            line = f"{where}: error: {r.get('error')}"
        elif r.get("equivalent") is False:
            line = f"{where}: not equivalent: {r.get('check')}"
        elif r.get("check_status") == "error":
            line = f"{where}: the check failed with an error: {r.get('check')}"
        else:
            continue
        (out if strict_peers or not r.get("peer") else peers).append(line)
    return out, peers


def _fmt(x, spec=".3g", none="–") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    if spec == "d":                 # a count in a column pandas made float (a row without it holds NaN)
        x = int(x)
    return format(x, spec)


def _ops(x) -> str:
    return _fmt(x, ",.0f")


def _verdict(value) -> str:
    return {True: "[green]yes[/green]", False: "[red]NO[/red]"}.get(value, "–")


def _reason(error) -> str:
    """A refusal's reason without the peer's name before it (``"X cannot form …: why"`` -> ``why``), so that
    the peers refused for one reason share a line."""
    text = str(error or "")
    return text.split(": ", 1)[1] if " cannot " in text.split(": ", 1)[0] and ": " in text else text


_TARGET_COLUMNS = {"canonical": ("a, Γ, Q s", "ops a,Γ,Q", "ops a,Γ,Q CSE"),
                   "mhg": ("M, h, g s", "ops M,h,g", "ops M,h,g CSE"),
                   "tau": None,
                   "regressor": ("Y s", "ops Y", "ops Y CSE")}


def print_bench_summary(table, console, store_path) -> None:
    names = short_names(table["robot"]) if len(table) else {}
    for (spec, target), g in table.groupby(["robot", "target"], sort=False):
        robot = names.get(spec, spec)                 # a robot file by its name (the run's header gave its path)
        constrained = "mobility" in g and g.mobility.notna().any()
        what = TITLES.get(target, target) + (
            f" with the multipliers of (10.40), mobility {int(g.mobility.dropna().iloc[0])}" if constrained else "")
        out = Table(title=f"{escape(robot)} ({int(g.dof.iloc[0]) if g.dof.notna().any() else '?'} DoF): "
                          f"formation of {what}, median over repetitions",
                    title_justify="left", caption="status: the formation (what --timeout bounds); ÷ floor: its time "
                                                  "over the backend's building its output once (floor_s); check: "
                                                  "the harness's check and counting, timed apart (--check-timeout)",
                    caption_justify="left")
        extra = _TARGET_COLUMNS.get(target)
        columns = [("method", "left"), ("backend", "left"), ("status", "left"), ("equations s", "right")]
        if extra:
            columns += [(extra[0], "right")]
        columns += [("peak MB", "right")]
        if extra:
            columns += [(extra[1], "right"), (extra[2], "right")]
        floors = "floor_ratio" in g and g.floor_ratio.notna().any()
        if floors:
            columns += [("÷ floor", "right")]
        columns += [("ops τ CSE", "right"), ("check", "left"), ("check s", "right"), ("equivalent", "left")]
        for column, justify in columns:
            out.add_column(column, justify=justify)
        refused = g[g.status.isin(REFUSED)]
        g = g[~g.status.isin(REFUSED)]
        g = g.assign(_rank=formation_seconds(g)).sort_values("_rank", na_position="last")   # (of the rows kept)
        for _, r in g.iterrows():
            status = r.status if r.status == "ok" else f"[yellow]{escape(r.status)}[/yellow]"
            check = r.check_status if r.check_status in ("ok", "") else f"[yellow]{escape(r.check_status)}[/yellow]"
            cells = [r.method, r.backend, status, _fmt(r.equations_s)]
            if extra:
                cells += [_fmt(r.seconds)]
            cells += [_fmt(r.peak_rss_mb, ".0f")]
            if extra:
                cells += [_ops(r.ops_before_cse), _ops(r.ops_after_cse)]
            if floors:
                cells += [_fmt(r.floor_ratio, ".2f")]
            cells += [_ops(r.ops_equations_after_cse), check, _fmt(r.check_s), _verdict(r.equivalent)]
            out.add_row(*cells)
        if len(g):
            console.print(out)
        ours = g[~g.method.map(is_peer) & (g.status == "ok") & g.seconds.notna()]
        if len(ours):
            best, slowest = ours.sort_values("seconds").iloc[0], ours.sort_values("seconds").iloc[-1]
            console.print(f"{robot} · {target}: eombench's fastest {TERMS[target]}: {best.method} on {best.backend}, "
                          f"{best.seconds:.3g} s; slowest {slowest.method} on {slowest.backend}, "
                          f"{slowest.seconds:.3g} s")
        for _, c in peer_comparison(table[(table.robot == spec) & (table.target == target)]).iterrows():
            if c.status in REFUSED:
                continue
            if c.status != "ok" or not math.isfinite(c.ratio):
                console.print(f"peer {c.peer} ({c.terms}): {c.status}"
                              + (f" — {escape(str(c.error))}" if c.error else ""))
                continue
            ops = (f"; {'M, h, g' if target == 'mhg' else 'τ'} after CSE {_ops(c.peer_ops)} ops, eombench's fewest "
                   f"{_ops(c.ours_fewest_ops)} ({c.ours_fewest})") if math.isfinite(c.peer_ops) else ""
            faster = " — faster than every eombench row" if c.faster_than_all else ""
            console.print(f"peer {c.peer} ({c.terms}) {c.seconds:.3g} s: {c.ratio:,.3g}× the time of eombench's "
                          f"fastest {c.terms}, {c.ours} ({c.ours_seconds:.3g} s){faster}{ops}")
        for (status, why), r in refused.groupby(["status", refused.error.map(_reason)], sort=False):
            console.print(f"{status}: {', '.join(r.method)} — {escape(why)}", style="dim")
    console.print(f"store: {store_path} (JSON lines; eombench.benchmarks.results.store.load(path) reads it)")


def _interval(k, low, high) -> str:
    if k is None or not math.isfinite(k):
        return "–"
    return f"{k:.2f}" if low is None or not math.isfinite(low) else f"{k:.2f} [{low:.2f}, {high:.2f}]"


def print_scale_summary(table, console, store_path, n_min: int) -> None:
    for target, t in table.groupby("target", sort=False):
        what = f"time of {TITLES.get(target, target)}"
        out = Table(title=f"Growth with the number of joints N (random chains); {what}", title_justify="left",
                    caption=f"exponents k of t ≈ c·N^k and ops after CSE ≈ c·N^k, least squares over N ≥ {n_min}, "
                            "[95 % interval]; stopped: the limit on the formation; check: the harness's own, "
                            "timed apart", caption_justify="left")
        for column, justify in (("method", "left"), ("backend", "left"), ("largest N", "right"),
                                ("s at largest N", "right"), ("slowest cell s", "right"), ("slowest check s", "right"),
                                ("time exponent", "right"), ("size exponent", "right"), ("equivalent", "left"),
                                ("stopped", "left"), ("check", "left")):
            out.add_column(column, justify=justify)
        for _, r in t.sort_values(["time_exponent"], na_position="last").iterrows():
            out.add_row(r.method, r.backend, _fmt(r.n_max, "d"), _fmt(r.seconds_at_n_max), _fmt(r.slowest_cell_s),
                        _fmt(r.slowest_check_s), _interval(r.time_exponent, r.time_exponent_low, r.time_exponent_high),
                        _interval(r.size_exponent, r.size_exponent_low, r.size_exponent_high), _verdict(r.equivalent),
                        escape(r.stopped or ""), escape(r.check or ""))
        console.print(out)
    console.print(f"store: {store_path} (JSON lines; eombench.benchmarks.results.store.load(path) reads it)")


MethodsOption = Annotated[str | None, typer.Option("--methods", metavar="LIST", show_default=False,
                                                   help="Methods and peers, comma-separated (default: every "
                                                        "method and every peer; `eombench methods` lists them).")]
TimeoutOption = Annotated[float, typer.Option("--timeout", metavar="S",
                                              help="Time limit of one cell's formation (its equations and its "
                                                   "target's terms: a, Γ, Q or M, h, g), in seconds.")]
BackendsOption = Annotated[str | None, typer.Option("--backends", metavar="LIST", show_default=False,
                                                    help="Symbolic backends, comma-separated (default: sympy, "
                                                         "symengine, casadi, and drake for its peer). Each peer "
                                                         "runs on its own backend only.")]
RepeatOption = Annotated[int, typer.Option("--repeat", metavar="R", help="Repetitions of each cell.")]
MemoryOption = Annotated[float, typer.Option("--memory", metavar="MB",
                                             help="Resident-memory limit of one cell, in MB.")]
JobsOption = Annotated[int | None, typer.Option("--jobs", "-j", metavar="J", show_default=False,
                                                help="Cells run at once (default: one per CPU core; with --dask, "
                                                     "the cluster's threads). Use 1 for the quietest timings.")]
OutOption = Annotated[str, typer.Option("--out", metavar="DIR",
                                        help="Output folder; its results.jsonl gains one row per cell.")]
DaskOption = Annotated[str | None, typer.Option("--dask", metavar="ADDRESS", show_default=False,
                                                help="Send the cells to this dask.distributed scheduler "
                                                     "(e.g. tcp://host:8786) instead of running them here.")]
ForceOption = Annotated[bool, typer.Option("--force", help="Run cells the store has already (new rows are added).")]
QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="One line per finished cell instead of a live "
                                                               "display (the default when stderr is not a terminal).")]
TolOption = Annotated[float, typer.Option("--tol", metavar="TOL",
                                          help="Largest relative difference from the reference still equivalent.")]
CheckTimeoutOption = Annotated[float, typer.Option("--check-timeout", metavar="S",
                                                   help="Time limit of one cell's check and operation counting, "
                                                        "in seconds (apart from --timeout).")]
TargetOption = Annotated[str, typer.Option("--target", metavar="TARGETS",
                                           help="What is formed and timed, one or more of: canonical (a, Γ, Q of "
                                                "(10.9): eombench's methods only), mhg (M, h = C q̇ and g, checked "
                                                "against Pinocchio), tau (the inverse dynamics τ(q, q̇, q̈), checked "
                                                "against Pinocchio), regressor (Y = ∂τ/∂π of the bodies' standard "
                                                "parameters, checked τ = Y π and against Pinocchio's "
                                                "computeJointTorqueRegressor: eombench's methods only), "
                                                "comma-separated, or all. Rows are compared only within a target. "
                                                "bench's default: canonical,mhg,tau.")]
FloorOption = Annotated[bool | None, typer.Option("--floor/--no-floor", show_default=False,
                                                 help="Time each row's floor: its backend building the row's final "
                                                      "expressions once, node by node after CSE, in a fresh process "
                                                      "(floor_s; the report shows time / floor). About a second of the "
                                                      "harness's time per cell. Default: on for bench, off for scale "
                                                      "(EOMBENCH_FLOOR=0 or 1 sets the default).")]


def _floor(asked: bool | None, default: bool) -> bool:
    """``--floor``/``--no-floor`` as given, else ``EOMBENCH_FLOOR`` (``0``/``1``), else the verb's default."""
    if asked is not None:
        return asked
    value = os.environ.get("EOMBENCH_FLOOR", "").strip()
    return default if value not in ("0", "1") else value == "1"
StrictPeersOption = Annotated[bool, typer.Option("--strict-peers",
                                                 help="A peer's error or disagreement fails the run too (exit 1); "
                                                      "by default only eombench's own methods and checks decide.")]


BENCH_TARGETS = ",".join(DEFAULT_BENCH_TARGETS)
"""``bench``'s default ``--target``."""


def _target(text: str) -> list[str]:
    try:
        return parse_targets(text)
    except ValueError as error:
        raise InputError(str(error)) from None


def _check_common(repeat, timeout, memory, jobs, tol, check_timeout, dask=None):
    if repeat < 1:
        raise InputError(f"--repeat must be at least 1, got {repeat}")
    _positive(timeout, "--timeout")
    _positive(check_timeout, "--check-timeout")
    _memory(memory)
    _jobs(jobs, local=dask is None)
    if not (math.isfinite(tol) and tol >= 0):
        raise InputError(f"--tol must be a finite non-negative number, got {tol:g}")


def _finish(frame, written, json_output, printer, strict_peers: bool = False, notes: list[str] = ()):
    failures, peer_failures = _failures(written, strict_peers)
    if json_output:
        print_json({"rows": len(frame), "failures": failures, "peer_failures": peer_failures,
                    "notes": list(notes), "summary": printer(None)})
    else:
        console = stdout_console()
        if not console.is_terminal:
            console = Console(highlight=False, width=170)     # tables in files and pipes are not cut at 80
        printer(console)
        for note in notes:
            console.print(escape(note))
        for f in peer_failures:
            console.print(f"[yellow]peer (not counted; --strict-peers counts it): {escape(f)}[/yellow]")
        for f in failures:
            console.print(f"[red]{escape(f)}[/red]")
    if failures:
        raise typer.Exit(1)


def bench_command(
    robots: Annotated[str, typer.Option("--robots", metavar="LIST",
                                        help="Robots, comma-separated: catalogue names, chain:N[:SEED], files.")]
    = "planar_2r,puma560,iiwa",
    methods: MethodsOption = None,
    backends: BackendsOption = None,
    repeat: RepeatOption = 3,
    timeout: TimeoutOption = 300,
    check_timeout: CheckTimeoutOption = DEFAULT_CHECK_TIMEOUT,
    target: TargetOption = BENCH_TARGETS,
    memory: MemoryOption = 8000,
    jobs: JobsOption = None,
    out: OutOption = DEFAULT_OUT,
    dask: DaskOption = None,
    force: ForceOption = False,
    tol: TolOption = 1e-8,
    floor: FloorOption = None,
    strict_peers: StrictPeersOption = False,
    quiet: QuietOption = False,
    json_output: JsonOption = False,
) -> None:
    """Time the formation of (10.9) for robots × methods × backends × targets, with the peers, each cell in a
    fresh process.

    Every finished cell is one row of DIR/results.jsonl (written atomically); a rerun runs only the cells missing
    from it. The summary gives medians over the repetitions. Exit 1 if a cell errs or is not equivalent to the
    reference (newton_euler on sympy; for --target mhg, tau and regressor, Pinocchio); timeouts and memory kills are
    results, not failures. --timeout bounds each cell's formation alone; its check and counting have --check-timeout.
    """

    _check_common(repeat, timeout, memory, jobs, tol, check_timeout, dask)
    frame, written, path, notes = _check_and_run(bench_plan, lambda: _robots(robots), "robot", methods, backends,
                                                 repeat, target, out, jobs, dask, quiet or json_output,
                                                 timeout=timeout, check_timeout=check_timeout, memory_mb=memory,
                                                 tol=tol, force=force, floor=_floor(floor, True))
    table = summary(frame)

    def printer(console):
        if console is None:
            return table.to_dict(orient="records")
        print_bench_summary(table, console, path)

    _finish(frame, written, json_output, printer, strict_peers, notes)


def scale_command(
    family: Annotated[str, typer.Option("--family", metavar="FAMILY",
                                        help="Robot family: chain (random N-link chains, chain:N).")] = "chain",
    n: Annotated[str, typer.Option("--n", metavar="RANGE", help="Sizes: A..B, A..B:STEP, or a comma list.")] = "1..30",
    methods: MethodsOption = None,
    backends: BackendsOption = None,
    repeat: RepeatOption = 1,
    timeout: TimeoutOption = 60,
    check_timeout: CheckTimeoutOption = DEFAULT_CHECK_TIMEOUT,
    target: TargetOption = "canonical",
    memory: MemoryOption = 8000,
    jobs: JobsOption = None,
    out: OutOption = DEFAULT_OUT,
    dask: DaskOption = None,
    force: ForceOption = False,
    tol: TolOption = 1e-8,
    floor: FloorOption = None,
    strict_peers: StrictPeersOption = False,
    quiet: QuietOption = False,
    json_output: JsonOption = False,
) -> None:
    """How formation cost grows with the number of joints: cells over N for each (method, backend).

    Once a (method, backend) is killed for time or memory at some N, its larger N are recorded as skipped. The
    summary fits the growth exponent of formation time and of expression size (operations after CSE).
    """

    if family != "chain":
        raise InputError(f"--family {family!r} is not known; known: chain")

    sizes = parse_sizes(n, MAX_CHAIN_DOF, family)  # refused before any cell or reference is formed
    _check_common(repeat, timeout, memory, jobs, tol, check_timeout, dask)
    frame, written, path, notes = _check_and_run(functools.partial(scale_plan, family), lambda: sizes, "size",
                                                 methods, backends, repeat, target, out, jobs, dask,
                                                 quiet or json_output, timeout=timeout, check_timeout=check_timeout,
                                                 memory_mb=memory, tol=tol, force=force, floor=_floor(floor, False))
    table = scale_summary(frame)

    def printer(console):
        if console is None:
            return table.to_dict(orient="records")
        print_scale_summary(table, console, path, 3)

    _finish(frame, written, json_output, printer, strict_peers, notes)
