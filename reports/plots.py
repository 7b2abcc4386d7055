"""The report's figures, each one function of the results DataFrame
(:func:`~eombench.benchmarks.results.load.load_results`).

>>> from eombench.reports import plots
>>> from eombench.benchmarks.results.load import load_results
>>> frame = load_results("results")            # doctest: +SKIP
>>> plots.time_against_dof(frame).savefig("time.png")   # doctest: +SKIP

Every function takes the whole frame (it uses the newest row of each cell)
and returns a :class:`matplotlib.figure.Figure`.  Cells that did not finish
are drawn as such — a formation that was killed as a cross at the time limit
marked with the status; a formation that finished but whose check ran out of
time as an open circle (its times are valid, its equivalence unknown) — never
left out silently.  Fitted exponents carry their 95 % confidence interval.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from eombench.benchmarks.peers import PEERS
from eombench.benchmarks.results.analysis import fit_growth, formation_seconds
from eombench.benchmarks.results.schema import TERMS
from eombench.reports import literature

KILLED_MARK = {"timeout": "x", "memory": "X", "error": "^", "skipped": "."}


def is_peer(method: str) -> bool:
    """A peer's row (the registry's peers, and the sympy.physics.mechanics peers of older stores)."""

    return method in PEERS or str(method).startswith("sympy_")
CHECK_RAN_OUT = dict(marker="o", s=36, facecolors="none", linewidths=1.0, zorder=4)


def _figure(width=7.0, height=4.5):
    import matplotlib  # 0.37 s, only when a figure is drawn (not at every start of the CLI)

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure  # 0.37 s, only when a figure is drawn (not at every start of the CLI)

    return Figure(figsize=(width, height), layout="constrained")


def _current(frame):
    return frame[frame["current"]] if "current" in frame else frame


def _target(frame, target: str):
    """The rows that formed ``target`` (``canonical``: a, Γ, Q; ``tau``: τ only); no column = canonical."""
    if "target" not in frame:
        return frame if target == "canonical" else frame.iloc[0:0]
    return frame[frame["target"].fillna("canonical") == target]


def _check_ran_out(frame):
    """Cells whose formation finished (``status`` ok) but whose check and counting ran out of time."""
    if "check_status" not in frame:
        return frame.iloc[0:0]
    return frame[(frame.status == "ok") & (frame.check_status == "timeout")]


def _label(method: str, backend: str) -> str:
    return method if is_peer(method) else f"{method} / {backend}"


def _with_growth(label: str, growth) -> str:
    return label + (f"  (k = {growth})" if math.isfinite(growth.exponent) else "")


def _pairs(frame):
    return list(frame.groupby(["method", "backend"], sort=True))


def _per_dof(g, column):
    ok = g[g.status == "ok"]
    return ok.groupby("dof")[column].median() if column in ok else ok.groupby("dof").size() * np.nan


def _mark_unfinished(ax, g, column, values, colour, seconds: bool) -> None:
    """Cells that did not finish: a formation killed as a cross at the time limit (or the top of the data);
    a formation that finished but whose check ran out as an open circle at its value (or the top)."""
    top = float(values.max()) if len(values) else 1.0
    for status, bad in g[g.status.isin(list(KILLED_MARK))].groupby("status"):
        y = bad["timeout_s"] if seconds and "timeout_s" in bad else None
        if y is None or y.isna().all():
            y = np.full(len(bad), top)
        ax.scatter(bad["dof"], y, marker=KILLED_MARK[status], color=colour, zorder=3)
    late = _check_ran_out(g)
    if len(late):
        y = late[column].where(late[column].notna() & (late[column] > 0), top) if column in late else top
        ax.scatter(late["dof"], np.broadcast_to(np.asarray(y, dtype=float), (len(late),)), edgecolors=colour,
                   **CHECK_RAN_OUT)


def _legend_marks(ax, frame) -> None:
    derived = frame["check_status_derived"] if "check_status_derived" in frame else None
    for status, mark in KILLED_MARK.items():
        rows = frame.status == status
        if rows.any():
            formation = derived is not None and not derived[rows].all()
            text = ("formation " if formation and status != "skipped" else "") + status
            ax.scatter([], [], marker=mark, color="grey", label=text + (" (at the time limit)" if status == "timeout"
                                                                        else ""))
    if len(_check_ran_out(frame)):
        ax.scatter([], [], edgecolors="grey", label="check timeout (formation finished; not checked)",
                   **CHECK_RAN_OUT)


def _dof_axis(ax, frame) -> None:
    # 0.37 s, only when a figure is drawn (not at every start of the CLI)
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    dofs = sorted(int(d) for d in frame.dof.dropna().unique())
    if dofs:
        ax.set_xticks([d for d in dofs if d in _nice_ticks(dofs)])
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("degrees of freedom N")
    ax.set_axisbelow(True)
    ax.grid(True, which="both", alpha=0.3)


def _against_dof(frame, column, ylabel: str, title: str, fallback: str | None = None, target: str = "canonical"):
    frame = _target(_current(frame), target).assign(_seconds=lambda f: formation_seconds(f))
    fig = _figure()
    ax = fig.add_subplot()
    fitted = False
    for (method, backend), g in _pairs(frame):
        values = _per_dof(g, column)
        used = column
        if fallback and (values.empty or values.isna().all()):
            values, used = _per_dof(g, fallback), fallback
        values = values.dropna()
        values = values[values > 0]
        style = "--" if is_peer(method) else "-"
        growth = fit_growth(values.index, values.values)
        label = _with_growth(_label(method, backend), growth)
        line, = ax.loglog(values.index, values.values, style, marker="o", markersize=3, label=label)
        if math.isfinite(growth.exponent) and math.isfinite(growth.coefficient):
            n = np.asarray([d for d in values.index if d >= growth.n_min], dtype=float)
            ax.loglog(n, growth.at(n), ":", color=line.get_color(), linewidth=1.2)   # the fitted c·N^k
            fitted = True
        _mark_unfinished(ax, g, used, values, line.get_color(), seconds=column == "_seconds")
    if fitted:
        ax.plot([], [], ":", color="grey", label="dotted: the fitted c·N^k (N ≥ 3)")
    _legend_marks(ax, frame)
    _dof_axis(ax, frame)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    return fig


def _nice_ticks(dofs: list[int]) -> set[int]:
    """At most about eight labelled sizes on a log axis: 1, 2, 3, 5, 7, 10, 15, 20, 30, …"""
    if len(dofs) <= 8:
        return set(dofs)
    nice = {1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100}
    return {d for d in dofs if d in nice} | {dofs[0], dofs[-1]}


def time_against_dof(frame, target: str = "canonical"):
    """Formation time of ``target``'s terms against the number of joints, log-log, per (method, backend), with the
    fitted ``t ≈ c N^k`` (over N ≥ 3) drawn dotted and its exponent ``k`` with its 95 % interval in the legend."""
    terms = TERMS.get(target, target)
    return _against_dof(frame, "_seconds", f"formation time of {terms} (s)",
                        f"Formation time of {terms} against degrees of freedom", target=target)


def size_against_dof(frame, target: str = "canonical"):
    """Operations of ``target``'s terms after common-subexpression elimination against the number of joints (the
    inverse dynamics as formed where a row has no count of its terms), with the fitted line and its exponent."""
    terms = TERMS.get(target, target)
    column = "ops_equations_after_cse" if target == "tau" else "ops_after_cse"
    return _against_dof(frame, column, f"operations of {terms} after CSE",
                        f"Size of {terms} against degrees of freedom", fallback="ops_equations_after_cse",
                        target=target)


TAU_COUNTS = {"multiplications": "ops_equations_muls_after_cse", "additions": "ops_equations_adds_after_cse"}
REFERENCE_STYLE = {"rne": dict(color="black", linestyle="--"),
                   "recursive_lagrange": dict(color="grey", linestyle=":"),
                   "uicker_kahn": dict(color="black", linestyle="-.")}


def tau_operations_against_dof(frame):
    """The ``--target tau`` study: multiplications (left) and additions (right) of the inverse dynamics τ as
    formed, after CSE, against N, log-log, per (method, backend) with the fitted exponent and its 95 %
    interval, beside the published counts for a general n-link arm (:mod:`~eombench.reports.literature`)."""
    frame = _target(_current(frame), "tau")
    fig = _figure(11.0, 5.0)
    axes = fig.subplots(1, 2, sharey=True)
    dofs = [int(d) for d in frame.dof.dropna().unique()] or [1, 10]
    n = np.arange(1, max(max(dofs), 6) + 1, dtype=float)
    for ax, (kind, column) in zip(axes, TAU_COUNTS.items()):
        for (method, backend), g in _pairs(frame):
            values = _per_dof(g, column).dropna()
            values = values[values > 0]
            label = _with_growth(_label(method, backend), fit_growth(values.index, values.values))
            line, = ax.loglog(values.index, values.values, "-", marker="o", markersize=3, label=label)
            _mark_unfinished(ax, g, column, values, line.get_color(), seconds=False)
        for entry in literature.INVERSE_DYNAMICS:
            style = REFERENCE_STYLE.get(entry["key"], dict(color="black", linestyle="--"))
            ax.loglog(n, literature.count(entry, kind, n), linewidth=1, **style,
                      label=f"{entry['method']}: {literature.formula(entry, kind)}"
                            + ("" if entry["confirmed"] else " — not confirmed"))
            if entry["key"] == "uicker_kahn":
                ax.scatter([6], [entry["at_6"][kind]], marker="*", s=60, color="black", zorder=4,
                           label=f"Uicker/Kahn as tabulated for n = 6: {entry['at_6'][kind]:,}")
        _legend_marks(ax, frame)
        _dof_axis(ax, frame)
        ax.set_title(f"τ: {kind} after CSE", fontsize=10)
        ax.legend(fontsize=5.5, loc="upper left")
    axes[0].set_ylabel("operations (log scale)")
    fig.suptitle("Inverse dynamics τ: operations after CSE against N (lines: Hollerbach 1980, general n-link arm)",
                 fontsize=10)
    return fig


def robot_bars(frame, robot: str, target: str = "canonical"):
    """Formation time of ``target``'s terms on ``robot`` per (method, backend), median over repetitions with
    the spread, the peers beside our methods (only rows of that target: like with like); cells that did not
    finish as hatched bars with their status.  Peers that cannot form the target never ran and have no bar."""

    frame = _target(_current(frame), target)
    frame = frame[frame.robot == robot].assign(_seconds=lambda f: formation_seconds(f))
    rows = []
    for (method, backend), g in frame.groupby(["method", "backend"], sort=True):
        ok = g[g.status == "ok"]["_seconds"].dropna()
        status = "ok" if len(ok) else g.status.iloc[0]
        if status in ("unavailable", "not applicable"):    # never ran: not drawn
            continue
        if status in ("timeout", "memory") and "check_status_derived" in g and not g.check_status_derived.all():
            status = f"formation {status}"                 # new stores: the formation itself was killed
        limit = g["timeout_s"].max() if "timeout_s" in g else float("nan")
        late = len(_check_ran_out(g))
        rows.append((_label(method, backend), is_peer(method), status,
                     ok.median() if len(ok) else (limit if math.isfinite(limit) else float("nan")),
                     (ok.min(), ok.max()) if len(ok) > 1 else None, late))
    rows.sort(key=lambda r: (r[3] if math.isfinite(r[3]) else math.inf))
    fig = _figure(7.0, 0.35 * len(rows) + 1.6)
    ax = fig.add_subplot()
    # the value of each bar is written in a column right of the axes (axes coordinates), so the axis itself spans
    # the data alone: no room left inside it for text
    from matplotlib.transforms import blended_transform_factory  # 0.37 s, only when a figure is drawn

    beside = blended_transform_factory(ax.transAxes, ax.transData)
    for k, (_name, peer, status, seconds, spread, late) in enumerate(rows):
        colour = "tab:orange" if peer else "tab:blue"
        ax.barh(k, seconds if math.isfinite(seconds) else 0, color=colour if status == "ok" else "white",
                edgecolor=colour, hatch=None if status == "ok" else "///")
        if spread:
            ax.plot(spread, [k, k], color="black", linewidth=1)
        text = f"{seconds:.3g} s" if status == "ok" else status + (f" (limit {seconds:g} s)"
                                                                   if math.isfinite(seconds) else "")
        if status == "ok" and late:
            text += f"; check timeout ×{late}"
        ax.text(1.01, k, text, transform=beside, va="center", fontsize=8, clip_on=False,
                color="black" if status == "ok" else "tab:red")
    ax.set_yticks(range(len(rows)), [r[0] for r in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("log")
    drawn = [v for r in rows for v in ((r[3],) + (tuple(r[4]) if r[4] else ())) if math.isfinite(v) and v > 0]
    if drawn:                                          # the axis spans the data: from below the shortest bar's end
        low, high = min(drawn), max(drawn)
        ax.set_xlim(low / 10 ** 0.3 if high / low > 2 else low / 2, high * 10 ** 0.15)
    from matplotlib.ticker import NullFormatter  # 0.37 s, only when a figure is drawn (not at every start of the CLI)

    ax.xaxis.set_minor_formatter(NullFormatter())
    peers = any(r[1] for r in rows)
    ax.set_xlabel(f"formation time of {TERMS.get(target, target)} (s), log scale"
                  + (": eombench's methods (blue), the peers (orange)" if peers else ""), fontsize=8)
    repeated = any(r[4] for r in rows)
    ax.set_title(f"{robot}: formation of {TERMS.get(target, target)}, median over repetitions"
                 + (" (bars: min–max)" if repeated else ""), fontsize=10)
    ax.set_axisbelow(True)                             # the grid behind the bars
    ax.grid(True, axis="x", which="both", alpha=0.3)
    return fig


def at_a_glance(glance, only_peer: str | None = None):
    """One line per robot and target (of :func:`~eombench.benchmarks.results.analysis.at_a_glance`): eombench's
    fastest row (filled blue) and slowest (open blue) joined by a bar, each peer an orange mark with its name, on one
    log axis of formation time.  Rows are compared only along their own line (one target).  ``only_peer``: draw
    that peer's marks alone (a finding about one peer)."""
    fig = _figure(7.6, 0.42 * max(len(glance), 1) + 1.5)
    ax = fig.add_subplot()
    labels = []
    for k, r in enumerate(glance.itertuples()):
        labels.append(f"{r.robot}: {r.terms}")
        ax.plot([r.fastest_seconds, r.slowest_seconds], [k, k], color="tab:blue", alpha=0.35, linewidth=5,
                solid_capstyle="round")
        ax.scatter([r.fastest_seconds], [k], color="tab:blue", zorder=3, s=30)
        ax.scatter([r.slowest_seconds], [k], facecolors="white", edgecolors="tab:blue", zorder=3, s=30)
        shown = sorted((s, name) for name, (s, _, status) in r.peers.items() if status == "ok" and math.isfinite(s)
                       and only_peer in (None, name))
        for j, (seconds, name) in enumerate(shown):              # labels above and below in turn: neighbours apart
            ax.scatter([seconds], [k], marker="D", color="tab:orange", zorder=4, s=22)
            ax.annotate(name, (seconds, k), textcoords="offset points", xytext=(0, 6 if j % 2 == 0 else -11),
                        ha="center", fontsize=7, color="tab:orange")
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_ylim(len(labels) - 0.4, -0.8)
    ax.set_xscale("log")
    ax.set_xlabel("formation time (s), log scale: eombench's fastest (●) to slowest (○) row, the peers (◆)",
                  fontsize=8)
    ax.set_title(f"{only_peer} beside each robot's fastest and slowest eombench row, per target" if only_peer else
                 "At a glance: each robot's fastest and slowest eombench row beside the peers, per target", fontsize=9)
    ax.grid(True, axis="x", which="both", alpha=0.3)
    return fig


