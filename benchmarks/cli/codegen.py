"""Verbs about code from the formed equations: ``codegen`` and ``evaluate``."""

from __future__ import annotations

import math
import re
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from eombench.benchmarks import codegen
from eombench.benchmarks.cli.bench import (
    DEFAULT_OUT,
    ForceOption,
    MemoryOption,
    QuietOption,
    _jobs,
    _memory,
    _names,
    _positive,
    _robots,
)
from eombench.benchmarks.cli.common import (
    JsonOption,
    check_states,
    check_states_fit,
    load_robot,
    make_folder,
    print_json,
    stdout_console,
    writable_folder,
)
from eombench.benchmarks.codegen import build
from eombench.benchmarks.codegen.build import compiler
from eombench.benchmarks.codegen.pinocchio_cpp import FLOATING_NOTE
from eombench.benchmarks.harness.base_parameters import study
from eombench.benchmarks.harness.regressor import regressor_terms
from eombench.benchmarks.harness.states import bytes_held_per_state
from eombench.benchmarks.results.analysis import best_table, load_frame
from eombench.benchmarks.results.schema import EVALUATION_FILENAME as FILENAME
from eombench.benchmarks.results.schema import PINOCCHIO
from eombench.benchmarks.runner.evaluation import EvalPlan, EvalRunner, open_store
from eombench.benchmarks.runner.protocol import DEFAULT_EVALUATION_CHECK_TIMEOUT, DEFAULT_MAX_OPS
from eombench.errors import InputError
from eombench.methods.backends import BACKENDS, get_backend
from eombench.methods.registry import get_method, method_names
from eombench.robots.catalogue import get_robot, robot_files_header, short_name, short_names


def _one(names: list[str], option: str) -> str:
    if len(names) > 1:
        raise InputError(f"{option} takes one name, got {', '.join(names)}; run the command once for each")
    return names[0]


def _method(name: str) -> str:
    return _one(_names(name, "--method", method_names(), []), "--method")


def _code_backends(text: str | None, option: str = "--backends") -> list[str]:
    return _names(text, option, list(BACKENDS), list(BACKENDS))


# ---------------------------------------------------------------------------
# eombench codegen
# ---------------------------------------------------------------------------


