"""The report's evaluation section: what the formed equations cost to evaluate, beside Pinocchio.

>>> from eombench.reports import evaluation
>>> frame = evaluation.load(["results/evaluation.jsonl"])     # doctest: +SKIP
>>> section = evaluation.build(frame)                          # doctest: +SKIP

:func:`load` reads the stores of ``eombench evaluate`` (``evaluation.jsonl``, see
:mod:`~eombench.benchmarks.runner.evaluation`) found by :func:`~eombench.benchmarks.results.load.load_results`;
each cell ``(robot, method, backend)`` shows the rows of its newest run.  :func:`build` gathers
the section of the report (:mod:`~eombench.reports.site`):

* what was measured and how, with the machine, the batch and the loop overhead of the rows;
* per robot and function, the fastest generated method × backend and the slowest method (:func:`glance_table`);
* per catalogue robot, a table of method × backend beside Pinocchio in C++ and from Python: per
  function the best C build's µs per state and its ratio to Pinocchio C++, the NumPy inverse dynamics,
  its operations after CSE and the -O3 -march=native compile; cells without timings with their error;
* the figures: time per state on the robots, and time per state and ratio against N on the random
  chains (``chain:N``);
* the ratio table, every method × backend × robot, for the inverse dynamics and the mass matrix.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from eombench.benchmarks.codegen import BASE_REGRESSOR, FUNCTIONS
from eombench.benchmarks.codegen.build import CHECK_TOL
from eombench.benchmarks.codegen.pinocchio_cpp import CXXFLAGS
from eombench.benchmarks.codegen.pinocchio_cpp import FUNCTIONS as PINOCCHIO_FUNCTIONS
from eombench.benchmarks.results.analysis import best_table, fit_growth, load_frame
from eombench.benchmarks.results.load import ResultsError
from eombench.benchmarks.results.schema import PINOCCHIO
from eombench.reports import plots, render
from eombench.reports.render import Figure, Heading, Items, Picture, Table, Text, anchor, fmt

TITLE = "Evaluation: the cost of what was formed"
C_BUILDS = ("O2", "O3-native")
CELL = ["robot", "method", "backend"]
COLUMNS = ("dof", "function", "build", "status", "error", "batch_us", "batch_states", "ratio", "pinocchio_us",
           "ops_after_cse", "compile_s", "loop_overhead_us", "check_max_rel", "flags", "cpu", "cpus", "host",
           "pinocchio_version", "run_id", "finished")
NUMPY_TAU = "NumPy inverse_dynamics µs"
OPS_TAU = "ops inverse_dynamics after CSE"
COMPILE = "compile s (O3-native)"


def us_column(function: str) -> str:
    """The header of a function's column in a robot's table: its µs per state and, in brackets, × Pinocchio C++."""
    return f"{function} µs (×)"


NUMERIC = {*map(us_column, (*FUNCTIONS, BASE_REGRESSOR)), NUMPY_TAU, OPS_TAU, COMPILE, "DoF"}


def _functions(g) -> tuple[str, ...]:
    """The functions of a robot's table: the four of (10.9), and ``base_regressor`` where generated rows time it
    (``evaluate --regressor``; Pinocchio's counterpart is its whole ``computeJointTorqueRegressor``)."""
    generated = _generated(g)
    return FUNCTIONS + ((BASE_REGRESSOR,) if (generated.function == BASE_REGRESSOR).any() else ())
BEST = " ★"
TABLE_NOTE = ("µs per state over the batch, the faster C build, and (× its ratio to Pinocchio C++ of the same run; "
              f"below 1: the generated code is faster);{BEST}: the fastest generated row of the function; "
              "Pinocchio Python: × to Pinocchio C++")
RATIO_FUNCTIONS = {"inverse_dynamics": "τ", "mass_matrix": "M"}
RATIO_NOTE = ("ratio of the best C build's µs per state to Pinocchio C++ on the same robot in the same run, "
              "τ: inverse dynamics (rnea), M: mass matrix (crba); below 1: the generated code is faster")


def load(paths):
    """The rows of the evaluation stores at ``paths``, the newest run of each cell.

    A cell is written whole by one run (its rows, or one row that says why it has none), so a cell keeps
    the rows of its newest run: a rerun that failed where an older one timed (or the reverse) replaces it.

    Parameters
    ----------
    paths : iterable of str or os.PathLike
        ``evaluation.jsonl`` files (``frame.attrs["evaluation"]`` of
        :func:`~eombench.benchmarks.results.load.load_results`).

    Returns
    -------
    pandas.DataFrame
        One row per (robot, method, backend, function, build) with ``store`` and ``finished_at``;
        empty when the stores hold no rows.  Lines skipped (a row being written, damage, rows
        without the key) are listed in ``attrs["problems"]``.

    Raises
    ------
    ResultsError
        A store that pandas cannot read (one line, exit 2).
    """

    frames, problems = [], []
    for path in paths:
        try:
            rows = load_frame(Path(path).parent)
        except ValueError as error:
            raise ResultsError(f"{path}: not a readable evaluation store ({' '.join(str(error).split())})") from None
        problems += rows.attrs.get("problems", [])
        if not rows.empty:
            frames.append(rows.assign(store=str(path)))
    if not frames:
        empty = pd.DataFrame()
        empty.attrs["problems"] = problems
        return empty
    frame = pd.concat(frames, ignore_index=True)
    for column in COLUMNS:
        if column not in frame:
            frame[column] = None
    frame["finished_at"] = pd.to_datetime(frame["finished"], utc=True, errors="coerce")
    frame = frame.sort_values("finished_at", kind="stable")
    newest = frame.groupby(CELL)["run_id"].transform("last")
    frame = frame[frame["run_id"] == newest].reset_index(drop=True)
    frame.attrs["problems"] = problems
    return frame


def cells(frame):
    """One row per cell and run: what the report's table of runs counts.

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load`, of every run and robot.

    Returns
    -------
    pandas.DataFrame
        The first row of each (run, robot, method, backend); Pinocchio's C++ and Python timings are a
        cell each.
    """
    return frame.drop_duplicates(["run_id", *CELL])


def _is_chain(robot: str) -> bool:
    return str(robot).startswith("chain:")


def _robots(frame, chains: bool) -> list[str]:
    """The catalogue robots (or the random chains) of ``frame``, by degrees of freedom then name."""
    robots = frame.robot.unique()
    return sorted((r for r in robots if _is_chain(r) == chains), key=lambda r: (_dof(frame, r) or math.inf, r))


def _dof(frame, robot: str) -> int | None:
    """The robot's degrees of freedom from any of its rows (a cell killed in its formation has none)."""
    dof = _number(frame.loc[frame.robot == robot, "dof"].max())
    return int(dof) if math.isfinite(dof) else None


def _number(value) -> float:
    """``value`` as a float (NaN where missing): numpy integers and None format like the other numbers."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _generated(frame):
    return frame[frame.method != PINOCCHIO]


def _pinocchio(frame, backend: str):
    """Pinocchio's timings in ``backend`` (``c++`` or ``python``)."""
    return frame[(frame.method == PINOCCHIO) & (frame.backend == backend) & (frame.status == "ok")]


def _pairs(frame) -> list[tuple[str, str]]:
    """The generated (method, backend) pairs of ``frame``, sorted."""
    return sorted(set(zip(*(_generated(frame)[c] for c in ("method", "backend")))))


def _timed(best, **where):
    """The rows of ``best`` (a :func:`~eombench.benchmarks.results.analysis.best_table`, which has no columns
    when nothing was timed) whose columns equal ``where``."""
    if best.empty:
        return best
    return best[np.logical_and.reduce([best[column] == value for column, value in where.items()])]


def _unfinished(frame):
    """One row per cell that ended without timings (a row with ``function`` ``*``)."""
    return frame[frame.status != "ok"].drop_duplicates(CELL)


def _unfinished_text(frame) -> list[str]:
    return [f"{r.robot} · {'Pinocchio' if r.method == PINOCCHIO else r.method} · {r.backend}: {r.status}: "
            f"{r.error if isinstance(r.error, str) and r.error else 'no timings'}"
            for r in _unfinished(frame).itertuples()]


def _timing(us, ratio=math.nan) -> str:
    """``0.254 (×0.23)``: µs per state and, where there is one, the ratio to Pinocchio C++."""
    us, ratio = _number(us), _number(ratio)
    return fmt(us) + (f" (×{fmt(ratio)})" if math.isfinite(ratio) else "")


# ---------------------------------------------------------------------------
# Text and tables
# ---------------------------------------------------------------------------


def intro(frame) -> str:
    """The paragraph that says what was measured, how, and on which machine (from the rows).

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load`: the machine, the builds and the overheads are read from them.

    Returns
    -------
    str
        Plain text (the HTML escapes it).
    """

    ok = frame[frame.status == "ok"]
    c = ok[ok.build.isin(C_BUILDS)]
    states = " or ".join(f"{int(s):,}" for s in sorted(c.batch_states.dropna().unique())) or "–"
    flags = "; ".join(sorted(set(_generated(c)["flags"].dropna()))) or "; ".join(C_BUILDS)
    # the flags that shape the code (optimisation, target, assertions), not the language standard or warnings
    pinocchio_flags = " ".join(f for f in CXXFLAGS if f.startswith(("-O", "-march", "-D")))
    versions = ", ".join(sorted(set(frame.pinocchio_version.dropna().astype(str)))) or "?"
    overhead = c.loop_overhead_us.dropna()
    python_overhead = _pinocchio(frame, "python").loop_overhead_us.dropna()
    share = overhead.max() / c.batch_us.min() if len(overhead) and c.batch_us.notna().any() else math.nan
    loop = (f"The batch loop around an empty call cost {fmt(overhead.min())}–{fmt(overhead.max())} µs per state "
            f"in C (at most {share:.1%} of the fastest C time shown)" if len(overhead) else
            "The loop overhead was not recorded")
    if len(python_overhead):
        loop += f" and {fmt(python_overhead.min())}–{fmt(python_overhead.max())} µs around Pinocchio's Python calls"
    worst = _number(ok.check_max_rel.max())
    machines = "; ".join(sorted({f"{r.cpu} ({fmt(_number(r.cpus), '.0f')} cores) on host {r.host}"
                                 for r in frame.drop_duplicates(["cpu", "cpus", "host"]).itertuples()}))
    return ("Each formed (10.9) is written as code by its backend's printer — the inverse dynamics τ(q, q̇, q̈), the "
            "mass matrix M(q), the Coriolis matrix C(q, q̇) and the gravity g(q) — as C, compiled twice "
            f"({flags}), and as a NumPy module. Every build was compared with Pinocchio at seeded states before it "
            f"was timed (relative tolerance {CHECK_TOL:g}; the largest difference seen: {fmt(worst, '.1e')}). "
            f"Times are µs per state: a batch of {states} seeded states in a C loop, the minimum over the passes "
            "(NumPy: one call on all the states; Pinocchio from Python: a Python loop); a generated cell shows its "
            "faster C build. Pinocchio's " + ", ".join(PINOCCHIO_FUNCTIONS.values()) + " ran on the same states in "
            f"C++ (built {pinocchio_flags} against the pin {versions} wheel) and from Python; × is the ratio to "
            f"Pinocchio C++ in the same run (below 1: the generated code is faster). {loop}; it is reported apart, "
            f"never subtracted. Measured on {machines or '?'}.")


def _pinocchio_rows(g) -> list[dict]:
    """Pinocchio in C++ (the reference) and from Python (with its ratio to C++) on one robot."""
    cpp = _pinocchio(g, "c++").set_index("function")
    rows = []
    for backend, label in (("c++", "C++"), ("python", "Python")):
        p = _pinocchio(g, backend).set_index("function")
        if p.empty:
            continue
        row = {"method": "Pinocchio", "backend": label}
        for f in _functions(g):
            us = p.batch_us.get(f)
            row[us_column(f)] = _timing(us, _number(us) / _number(cpp.batch_us.get(f)) if backend == "python"
                                        else math.nan)
        # the C++ program is built once per machine: its build time is recorded only by the run that built it
        row.update({NUMPY_TAU: "–", OPS_TAU: "–", COMPILE: fmt(_number(p.compile_s.max()))})
        rows.append(row)
    return rows


def robot_table(g) -> list[dict]:
    """Pinocchio's rows, then one row per generated method × backend of one robot (fastest τ first).

    Parameters
    ----------
    g : pandas.DataFrame
        The rows of :func:`load` of one robot.

    Returns
    -------
    list of dict
        Per function the best C build's ``µs (×ratio)``, marked where it is the fastest generated row,
        then the NumPy inverse dynamics, its operations after CSE and the -O3 -march=native compile.
    """
    best = best_table(_generated(g))
    if best.empty:
        return _pinocchio_rows(g)
    fastest = best.groupby("function").batch_us.min()
    ok = g[g.status == "ok"]
    numpy = ok[(ok.build == "numpy") & (ok.function == "inverse_dynamics")].set_index(["method", "backend"]).batch_us
    compiled = ok[ok.build == "O3-native"].groupby(["method", "backend"]).compile_s.max()
    rows = []
    for (method, backend), c in best.groupby(["method", "backend"], sort=True):
        by = c.set_index("function")
        row = {"method": method, "backend": backend}
        for f in _functions(g):
            row[us_column(f)] = (_timing(by.batch_us[f], by.ratio[f]) + (BEST if by.batch_us[f] == fastest[f] else "")
                      if f in by.index else "–")
        row.update({NUMPY_TAU: fmt(_number(numpy.get((method, backend)))),
                    OPS_TAU: fmt(_number(by.ops_after_cse.get("inverse_dynamics")), ",.0f"),
                    COMPILE: fmt(_number(compiled.get((method, backend)))),
                    "_rank": _number(by.batch_us.get("inverse_dynamics"))})
        rows.append(row)
    rows.sort(key=lambda r: r["_rank"] if math.isfinite(r["_rank"]) else math.inf)
    return _pinocchio_rows(g) + rows


FASTEST_US, SLOWEST_US = "µs per state (× Pinocchio C++)", "its µs per state (×)"
"""The glance table's times: a unit and the ratio in the header, never a bare unit."""
GLANCE_NOTE = ("per robot and function, over every generated method and backend: the fastest row (its µs per state "
               "and × its ratio to Pinocchio C++ of the same run) and the method whose best backend is slowest "
               "there; below 1: faster than Pinocchio")


def glance_table(frame) -> list[dict]:
    """What each function costs at its cheapest and at its dearest method, robot by robot (catalogue robots,
    then the chains by N): the fastest generated (method, backend) and the method whose fastest backend is the
    slowest of the methods, each as ``µs (×ratio)``.

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load`.

    Returns
    -------
    list of dict
        One row per robot and function (``robot``, ``function``, ``fastest``, :data:`FASTEST_US`, ``slowest
        method``, :data:`SLOWEST_US`, ``methods``).
    """
    best = best_table(_generated(frame))
    rows = []
    if best.empty:
        return rows
    for robot in _robots(frame, chains=False) + _robots(frame, chains=True):
        for function in FUNCTIONS:
            g = best[(best.robot == robot) & (best.function == function) & best.batch_us.notna()]
            if g.empty:
                continue
            fastest = g.loc[g.batch_us.idxmin()]
            per_method = g.loc[g.groupby("method").batch_us.idxmin()]
            slowest = per_method.loc[per_method.batch_us.idxmax()]
            rows.append({"robot": robot, "function": function,
                         "fastest": f"{fastest.method} / {fastest.backend}",
                         FASTEST_US: _timing(fastest.batch_us, fastest.ratio),
                         "slowest method": f"{slowest.method} / {slowest.backend}",
                         SLOWEST_US: _timing(slowest.batch_us, slowest.ratio),
                         "methods": fmt(len(per_method), "d")})
    return rows


def ratio_table(frame) -> list[dict]:
    """Every robot (catalogue robots, then the chains by N) × generated method × backend: the ratios of the
    inverse dynamics and the mass matrix to Pinocchio C++, or the status of a cell without timings.

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load`, chains included.

    Returns
    -------
    list of dict
        One row per robot (``robot``, ``DoF``), one column per ``method / backend``: ``τ ×r, M ×r``.
    """
    best = best_table(_generated(frame))
    unfinished = _unfinished(_generated(frame)).set_index(CELL).status
    rows = []
    for robot in _robots(frame, chains=False) + _robots(frame, chains=True):
        row = {"robot": robot, "DoF": fmt(_dof(frame, robot), "d")}
        for method, backend in _pairs(frame):
            mine = _timed(best, robot=robot, method=method, backend=backend)
            ratios = mine.set_index("function").ratio if len(mine) else {}
            text = ", ".join(f"{symbol} ×{fmt(_number(ratios[f]))}" for f, symbol in RATIO_FUNCTIONS.items()
                             if f in ratios)
            row[plots._label(method, backend)] = text or unfinished.get((robot, method, backend), "–")
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------


def _colours(frame) -> dict[tuple[str, str], str]:
    """One colour per generated (method, backend), the same in every figure."""
    return {pair: f"C{k % 10}" for k, pair in enumerate(_pairs(frame))}


def _mark_unfinished(ax, points, pair, colour) -> None:
    """Cells of ``pair`` without timings at the top of the axes, at their x, named with their status (never
    left out; a pair with no timing at all has no legend entry to lend its colour a name)."""
    for x, status in points:
        ax.text(x, 0.98, f"{plots._label(*pair)}: {status} ", transform=ax.get_xaxis_transform(), rotation=90,
                ha="center", va="top", fontsize=6, color=colour)


def _time_axis(ax, ylabel: str) -> None:
    ax.set_yscale("log")                               # matplotlib labels the minor ticks of a short range
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_axisbelow(True)
    ax.grid(True, axis="y", which="both", alpha=0.3)


def robot_times(frame, functions=("inverse_dynamics", "mass_matrix")):
    """Time per state of each generated method × backend (best C build) on each catalogue robot, one
    group of bars per robot, Pinocchio C++ as a black dashed mark across the group; log y.

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load`; the catalogue robots are drawn, the chains are not.
    functions : tuple of str
        One subplot per function.

    Returns
    -------
    matplotlib.figure.Figure
    """
    robots = _robots(frame, chains=False)
    best = best_table(_generated(frame))
    colours = _colours(frame)
    pairs = list(colours)
    unfinished = _unfinished(_generated(frame))
    width = 0.8 / max(len(pairs), 1)
    fig = plots._figure(max(7.0, 1.6 * len(robots) * len(functions)), 4.5)
    axes = fig.subplots(1, len(functions), sharey=True, squeeze=False)[0]
    for ax, function in zip(axes, functions):
        for k, (method, backend) in enumerate(pairs):
            offset = (k - (len(pairs) - 1) / 2) * width
            mine = _timed(best, method=method, backend=backend, function=function)
            mine = mine.set_index("robot").batch_us if len(mine) else {}
            timed = [(i, mine[r]) for i, r in enumerate(robots) if r in mine]
            ax.bar([i + offset for i, _ in timed], [us for _, us in timed], width, color=colours[method, backend],
                   label=plots._label(method, backend))
            _mark_unfinished(ax, [(robots.index(r.robot) + offset, r.status) for r in unfinished.itertuples()
                                  if r.robot in robots and (r.method, r.backend) == (method, backend)],
                             (method, backend), colours[method, backend])
        reference = _pinocchio(frame, "c++")
        reference = reference[reference.function == function].set_index("robot").batch_us
        label = "Pinocchio C++"                        # one legend entry for the marks of all the groups
        for i, robot in enumerate(robots):
            if robot in reference:
                ax.hlines(reference[robot], i - 0.45, i + 0.45, colors="black", linestyles="--", linewidth=1.2,
                          label=label)
                label = None
        ax.set_xticks(range(len(robots)), [f"{r}\n({_dof(frame, r)} DoF)" for r in robots], fontsize=7)
        ax.set_title(f"{function}: µs per state", fontsize=10)
        _time_axis(ax, "µs per state (batch, best C build; log scale)" if ax is axes[0] else "")
    axes[0].legend(fontsize=6, loc="upper left")
    return fig


AGAINST_N = {
    "batch_us": ("µs per state (log scale)", "Time per state against N (random chains; batch, best C build)"),
    "ratio": ("time / Pinocchio C++ (log scale)",
              "Ratio to Pinocchio C++ against N (random chains; below 1: the generated code is faster)"),
}


def against_n(frame, column: str):
    """One subplot per function on the ``chain:N`` robots: ``column`` of each generated method × backend
    (best C build) against N, log-log, with the fitted exponent in the legend.

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load` (only the chains are drawn; the colours are those of every figure).
    column : {"batch_us", "ratio"}
        The time per state, with Pinocchio C++ as the black dashed line, or the ratio to Pinocchio C++,
        with the line at 1.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ylabel, title = AGAINST_N[column]
    chains = frame[frame.robot.map(_is_chain)]
    best = best_table(_generated(chains))
    colours = _colours(frame)
    unfinished = _unfinished(_generated(chains))
    reference = _pinocchio(chains, "c++")
    fig = plots._figure(11.0, 7.5)
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for ax, function in zip(axes, FUNCTIONS):
        for (method, backend), colour in colours.items():
            mine = _timed(best, method=method, backend=backend, function=function)
            if len(mine):
                mine = mine.sort_values("dof")
                label = plots._with_growth(plots._label(method, backend), fit_growth(mine.dof, mine[column]))
                ax.plot(mine.dof, mine[column], "-", marker="o", markersize=3, color=colour, label=label)
            _mark_unfinished(ax, [(_dof(frame, r.robot), r.status) for r in unfinished.itertuples()
                                  if (r.method, r.backend) == (method, backend) and _dof(frame, r.robot)],
                             (method, backend), colour)
        if column == "ratio":
            ax.axhline(1.0, color="black", linestyle="--", linewidth=1, label="Pinocchio C++ (= 1)")
        else:
            pin = reference[reference.function == function].sort_values("dof")
            ax.plot(pin.dof, pin.batch_us, "--", color="black", marker="o", markersize=3,
                    label=plots._with_growth("Pinocchio C++", fit_growth(pin.dof, pin.batch_us)))
        ax.set_xscale("log")
        _time_axis(ax, ylabel)
        plots._dof_axis(ax, chains)
        ax.set_title(f"{function}", fontsize=10)
        ax.legend(fontsize=6, loc="upper left")
    fig.suptitle(title, fontsize=10)
    return fig


# ---------------------------------------------------------------------------
# The section
# ---------------------------------------------------------------------------


def build(frame) -> dict | None:
    """The section's content, built once and written by :func:`to_html` and :func:`to_markdown`.

    Parameters
    ----------
    frame : pandas.DataFrame
        The rows of :func:`load`.

    Returns
    -------
    dict or None
        ``intro``, ``robots`` (``name``, ``dof``, ``table``, ``unfinished``), ``figures``
        (:class:`~eombench.reports.site.Figure`), ``ratios`` and ``chains_unfinished``; None without rows.
    """
    if frame.empty:
        return None
    section = {"intro": intro(frame), "glance": glance_table(frame), "robots": [], "figures": [],
               "ratios": ratio_table(frame),
               "chains_unfinished": _unfinished_text(frame[frame.robot.map(_is_chain)])}
    for robot in _robots(frame, chains=False):
        g = frame[frame.robot == robot]
        section["robots"].append({"name": robot, "dof": _dof(frame, robot), "table": robot_table(g),
                                  "unfinished": _unfinished_text(g)})
    if section["robots"]:
        section["figures"].append(Figure("evaluation_robots", "Time per state on the robots", robot_times(frame)))
    if _robots(frame, chains=True):
        section["figures"] += [Figure("evaluation_chains_time", "Time per state against N",
                                      against_n(frame, "batch_us")),
                               Figure("evaluation_chains_ratio", "Ratio to Pinocchio C++ against N",
                                      against_n(frame, "ratio"))]
    return section


UNFINISHED = "Cells without timings"
CHAINS_UNFINISHED = "Cells of the random chains without timings"


def blocks(section: dict) -> list:
    """The section of :func:`build` as the report's blocks (:mod:`~eombench.reports.render`), which every format
    of the report writes (its figures rendered by the report)."""
    out = [Heading(2, TITLE, "evaluation"), Text(section["intro"])]
    if section["glance"]:
        out += [Heading(3, "Cheapest and dearest to evaluate", "evaluation-glance"), Text(GLANCE_NOTE, "muted"),
                Table(section["glance"], caption="Per robot and function: the fastest generated route and the "
                      "method whose best backend is the slowest, µs per state (× Pinocchio C++)")]
    for robot in section["robots"]:
        out += [Heading(3, f"{robot['name']} ({robot['dof']} DoF)"), Text(TABLE_NOTE, "muted"),
                Table(robot["table"], numeric=NUMERIC, id=anchor("evaluation", robot["name"]),
                      caption=f"{robot['name']}: µs per state of the generated code (× Pinocchio C++)")]
        if robot["unfinished"]:
            out += [Text(UNFINISHED + ":"), Items(robot["unfinished"], "bad")]
    out += [Picture(f) for f in section["figures"]]
    if section["chains_unfinished"]:
        out += [Text(CHAINS_UNFINISHED + ":"), Items(section["chains_unfinished"], "bad")]
    out += [Heading(3, "Ratio to Pinocchio C++"), Text(RATIO_NOTE, "muted"),
            Table(section["ratios"], numeric={"DoF"}, id="evaluation-ratios",
                  caption="Ratio of the best C build to Pinocchio C++: τ (rnea) and M (crba)")]
    return out


def to_html(section: dict) -> str:
    """The section of :func:`build` as HTML (its figures rendered to PNG by the report)."""
    return render.to_html(blocks(section))


def to_markdown(section: dict) -> str:
    """The section of :func:`build` as Markdown, its figures in ``figures/`` beside ``report.md``."""
    return render.to_markdown(blocks(section))


__all__ = ["TITLE", "against_n", "blocks", "build", "cells", "glance_table", "intro", "load", "ratio_table",
           "robot_table", "robot_times", "to_html", "to_markdown"]