ENGINES = ("pinocchio", "mujoco", "pybullet")
"""The engines the cells are compared with (their ``vs_<engine>`` columns): ``benchmarks.engines.CELL_ENGINES``,
written out so that the report does not import the engine libraries (a test keeps the two equal)."""


def _engines(frame) -> list[str]:
    """The engines the rows were compared with: :data:`ENGINES` and any other ``vs_<engine>`` column with a value
    (an engine the cells of a store were checked against, e.g. Drake), in that order."""
    others = sorted(c[3:] for c in frame.columns if c.startswith("vs_") and c[3:] not in ENGINES
                    and frame[c].notna().any())
    return [*ENGINES, *others]


def equivalence_tables(frame, robot: str, target: str | None = None):
    """``(methods, pairwise, engines)`` of ``robot``'s rows of ``target`` (every target when None): the largest
    relative difference between any two cells of two methods (by their fingerprints), and of each method from each
    engine; NaN where not measured."""

    frame = _current(frame)
    frame = frame[(frame.robot == robot) & (frame.status == "ok")]
    if target is not None:
        frame = _target(frame, target)
    methods = sorted(frame.method.unique(), key=lambda m: (is_peer(m), m))
    prints = {m: [np.asarray(p, dtype=float) for p in frame[frame.method == m].get("fingerprint", pd.Series())
                  if isinstance(p, list)] for m in methods}
    pairwise = pd.DataFrame(np.nan, index=methods, columns=methods)
    for a in methods:
        for b in methods:
            worst = [float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), np.max(np.abs(y)), 1e-300))
                     for x in prints[a] for y in prints[b] if x.shape == y.shape]
            if worst:
                pairwise.loc[a, b] = max(worst)
    names = _engines(frame)
    engines = pd.DataFrame(np.nan, index=methods, columns=names)
    for m in methods:
        for e in names:
            column = f"vs_{e}"
            if column in frame and frame.loc[frame.method == m, column].notna().any():
                engines.loc[m, e] = frame.loc[frame.method == m, column].max()
    return methods, pairwise, engines