def codegen_command(
    robot: Annotated[str, typer.Argument(help="Catalogue name, chain:N[:SEED], or a .urdf/.yaml/.toml/.xml file.")],
    method: Annotated[str, typer.Option("--method", "-m", help="The derivation method (see `eombench methods`).")],
    backend: Annotated[str, typer.Option("--backend", help="Symbolic backend (its own printer writes the code): "
                                                           "sympy, symengine or casadi.")] = "sympy",
    out: Annotated[str, typer.Option("--out", metavar="DIR", help="Folder for the files.")] = ".",
    lang: Annotated[str, typer.Option("--lang", help="c (a C99 file and header, libm only) or python (NumPy, "
                                                     "batched).")] = "c",
    prefix: Annotated[str | None, typer.Option("--prefix", help="Prefix of the C functions (default: the robot's "
                                                                "name made a C identifier).")] = None,
    check: Annotated[bool, typer.Option("--check", help="Compile ($CC, $CFLAGS; default cc -O2), load and compare "
                                                        "all four functions with Pinocchio at random states "
                                                        "(relative 1e-12).")] = False,
    regressor: Annotated[bool, typer.Option("--regressor", help="Also base_regressor(q, qd, qdd, Yb): Y_b of the base "
                                                                "parameters (n x b, `eombench regressor` lists them), "
                                                                "checked against Pinocchio's "
                                                                "computeJointTorqueRegressor.")] = False,
    json_output: JsonOption = False,
) -> None:
    """Write the formed (10.9) as code: inverse dynamics, mass matrix, Coriolis matrix, gravity, dof.

    C: <prefix>.c and <prefix>.h with void <prefix>_inverse_dynamics(q, qd, qdd, tau), <prefix>_mass_matrix(q, M),
    <prefix>_coriolis(q, qd, C), <prefix>_gravity(q, g) and int <prefix>_dof(void); matrices n x n row-major.
    Python: <prefix>.py with the same functions on arrays of states (..., n). --regressor adds
    <prefix>_base_regressor(q, qd, qdd, Yb) and int <prefix>_base_parameters(void). Exit 1 if --check finds a
    difference.
    """

    method = _method(method)
    backend = _one(_code_backends(backend, "--backend"), "--backend")
    if lang not in codegen.LANGUAGES:
        raise InputError(f"--lang {lang!r} is not known; known: {', '.join(codegen.LANGUAGES)}")
    if prefix is not None and not re.fullmatch(r"[A-Za-z_]\w*", prefix, flags=re.ASCII):
        raise InputError(f"--prefix {prefix!r} is not a C identifier; give letters, digits and _, "
                               "not starting with a digit")
    folder = writable_folder(out)
    if check and lang == "c":
        build.compiler()                                   # a missing compiler: one line, before the formation
    model = load_robot(robot)
    make_folder(folder)                                    # the last check, before the formation

    if regressor and model.constraints:
        raise InputError(f"--regressor: {model.name} has constraints (10.40); the base parameters are those of an "
                         "open tree")
    chosen, engine = get_method(method), get_backend(backend)    # one backend instance: the same symbols for both
    formed = chosen.form(model.numeric(), engine)
    terms, base = codegen.evaluation_terms(formed), None
    if regressor:
        base = study(model, method, backend).base.base                # the base set, exactly
        routed = chosen.form(model.numeric(), engine, target="regressor")
        terms = codegen.with_base_regressor(terms, regressor_terms(routed), base)
    generated = codegen.generate(terms, lang, prefix)
    paths = build.write(generated, folder)
    report = {"robot": model.name, "method": method, "backend": backend, "lang": lang, "prefix": generated.prefix,
              "printer": generated.printer, "files": [str(p) for p in paths], "formation_s": formed.seconds,
              "terms_s": generated.terms.seconds, "generate_s": generated.seconds,
              "function_bytes": generated.function_bytes}
    if check:
        report["check"] = _check(generated, folder, model.numeric(), base)
    if json_output:
        print_json(report)
    else:
        console = stdout_console()
        for line in robot_files_header([robot], short_names([robot])):
            console.print(escape(line))
        console.print(f"{escape(short_name(robot))} · {method} · {backend}: formed in {formed.seconds:.3g} s, "
                      f"functions read off in {generated.terms.seconds:.3g} s, written by {escape(generated.printer)} "
                      f"in {generated.seconds:.3g} s")
        for p in paths:
            console.print(f"  wrote {escape(str(p))} ({p.stat().st_size:,} bytes)")
        if check:
            c = report["check"]
            console.print(f"check ({escape(c['how'])}) against Pinocchio at {c['states']} random states, "
                          f"relative tolerance {c['tol']:g}:")
            if c.get("comparison"):
                console.print(f"  {escape(c['comparison'])}")
            for failure in c["failures"] if not c["differences"] else []:
                console.print(f"  [red]{escape(failure)}[/red]")
            for name, d in c["differences"].items():
                mark = "[green]ok[/green]" if d <= c["tol"] else "[red]DIFFERS[/red]"
                console.print(f"  {name:<17} {d:9.2e}  {mark}")
    if check and not report["check"]["passed"]:
        raise typer.Exit(1)


def _check(generated, folder: Path, robot, base: tuple[int, ...] | None = None) -> dict:
    if generated.lang == "c":
        flags = build.cflags()
        with tempfile.TemporaryDirectory() as scratch:
            library = Path(scratch) / f"lib{generated.prefix}.so"
            try:
                seconds = build.compile_shared(folder / f"{generated.prefix}.c", library, flags)
            except build.CompileError as error:
                return {"how": " ".join(build.compiler() + flags), "states": 0, "tol": build.CHECK_TOL,
                        "differences": {}, "passed": False, "failures": [str(error)]}
            result = build.check(robot, build.Library(library, generated.prefix), base=base)
        how = f"{' '.join(build.compiler())} {' '.join(flags)}, {seconds:.2f} s to compile"
    else:
        result = build.check(robot, build.python_evaluator(build.load_python(folder / f"{generated.prefix}.py")),
                             base=base)
        how = "NumPy module"
    floating = {"comparison": build.FLOATING_CHECK} if robot.floating else {}
    return {"how": how, "states": result.states, "tol": result.tol, "differences": result.differences,
            "passed": result.passed, "failures": result.failures(), **floating}