HEAT_FONT = 8.5
"""Points of the numbers in a heat map's cells: 13 px at the report's 110 dpi (at least 11 px on the page)."""
HEAT_WIDTH = 10.8
"""Inches, at most, of a heat map: narrower than the report's page (78 em), so it is never shown scaled down."""


def equivalence_matrix(frame, robot: str, tol: float = 1e-8, target: str | None = None):
    """Heatmaps of agreement on ``robot``'s rows of ``target``: method × method and method × engine, coloured by
    the largest relative difference (log scale; green at or below ``tol``, red above)."""
    # 0.37 s, only when a figure is drawn (not at every start of the CLI)
    from matplotlib.colors import LinearSegmentedColormap, LogNorm

    methods, pairwise, engines = equivalence_tables(frame, robot, target)
    # at most 10.8 in (1,188 px at 110 dpi): the page shows it at its natural size, so its numbers keep their 13 px
    width = min(max(0.75 * (len(methods) + engines.shape[1]) + 3.0, 7.0), HEAT_WIDTH)
    fig = _figure(width, 0.5 * max(len(methods), 3) + 2.2)
    cmap = LinearSegmentedColormap.from_list("agreement", ["#1a9850", "#d9ef8b", "#fdae61", "#d73027"]).with_extremes(
        bad="#dddddd")
    norm = LogNorm(vmin=1e-17, vmax=1.0)
    axes = fig.subplots(1, 2, width_ratios=[max(len(methods), 1), max(engines.shape[1], 1)])
    named = f"{robot} · {TERMS[target]}" if target in TERMS else robot
    for ax, table, title in ((axes[0], pairwise, "method × method"), (axes[1], engines, "method × engine")):
        values = table.to_numpy(dtype=float)
        shown = np.where(values > 0, values, 1e-17)
        shown = np.ma.masked_invalid(np.where(np.isnan(values), np.nan, shown))
        image = ax.imshow(shown, cmap=cmap, norm=norm, aspect="auto")
        ax.set_xticks(range(table.shape[1]), table.columns, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(table.shape[0]), table.index, fontsize=8)
        for (i, j), v in np.ndenumerate(values):
            text = "n/a" if np.isnan(v) else ("0" if v == 0 else f"{v:.0e}")
            ok = not np.isnan(v) and v <= tol
            ax.text(j, i, text + ("" if np.isnan(v) or ok else " ✗"), ha="center", va="center", fontsize=HEAT_FONT)
        ax.set_title(f"{named}: {title}", fontsize=9)
    bar = fig.colorbar(image, ax=axes, shrink=0.8)
    bar.set_label(f"largest relative difference\n(agree ≤ {tol:g}; ✗ above)", fontsize=8)
    return fig