# ---------------------------------------------------------------------------
# eombench evaluate
# ---------------------------------------------------------------------------


class _Lines:
    """One line per event on stderr (no live display: a timing run should not draw): from its first second, which
    cell runs (its number and how many are left), what phase and step it is in, and what each gave; a robot file by
    its name (``names``)."""

    PHASES = {"formation": "formation (the method's (10.9) and the four functions)",
              "check": "check phase: the code, its compiles, the check against Pinocchio and the timing"}

    def __init__(self, quiet: bool, names: dict[str, str] | None = None):
        self.console = Console(stderr=True)
        self.quiet = quiet
        self.names = names or {}
        self.start = time.perf_counter()

    def _cell(self, cell) -> str:
        return f"{self.names.get(cell.robot, cell.robot)} · {cell.method} · {cell.backend}"

    def __call__(self, event: str, info: dict) -> None:
        for text in info.get("repaired", ()) if event == "start" else ():
            self._line(text)                         # said even when quiet: the store was mended
        if self.quiet:
            return
        clock = f"[{time.perf_counter() - self.start:7.1f} s]"
        if event == "start":
            todo = info["total"] - info["already"]
            self._line(f"{clock} {todo} cell{'s' if todo != 1 else ''} to run"
                       + (f"; resuming: {info['already']} of {info['total']} cells are in the store already"
                          if info["already"] else ""))
        elif event == "pinocchio-start":
            self._line(f"{clock} Pinocchio on {self.names.get(info['robot'], info['robot'])}: starting its process "
                       "(the cells' ratios are to its times)")
        elif event == "pinocchio-step" and "step" in info["event"]:
            self._line(f"{clock} Pinocchio on {self.names.get(info['robot'], info['robot'])}: {info['event']['step']}")
        elif event == "started":
            self._line(f"{clock} cell {info['number']} of {info['of']} ({info['left']} left after it): "
                       f"{self._cell(info['cell'])}: starting its process")
        elif event == "step":
            what = info["event"].get("step") or self.PHASES.get(info["event"].get("phase"))
            if what:
                self._line(f"{clock} cell {info['number']} of {info['of']}: {self._cell(info['cell'])}: {what}")
        elif event == "pinocchio":
            parts = [f"{r['function']} {r['backend']} {r['batch_us']:.3g} µs"
                     for r in info["rows"] if r.get("batch_us")]
            errors = [f"{r['backend']}: {r.get('error')}" for r in info["rows"] if r.get("status") != "ok"]
            self._line(f"{clock} Pinocchio on {self.names.get(info['robot'], info['robot'])}: "
                       + "; ".join(parts + errors))
        elif event == "finished":
            rows = info["rows"]
            if rows and rows[0].get("status") == "ok":
                best = {}
                for r in rows:
                    if r["build"] != "numpy" and (r["function"] not in best
                                                  or r["batch_us"] < best[r["function"]]["batch_us"]):
                        best[r["function"]] = r
                text = "; ".join(f"{f} {r['batch_us']:.3g} µs"
                                 + (f" (×{r['ratio']:.2f} Pinocchio)" if r.get("ratio") else "")
                                 for f, r in best.items())
            else:
                text = f"{rows[0]['status']}: {rows[0].get('error')}"
            self._line(f"{clock} {self._cell(info['cell'])}: {text}")

    def line(self, text: str) -> None:
        """One line on stderr."""
        self.console.print(escape(text), highlight=False)

    _line = line


def _fmt(x, spec=".3g") -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


FAILURES = ("error", "failed")
"""The statuses of an evaluation row that fail the run (exit 1); the others without timings are its limits."""


def print_evaluation(frame, console, path) -> None:
    table = best_table(frame)
    pin = frame[(frame["method"] == PINOCCHIO) & (frame["status"] == "ok")] if not frame.empty else frame
    names = short_names(frame["robot"]) if not frame.empty else {}
    for robot in dict.fromkeys(frame["robot"]) if not frame.empty else []:
        t = Table(title=f"{escape(names.get(robot, robot))}: µs per state, batch of states in a C loop (best of -O2 "
                        "and -O3 -march=native); "
                        "× = ratio to Pinocchio C++ (below 1: faster)")
        t.add_column("method")
        t.add_column("backend")
        mine = table[table["robot"] == robot] if not table.empty else table
        functions = list(codegen.FUNCTIONS) + ([codegen.BASE_REGRESSOR] if not mine.empty and
                                               (mine["function"] == codegen.BASE_REGRESSOR).any() else [])
        for name in functions:
            t.add_column(name, justify="right")
        for backend_label in ("c++", "python"):
            rows = pin[(pin["robot"] == robot) & (pin["backend"] == backend_label)]
            if not rows.empty:
                cells = [_fmt(rows[rows["function"] == f]["batch_us"].min()) for f in functions]
                t.add_row("[bold]Pinocchio[/bold]", backend_label, *cells)
        for (method, backend), group in (mine.groupby(["method", "backend"], sort=True) if not mine.empty else []):
            cells = []
            for f in functions:
                r = group[group["function"] == f]
                if r.empty:
                    cells.append("–")
                    continue
                r = r.iloc[0]
                ratio = r["ratio"]
                colour = "green" if ratio is not None and ratio < 1 else "red"
                cells.append(f"{_fmt(r['batch_us'])} [{colour}]×{_fmt(ratio, '.2f')}[/{colour}]")
            t.add_row(method, backend, *cells)
        console.print(t)
        if "floating" in frame and frame.loc[frame["robot"] == robot, "floating"].eq(True).any():
            console.print(escape(FLOATING_NOTE))
        bad = frame[(frame["robot"] == robot) & (frame["status"] != "ok")]
        for _, r in bad.iterrows():                 # red: a failure (exit 1); yellow: a limit of the run
            colour = "red" if r["status"] in FAILURES else "yellow"
            console.print(f"[{colour}]{escape(str(r['method']))} · {escape(str(r['backend']))}: {r['status']}: "
                          f"{escape(str(r.get('error')))}[/{colour}]")
    console.print(f"rows: {path}")