BACKEND_MARKS = {"sympy": "o", "symengine": "s", "casadi": "^"}


def routes_by_robot(table, target: str, column: str, robots: list[str]):
    """Every route's ``column`` (``seconds`` or an operation count) of ``target`` on each robot of ``robots``, one line
    per robot on one log axis: eombench's routes coloured by method with the backend as the mark, the peers as orange
    diamonds with their names; the best of each line (the least) ringed.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`~eombench.benchmarks.results.analysis.summary` of the current rows.
    target : str
        The target whose rows are drawn.
    column : str
        The summary's column to draw (``seconds``, ``floor_ratio``, ``ops_after_cse``, ``ops_equations_after_cse``).
    robots : list of str
        The robots, top to bottom.
    """
    rows = table[(table.target == target) & table.robot.isin(robots) & (table.status == "ok")]
    rows = rows[rows[column].notna() & (rows[column] > 0)]
    methods = sorted(set(rows[~rows.peer].method))
    colours = {m: f"C{k % 10}" for k, m in enumerate(methods)}
    fig = _figure(7.6, 0.55 * max(len(robots), 1) + 2.0)
    ax = fig.add_subplot()
    for k, robot in enumerate(robots):
        g = rows[rows.robot == robot]
        peers = 0
        for r in g.sort_values(column).itertuples():
            value = getattr(r, column)
            if r.peer:                                 # names above and below in turn: neighbours apart
                ax.scatter([value], [k], marker="D", color="tab:orange", s=26, zorder=4)
                ax.annotate(r.method, (value, k), textcoords="offset points", xytext=(0, 8 if peers % 2 else -13),
                            ha="center", fontsize=7, color="tab:orange")
                peers += 1
            else:
                ax.scatter([value], [k], marker=BACKEND_MARKS.get(r.backend, "o"), color=colours[r.method], s=30,
                           zorder=3, alpha=0.85)
        if len(g):
            best = g.loc[g[column].idxmin()]
            ax.scatter([best[column]], [k], s=150, facecolors="none", edgecolors="black", linewidths=1.2, zorder=5)
    ax.set_yticks(range(len(robots)), robots, fontsize=8)
    ax.set_ylim(len(robots) - 0.4, -0.6)
    ax.set_xscale("log")
    for m in methods:
        ax.scatter([], [], color=colours[m], marker="o", label=m)
    for backend, mark in BACKEND_MARKS.items():
        if (rows[~rows.peer].backend == backend).any():
            ax.scatter([], [], facecolors="none", edgecolors="black", marker=mark, label=f"on {backend}")
    if rows.peer.any():
        ax.scatter([], [], color="tab:orange", marker="D", label="a peer")
    ax.scatter([], [], s=150, facecolors="none", edgecolors="black", label="the least of the robot")
    what = (f"formation time of {TERMS[target]} (s, median), log scale" if column == "seconds"
            else f"formation time over floor of {TERMS[target]} (×, median), log scale" if column == "floor_ratio"
            else f"operations of {TERMS[target]} after CSE, log scale")
    ax.set_xlabel(what, fontsize=8)
    ax.set_title(f"{TERMS[target]}: every route on each robot", fontsize=10)
    ax.grid(True, axis="x", which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return fig


__all__ = ["at_a_glance", "equivalence_matrix", "equivalence_tables", "formation_seconds", "robot_bars",
           "routes_by_robot", "size_against_dof", "tau_operations_against_dof", "time_against_dof"]