def evaluate_command(
    robots: Annotated[str, typer.Option("--robots", metavar="LIST",
                                        help="Robots, comma-separated: catalogue names, chain:N[:SEED], files.")]
    = "puma560,ur5,iiwa",
    methods: Annotated[str | None, typer.Option("--methods", metavar="LIST", show_default=False,
                                                help="Methods, comma-separated (default: all of them).")] = None,
    backends: Annotated[str | None, typer.Option("--backends", metavar="LIST", show_default=False,
                                                 help="Backends, comma-separated (default: sympy, symengine, casadi).")]
    = None,
    out: Annotated[str, typer.Option("--out", metavar="DIR", help="Folder of the store (DIR/evaluation.jsonl) and "
                                                                  "of the generated code (DIR/code/).")] = DEFAULT_OUT,
    states: Annotated[int, typer.Option("--states", help="States of the batch (seeded).")] = 10_000,
    budget: Annotated[float, typer.Option("--budget", metavar="S", help="Time spent timing each function, per "
                                                                        "build and mode, in seconds.")] = 0.3,
    timeout: Annotated[float, typer.Option("--timeout", metavar="S", help="Time limit of one cell's formation "
                                                                          "(its (10.9) and the four functions).")]
    = 600,
    check_timeout: Annotated[float, typer.Option("--check-timeout", metavar="S",
                                                 help="Time limit of one cell's code generation, compiles, check "
                                                      "and timing.")] = DEFAULT_EVALUATION_CHECK_TIMEOUT,
    max_ops: Annotated[int, typer.Option("--max-ops", metavar="N",
                                         help="The largest function, in operations after CSE, whose code a cell "
                                              "generates and compiles; a cell with a larger one is a row that says "
                                              "so (GCC's time grows about as the square of a function's size).")]
    = DEFAULT_MAX_OPS,
    memory: MemoryOption = 8000,
    jobs: Annotated[int, typer.Option("--jobs", "-j", metavar="J", help="Cells at once (timings never overlap; "
                                                                        "1 keeps compiles off the timed core).")] = 1,
    regressor: Annotated[bool, typer.Option("--regressor", help="Also base_regressor: Y_b of the base parameters, "
                                                                "checked against Pinocchio's regressor and timed "
                                                                "beside its computeJointTorqueRegressor (the whole "
                                                                "Y).")] = False,
    force: ForceOption = False,
    quiet: QuietOption = False,
    json_output: JsonOption = False,
) -> None:
    """What the formed equations cost to evaluate: generated C and NumPy against Pinocchio, per state.

    For each robot × method × backend: the code of the four functions, compiled with -O2 and with -O3 -march=native
    ($CC), checked against Pinocchio (relative 1e-12), timed one state at a time and over a batch of seeded states in
    a C loop; Pinocchio's rnea, crba, computeCoriolisMatrix and computeGeneralizedGravity on the same states, in C++
    and from Python. A floating robot: the code takes its Euler coordinates, Pinocchio its free flyer's (a
    quaternion, nq = n + 1); values are compared through the velocity map, and each side is timed on its own
    coordinates at the same states. --regressor adds base_regressor (Y_b of the base parameters) beside Pinocchio's
    computeJointTorqueRegressor. Rows go to DIR/evaluation.jsonl (a rerun runs only missing cells). Exit 1 if a
    cell errs or its code differs from Pinocchio.
    """

    folder = writable_folder(out, store=FILENAME)
    robot_list = _robots(robots)
    method_list = _names(methods, "--methods", _method_names(), _method_names())
    backend_list = _code_backends(backends)
    check_states(states)
    for value, option in ((budget, "--budget"), (timeout, "--timeout"), (check_timeout, "--check-timeout"),
                          (max_ops, "--max-ops")):
        _positive(value, option)
    _memory(memory)
    _states_fit(robot_list, states, memory)
    _jobs(jobs)
    compiler()                                          # a missing compiler: one line, before any work
    make_folder(folder)                                 # the last check
    plan = EvalPlan(robot_list, method_list, backend_list, timeout, check_timeout, memory, states, budget, force,
                    max_ops=max_ops, regressor=regressor)
    names = short_names(robot_list)
    lines = _Lines(quiet or json_output, names)
    for line in robot_files_header(robot_list, names):
        lines.line(line)
    with open_store(folder) as store:
        written = EvalRunner(plan, store, jobs, lines).run()
        frame = load_frame(store.folder)
    if not frame.empty:
        frame = frame[frame["robot"].isin(robot_list) & (frame["method"].isin(method_list + ["pinocchio"]))]
    failures = [f"{r['robot']} · {r['method']} · {r['backend']}: {r['status']}: {r.get('error')}"
                for r in written if r.get("status") in FAILURES]
    if json_output:
        print_json({"rows": len(frame), "failures": failures, "best": best_table(frame).to_dict(orient="records")})
    else:
        console = stdout_console()
        if not console.is_terminal:
            console = Console(highlight=False, width=170)
        print_evaluation(frame, console, store.path)
    if failures:
        raise typer.Exit(1)


def _states_fit(robots: list[str], states: int, memory_mb: float) -> None:
    """Each cell draws the states and keeps a stacked copy, under ``--memory``."""

    for name in robots:
        check_states_fit(states, bytes_held_per_state(get_robot(name).dof, copies=2), name, memory_mb=memory_mb)


def _method_names() -> list[str]:
    return method_names()
