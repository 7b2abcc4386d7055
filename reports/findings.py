"""The findings of a report: numbered sentences computed from the stores, each with its numbers, its figure where a
picture says it better, and the rows it rests on.

>>> from eombench.benchmarks.results.load import load_results
>>> from eombench.reports import evaluation, findings
>>> frame = load_results(["results"])                                     # doctest: +SKIP
>>> for f in findings.compute(frame, evaluation.load(frame.attrs["evaluation"])):   # doctest: +SKIP
...     print(f.number, f.text)

Every finding is read off the rows — the newest row of each cell (:func:`~eombench.benchmarks.results.load.current`)
of the ``bench``/``scale`` stores and the rows of the ``evaluate`` stores — by one function of this module per
kind of finding, in the order a reader asks for them:

1. per target, the fastest route (method and backend) on each robot and by how much (:func:`fastest`);
2. per target, the smallest equations after CSE (:func:`smallest`);
3. how the formation's time and size grow with the number of joints N of the random chains, with the 95 %
   intervals of the exponents, beside the classic complexities of the inverse dynamics (:func:`growth`);
4. the operation counts of τ beside the published ones (:func:`published`);
5. each peer beside eombench, like with like (:func:`peers`);
6. what the generated code costs beside Pinocchio's C++ (:func:`generated_code`);
7. the verdict of the equivalence, methods × methods and methods × engines (:func:`equivalence`).

A finding the stores cannot support is left out: no function fills a number it has no rows for, and a store with
no row of a kind has no finding of that kind.  The rows a finding rests on are named by the anchors of the report's
tables (:func:`~eombench.reports.render.anchor`), which every format of the report writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from eombench.benchmarks.codegen import FUNCTIONS
from eombench.benchmarks.results.analysis import at_a_glance, best_table, peer_comparison, scale_summary, summary
from eombench.benchmarks.results.load import current
from eombench.benchmarks.results.schema import PINOCCHIO, REFUSED, TARGETS, TERMS
from eombench.reports import evaluation, literature, plots
from eombench.reports.render import Figure, anchor, fmt

TARGET_WORDS = {"canonical": "the canonical form a, Γ, Q (--target canonical)",
                "mhg": "M, h = C q̇ and g (--target mhg)",
                "tau": "the inverse dynamics τ (--target tau)",
                "regressor": "the regressor Y = ∂τ/∂π of the standard parameters (--target regressor)"}
"""Each target as a finding names it."""

OPS_COLUMN = {"canonical": "ops_after_cse", "mhg": "ops_after_cse", "tau": "ops_equations_after_cse",
              "regressor": "ops_after_cse"}
"""The operations after CSE of a row of each target: of its target's terms."""

FUNCTION_WORDS = {"inverse_dynamics": ("τ", "rnea"), "mass_matrix": ("M", "crba"),
                  "coriolis": ("C", "computeCoriolisMatrix"), "gravity": ("g", "computeGeneralizedGravity")}
"""Each generated function: its symbol and Pinocchio's algorithm it is timed beside."""


@dataclass
class Finding:
    """One numbered finding.

    Attributes
    ----------
    kind : str
        Which function of this module found it (``fastest``, ``smallest``, ``floor``, ``growth``, ``published``,
        ``peer``, ``evaluation``, ``equivalence``).
    text : str
        The sentence(s), plain text in the handout's notation, with the numbers.
    rows : list of (str, str)
        The tables it rests on: ``(anchor, label)``, the anchor of the report's table
        (:func:`~eombench.reports.render.anchor`) and how a reader names it.
    figure : Figure or None
        Its figure, where a picture says it better (None when asked for none).
    number : int
        Its number, 1-based, in the order of the list.
    """

    kind: str
    text: str
    rows: list[tuple[str, str]] = field(default_factory=list)
    figure: Figure | None = None
    number: int = 0


# ---------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------


def _route(row) -> str:
    """``crba on casadi`` for eombench's rows, ``sympy_kane`` for a peer's."""
    return str(row.method) if bool(getattr(row, "peer", False)) else f"{row.method} on {row.backend}"


def _seconds(value) -> str:
    return f"{fmt(float(value))} s"


def _times(ratio: float) -> str:
    return f"{fmt(float(ratio), ',.3g')}×"


def _ahead(ratio: float) -> str:
    """``1.4× faster than``, or ``level with`` where the ratio rounds to 1 (a tie at three digits)."""
    return "level with" if _times(ratio) == "1×" else f"{_times(ratio)} faster than"


def _ops(value) -> str:
    return f"{float(value):,.0f}"


def _is_chain(robot) -> bool:
    return str(robot).startswith("chain:")


def _chains(frame):
    """Which rows are of the random chains (a boolean Series, also on an empty frame)."""
    return frame.robot.map(_is_chain).astype(bool)


def _peer_rows(frame):
    """Which rows are a peer's (a boolean Series, also on an empty frame)."""
    return frame.method.map(plots.is_peer).astype(bool)


def _robots_in_order(table) -> list[str]:
    """The catalogue robots of a summary table (the random chains are the growth's), by DoF then name."""
    named = table[~_chains(table)].drop_duplicates("robot")
    return [r.robot for r in sorted(named.itertuples(), key=lambda r: (r.dof if r.dof == r.dof else math.inf,
                                                                      str(r.robot)))]


def _ours(table, robot: str, target: str):
    """eombench's (method, backend) rows of ``robot`` and ``target`` whose every repetition formed, fastest first."""
    g = table[(table.robot == robot) & (table.target == target) & ~table.peer & (table.status == "ok")]
    return g[g.seconds.notna()].sort_values(["seconds", "method", "backend"], kind="stable")


ENGINE_NAMES = {"pinocchio": "Pinocchio", "mujoco": "MuJoCo", "pybullet": "PyBullet", "drake": "Drake"}


def _count(n: int, noun: str) -> str:
    """``1 robot``, ``2 robots``, ``""`` for none."""
    return "" if not n else f"{n} {noun}" + ("" if n == 1 else "s")


def _join(parts: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def growth_anchor(target: str) -> str:
    """The anchor of the report's table of the random chains of ``target``: ``growth-canonical``, ``growth-mhg``,
    ``tau`` (the τ study has a section of its own)."""
    return "tau" if target == "tau" else anchor("growth", target)


def _label(robot: str, target: str) -> str:
    return f"{robot} · {TERMS[target]}"


# ---------------------------------------------------------------------------
# The findings, one function each
# ---------------------------------------------------------------------------


def fastest(table, draw: bool = True) -> list[Finding]:
    """Per target: on each catalogue robot with two or more of eombench's routes formed, the fastest route, its
    median time, and how many times faster it is than the next and than the slowest.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`~eombench.benchmarks.results.analysis.summary` of the current rows.
    draw : bool
        Whether to draw the figure (every route's time per robot, :func:`~eombench.reports.plots.routes_by_robot`).

    Returns
    -------
    list of Finding
        One per target that has such a robot.
    """
    out = []
    for target in TARGETS:
        def clause(robot, target=target):
            ours = _ours(table, robot, target)
            if len(ours) < 2:                          # one route measured: no "faster than" to say
                return None
            best, second, slowest = ours.iloc[0], ours.iloc[1], ours.iloc[-1]
            return (f"on {robot}, {_route(best)} in {_seconds(best.seconds)} — "
                    f"{_ahead(second.seconds / best.seconds)} the next ({_route(second)}, "
                    f"{_seconds(second.seconds)}) and {_ahead(slowest.seconds / best.seconds)} the "
                    f"slowest ({_route(slowest)}, {_seconds(slowest.seconds)}) of {len(ours)} routes")

        clauses, rows, robots = _per_robot(table, target, clause)
        if not clauses:
            continue
        text = f"Fastest formation of {TARGET_WORDS[target]}, median over the repetitions: " + "; ".join(clauses) + "."
        figure = (Figure(f"finding_fastest_{target}", f"Formation time of {TERMS[target]} of every route, per robot",
                         plots.routes_by_robot(table, target, "seconds", robots)) if draw else None)
        out.append(Finding("fastest", text, rows, figure))
    return out


def _per_robot(table, target: str, clause) -> tuple[list[str], list[tuple[str, str]], list[str]]:
    """``clause(robot)`` of each catalogue robot of ``table`` that has one (None: the rows do not support it): the
    clauses, the tables they rest on, and their robots."""
    clauses, rows, robots = [], [], []
    for robot in _robots_in_order(table):
        text = clause(robot)
        if text:
            clauses.append(text)
            rows.append((anchor(robot, target), _label(robot, target)))
            robots.append(robot)
    return clauses, rows, robots


def smallest(table, draw: bool = True) -> list[Finding]:
    """Per target: on each catalogue robot with two or more routes counted, the route whose terms have the fewest
    operations after CSE, and how many times fewer than the largest (eombench's routes and the peers, counted by the
    same counter).

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`~eombench.benchmarks.results.analysis.summary` of the current rows.
    draw : bool
        Whether to draw the figure (every route's operations per robot).

    Returns
    -------
    list of Finding
        One per target that has such a robot.
    """
    out = []
    for target in TARGETS:
        column = OPS_COLUMN[target]

        def clause(robot, target=target, column=column):
            g = table[(table.robot == robot) & (table.target == target) & (table.status == "ok")]
            g = g[g[column].notna() & (g[column] > 0)].sort_values([column, "method", "backend"], kind="stable")
            if len(g) < 2:
                return None
            few, many = g.iloc[0], g.iloc[-1]
            return (f"on {robot}, {_route(few)} with {_ops(few[column])} operations, "
                    f"{_times(many[column] / few[column])} fewer than the largest ({_route(many)}, "
                    f"{_ops(many[column])})")

        clauses, rows, robots = _per_robot(table, target, clause)
        if not clauses:
            continue
        text = (f"Smallest equations after common-subexpression elimination, {TARGET_WORDS[target]}: "
                + "; ".join(clauses) + ".")
        figure = (Figure(f"finding_smallest_{target}", f"Operations of {TERMS[target]} after CSE of every route, "
                         "per robot", plots.routes_by_robot(table, target, column, robots)) if draw else None)
        out.append(Finding("smallest", text, rows, figure))
    return out


def floors(table, draw: bool = True) -> list[Finding]:
    """Per target: each route's time over its floor (``floor_s``: the backend building the row's final expressions
    once), the median over the catalogue robots — which of eombench's methods spends least beyond its own output
    and which most, on each backend that has two or more.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`~eombench.benchmarks.results.analysis.summary` of the current rows (with ``floor_ratio``).
    draw : bool
        Whether to draw the figure (each route's time over floor, per robot).

    Returns
    -------
    list of Finding
        One per target whose rows carry floors.
    """
    out = []
    if "floor_ratio" not in table:
        return out
    for target in TARGETS:
        g = table[(table.target == target) & (table.status == "ok") & table.floor_ratio.notna() & ~table.peer
                  & ~table.robot.map(_is_chain)]
        if not len(g):
            continue
        clauses = []
        for backend, b in g.groupby("backend", sort=True):
            per_method = b.groupby("method").floor_ratio.median().sort_values(kind="stable")
            if len(per_method) < 2:
                continue
            low, high = per_method.index[0], per_method.index[-1]
            clauses.append(f"on {backend}, {low} at {per_method.iloc[0]:.2g}× its floor and {high} at "
                           f"{per_method.iloc[-1]:.2g}× (median of {len(per_method)} methods "
                           f"{per_method.median():.2g}×)")
        if not clauses:
            continue
        robots = [r for r in _robots_in_order(table) if r in set(g.robot)]
        below = (". Below 1, the backend built part of the output below Python (CasADi's derivatives, sympy's cache)"
                 if (g.floor_ratio < 1).any() else "")
        text = (f"Work beyond the output, {TARGET_WORDS[target]}: each row's time over its floor (its backend building "
                "the row's final expressions once, node by node after CSE), the median over "
                f"{_count(len(robots), 'robot')}: " + "; ".join(clauses) + below + ".")
        rows = [(anchor(robot, target), _label(robot, target)) for robot in robots]
        figure = (Figure(f"finding_floor_{target}", f"Time over floor of {TERMS[target]} of every route, per robot",
                         plots.routes_by_robot(table[~table.peer], target, "floor_ratio", robots)) if draw else None)
        out.append(Finding("floor", text, rows, figure))
    return out


CLASSIC = ("the classic counts of the inverse dynamics grow as O(n) for the recursive Newton–Euler and as O(n⁴) "
           "for Lagrange's equations with 4×4 matrices (Uicker/Kahn; Hollerbach 1980)")


def _growth_clause(r, kind: str, classic: bool) -> str:
    """``newton_euler on casadi k = 1.02 [0.98, 1.06]`` for the ``kind`` (time or size) exponent of a
    :func:`~eombench.benchmarks.results.analysis.scale_summary` row, and which classic order its interval holds."""
    k, low, high = (getattr(r, f"{kind}_exponent{part}") for part in ("", "_low", "_high"))
    text = f"{r.method} on {r.backend} k = {k:.2f}" + (f" [{low:.2f}, {high:.2f}]" if math.isfinite(low) else "")
    if classic and math.isfinite(low):
        held = [name for order, name in ((1, "O(n)"), (4, "O(n⁴)")) if low <= order <= high]
        text += f" (holds {held[0]})" if held else ""
    return text


def growth(now, draw: bool = True) -> list[Finding]:
    """Per target of the random chains (three or more sizes): the fitted exponent ``k`` of ``t ≈ c N^k`` of the
    formation time, and of the operations after CSE, per method and backend, with the 95 % intervals, beside the
    classic complexities of the inverse dynamics.

    Parameters
    ----------
    now : pandas.DataFrame
        The current rows.
    draw : bool
        Whether to draw the figures (log-log against N with the fitted lines).

    Returns
    -------
    list of Finding
        For each such target a finding on time and one on size.
    """
    out = []
    chains = now[_chains(now)]
    for target in TARGETS:
        rows = plots._target(chains, target)
        rows = rows[~_peer_rows(rows)]
        if rows[rows.status == "ok"].dof.nunique() < 3:
            continue
        table = scale_summary(rows)
        table = table[np.isfinite(table.time_exponent.astype(float))].sort_values(["method", "backend"])
        if not len(table):
            continue
        sizes = sorted(int(n) for n in rows[rows.status == "ok"].dof.unique())
        where = f"random chains chain:{sizes[0]}…chain:{sizes[-1]}, {TARGET_WORDS[target]}, fitted over N ≥ 3"
        ref = [(growth_anchor(target), f"growth · {TERMS[target]}")]
        time = "; ".join(_growth_clause(r, "time", False) for r in table.itertuples())
        fastest_k = table.sort_values("time_exponent").iloc[0]
        out.append(Finding(
            "growth",
            f"Formation time against the number of joints N ({where}): t ≈ c·N^k with {time} (95 % intervals). "
            f"The flattest growth is {fastest_k.method} on {fastest_k.backend}'s; for comparison, {CLASSIC}.",
            ref, (Figure(f"finding_growth_time_{target}", f"Formation time of {TERMS[target]} against N, fitted lines",
                         plots.time_against_dof(rows, target)) if draw else None)))
        sized = table[np.isfinite(table.size_exponent.astype(float))]
        if len(sized):
            size = "; ".join(_growth_clause(r, "size", True) for r in sized.itertuples())
            figure = None
            if draw:
                figure = (Figure("finding_growth_size_tau", "Operations of τ after CSE against N beside the published "
                                 "counts", plots.tau_operations_against_dof(rows)) if target == "tau" else
                          Figure(f"finding_growth_size_{target}", f"Operations of {TERMS[target]} after CSE against N, "
                                 "fitted lines", plots.size_against_dof(rows, target)))
            out.append(Finding(
                "growth",
                f"Operations after CSE against N ({where}): ops ≈ c·N^k with {size} (95 % intervals); {CLASSIC}.",
                ref, figure))
    return out


def _counts(row) -> tuple[float, float]:
    return tuple(float(getattr(row, column)) for column in plots.TAU_COUNTS.values())


def published(now, draw: bool = True) -> list[Finding]:
    """The multiplications and additions of τ after CSE (``--target tau`` rows) beside the published counts: on
    the random chains at N = 6 (the size the literature tabulates; else the largest N formed) beside the general
    n-link arm's (:data:`~eombench.reports.literature.INVERSE_DYNAMICS`), on each catalogue robot beside the general
    arm's at its n and, where one is published for it, the arm's own (:data:`~eombench.reports.literature.ARMS`).

    Parameters
    ----------
    now : pandas.DataFrame
        The current rows.
    draw : bool
        Unused (the chains' figure is the growth's); kept for one signature.

    Returns
    -------
    list of Finding
        One for the chains, one for the catalogue robots, where there are such rows.
    """
    out = []
    tau = plots._target(now, "tau")
    columns = list(plots.TAU_COUNTS.values())
    tau = tau[(tau.status == "ok") & ~_peer_rows(tau)].dropna(subset=columns)
    general = {e["key"]: e for e in literature.INVERSE_DYNAMICS if e["confirmed"]}

    def beside(n: int) -> str:
        return " and ".join(f"{literature.count(e, 'multiplications', n):,.0f} and "
                            f"{literature.count(e, 'additions', n):,.0f} of the {e['method']}"
                            for e in general.values())

    chains = tau[_chains(tau)]
    if len(chains):
        n = 6 if (chains.dof == 6).any() else int(chains.dof.max())
        at_n = chains[chains.dof == n].groupby(["method", "backend"])[columns].median().sort_index()
        formed = "; ".join(f"{method} on {backend} {m:,.0f} multiplications and {a:,.0f} additions"
                           for (method, backend), (m, a) in at_n.iterrows())
        out.append(Finding(
            "published",
            f"τ of a random {n}-joint chain after CSE: {formed} — beside the published counts for a general "
            f"{n}-link arm (Hollerbach 1980): {beside(n)}. The published counts are of a general arm, ours of one arm "
            "with numeric parameters, after CSE: compare the growth, not the constants.",
            [("tau", "τ against N")]))
    named = tau[~_chains(tau)]
    clauses, rows = [], []
    for robot, g in sorted(named.groupby("robot"), key=lambda item: (int(item[1].dof.iloc[0]), item[0])):
        n = int(g.dof.iloc[0])
        best = g.groupby(["method", "backend"])[columns].median().sort_values(columns[0]).iloc[0]
        (method, backend), (m, a) = best.name, best.values
        own = [e for e in literature.ARMS if e["robot"] == robot]
        mine = "; ".join(f"{e['method']} {e['multiplications']:,} and {e['additions']:,}"
                         + ("" if e["confirmed"] else " (quoted, not confirmed)") for e in own)
        clauses.append(f"{robot} (n = {n}): fewest from {method} on {backend}, {m:,.0f} multiplications and "
                       f"{a:,.0f} additions, against {mine + '; ' if mine else ''}{beside(n)} for a general arm")
        rows.append((anchor(robot, "tau"), _label(robot, "tau")))
    if clauses:
        out.append(Finding("published", "Operations of τ after CSE beside the published counts (multiplications "
                           "and additions; the general arm's from Hollerbach 1980: 150n − 48 and 131n − 48 for the "
                           "recursive Newton–Euler): " + "; ".join(clauses) + ".", rows))
    return out


def peers(table, draw: bool = True) -> list[Finding]:
    """Each peer that formed a target's terms on a robot, beside eombench's fastest and slowest routes of the same
    target on that robot (like with like): its time, the ratio to eombench's fastest, and its operations after CSE
    beside eombench's fewest; a peer's formation that failed is said with its status.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`~eombench.benchmarks.results.analysis.summary` of the current rows.
    draw : bool
        Whether to draw the figure (the peer's mark on each robot's band of eombench's routes).

    Returns
    -------
    list of Finding
        One per peer with a row that ran (a peer not applicable or unavailable everywhere has none).
    """
    comparisons = [peer_comparison(g) for _, g in table.groupby(["robot", "target"], sort=False)]
    comparisons = [c for c in comparisons if len(c)]
    if not comparisons:
        return []
    rows = pd.concat(comparisons, ignore_index=True)
    rows = rows[~_chains(rows) & ~rows.status.isin(REFUSED)]
    out = []
    order = {t: k for k, t in enumerate(TARGETS)}
    for peer, g in sorted(rows.groupby("peer"), key=lambda item: item[0]):
        g = g.assign(_order=g.target.map(order)).sort_values(["_order", "robot"])
        clauses, anchors, faster = [], [], []
        for _, t in g.groupby("_order", sort=True):
            ran = t[(t.status == "ok") & np.isfinite(t.ratio.astype(float))]
            failed = t[t.status != "ok"]
            terms = t.terms.iloc[0]
            parts = []
            if len(ran):
                each = "; ".join(f"{c.robot} {_seconds(c.seconds)} against {_seconds(c.ours_seconds)} of {c.ours}"
                                 for c in ran.itertuples())
                parts.append(f"{_span(ran.ratio)} the time of eombench's fastest route ({each})")
                counted = ran[np.isfinite(ran.peer_ops.astype(float)) & np.isfinite(ran.ours_fewest_ops.astype(float))
                              & (ran.ours_fewest_ops > 0)]
                if len(counted):
                    parts.append(f"{_span(counted.peer_ops / counted.ours_fewest_ops)} eombench's fewest operations "
                                 "after CSE")
                faster += [f"{terms} of {c.robot}" for c in ran.itertuples() if c.faster_than_all]
            parts += [f"on {c.robot} {_killed(c.status)}" for c in failed.itertuples()]
            if parts:
                clauses.append(f"for {terms}, " + ", ".join(parts))
                anchors += [(anchor(c.robot, c.target, "peers"), f"{_label(c.robot, c.target)} · peers")
                            for c in t.itertuples()]
        if not clauses:
            continue
        backend = g.backend.iloc[0]
        verdict = (f" It is faster than every eombench route on {_join(faster)}." if faster else
                   " It is faster than no eombench route." if any(g.status == "ok") else "")
        text = f"{peer} ({backend}) beside eombench, like with like: " + "; ".join(clauses) + "." + verdict
        figure = None
        if draw and any(g.status == "ok"):
            figure = Figure(f"finding_peer_{peer}", f"{peer} beside eombench's fastest and slowest routes",
                            plots.at_a_glance(_glance(table, g), only_peer=peer))
        out.append(Finding("peer", text, anchors, figure))
    return out


def _span(ratios) -> str:
    """``15×`` or ``6.1×–16.4×``: the least and the most of ``ratios``."""
    low, high = float(min(ratios)), float(max(ratios))
    return _times(low) if _times(low) == _times(high) else f"{_times(low)}–{_times(high)}"


def _killed(status: str) -> str:
    """How a peer's row that did not form is said: ``formation timeout``, ``error``."""
    kind = str(status).split(" ")[0]
    return f"formation {kind}" if kind in ("timeout", "memory") else kind


def glance(table):
    """:func:`~eombench.benchmarks.results.analysis.at_a_glance` of the catalogue robots of a summary ``table``,
    grouped by target (in :data:`~eombench.benchmarks.results.schema.TARGETS`' order), robots by DoF then name."""
    rows = at_a_glance(table[~_chains(table)]) if table is not None and len(table) else pd.DataFrame()
    if not len(rows):
        return rows
    dof = dict(zip(table.robot, table.dof))
    order = {t: k for k, t in enumerate(TARGETS)}
    keys = [(order.get(t, len(order)), dof.get(r) if dof.get(r) == dof.get(r) else math.inf, r)
            for t, r in zip(rows.target, rows.robot)]
    return rows.iloc[sorted(range(len(rows)), key=lambda k: keys[k])].reset_index(drop=True)


def _glance(table, comparison):
    """The at-a-glance rows (:func:`~eombench.benchmarks.results.analysis.at_a_glance`) of the robots and targets of
    one peer's ``comparison`` rows."""
    keys = set(zip(comparison.robot, comparison.target))
    glance = at_a_glance(table[[(r, t) in keys for r, t in zip(table.robot, table.target)]])
    return glance


def generated_code(measured, draw: bool = True) -> list[Finding]:
    """Per function of the generated code: on each robot (the catalogue's, then the random chains' largest N), the
    fastest generated route (method, backend, C build) in µs per state and its ratio to Pinocchio's C++ in the same
    run.

    Parameters
    ----------
    measured : pandas.DataFrame
        The rows of the evaluation stores (:func:`~eombench.reports.evaluation.load`).
    draw : bool
        Whether to draw the figure (time per state on the robots beside Pinocchio C++).

    Returns
    -------
    list of Finding
        One per function that was timed beside Pinocchio.
    """
    if measured is None or measured.empty:
        return []
    best = best_table(measured[measured.method != PINOCCHIO])
    if best.empty:
        return []
    best = best[best.batch_us.notna() & best.ratio.notna()]
    robots = [r for r in evaluation._robots(measured, chains=False)]
    chains = evaluation._robots(measured, chains=True)
    out = []
    for function in FUNCTIONS:
        symbol, algorithm = FUNCTION_WORDS[function]
        clauses, rows = [], []
        for robot in robots + chains[-1:]:
            g = best[(best.robot == robot) & (best.function == function)]
            if not len(g):
                continue
            b = g.sort_values(["batch_us", "method", "backend"]).iloc[0]
            clauses.append(f"on {robot}, {b.method} on {b.backend} ({b.build}) in {fmt(float(b.batch_us))} µs per "
                           f"state, {_times(b.ratio)} Pinocchio's {fmt(float(b.pinocchio_us))} µs")
            rows.append((anchor("evaluation", robot) if robot in robots else "evaluation-ratios",
                         f"evaluation · {robot}"))
        if not clauses:
            continue
        text = (f"Generated C of {symbol} ({function}) beside Pinocchio's C++ {algorithm} on the same states "
                "(× below 1: the generated code is faster): " + "; ".join(clauses) + ".")
        figure = (Figure(f"finding_evaluation_{function}", f"Generated {function} beside Pinocchio C++, µs per state",
                         evaluation.robot_times(measured, functions=(function,))) if draw and robots else None)
        out.append(Finding("evaluation", text, rows, figure))
    return out


def equivalence(now, draw: bool = True) -> list[Finding]:
    """Per target: how many formed cells were checked and found equivalent, the largest relative difference between
    any two methods' cells (their fingerprints) and of any cell from each engine, and every cell that is not
    equivalent by name; cells whose check ran out are counted as unknown, not as failed.

    Parameters
    ----------
    now : pandas.DataFrame
        The current rows.
    draw : bool
        Whether to draw the figure (the equivalence matrix of the robot with the most methods).

    Returns
    -------
    list of Finding
        One per target with a checked cell.
    """
    out = []
    for target in TARGETS:
        rows = plots._target(now, target)
        formed = rows[rows.status == "ok"]
        checked = formed[formed.check_status.isin(["ok", "failed"]) & formed.equivalent.notna()]
        if not len(checked):
            continue
        bad = checked[checked.equivalent != True]  # noqa: E712 - a NaN is not True either
        unknown = len(formed) - len(checked)
        methods = sorted(set(checked.method), key=lambda m: (plots.is_peer(m), m))
        robots = list(dict.fromkeys(checked.robot))
        pairwise, engines = [], {}
        for robot in robots:
            _, pairs, versus = plots.equivalence_tables(now, robot, target)
            values = pairs.to_numpy(dtype=float)
            off = values[~np.eye(len(values), dtype=bool)] if len(values) > 1 else values.ravel()
            pairwise += [v for v in off if np.isfinite(v)]
            for engine in versus.columns:
                found = versus[engine].dropna()
                if len(found):
                    engines[engine] = max(engines.get(engine, 0.0), float(found.max()))
        named = [m for m in methods if not plots.is_peer(m)]
        peer_names = [m for m in methods if plots.is_peer(m)]
        who = _count(len(named), "method") + (f" and {_count(len(peer_names), 'peer')}" if peer_names else "")
        named_robots = [r for r in robots if not _is_chain(r)]
        where = _join([w for w in (_count(len(named_robots), "robot"), _count(len(robots) - len(named_robots),
                                                                                "random chain")) if w])
        if len(bad):
            verdict = (f"{len(bad)} of {len(checked)} checked cells are NOT equivalent: "
                       + "; ".join(f"{r.robot} · {r.method} on {r.backend} · #{int(r.repetition) + 1}: {r.check}"
                                   for r in bad.itertuples()) + ".")
        else:
            verdict = f"all {len(checked)} checked cells ({who}, {where}) reduce to (10.9) and agree."
        parts = [f"Equivalence, {TARGET_WORDS[target]}: {verdict}"]
        if pairwise:
            parts.append(f"Methods × methods: the largest relative difference between two methods' results is "
                         f"{max(pairwise):.1e}.")
        if engines:
            parts.append("Methods × engines, the largest relative difference: "
                         + ", ".join(f"{ENGINE_NAMES.get(e, e)} {v:.1e}" for e, v in engines.items()) + ".")
        if unknown:
            parts.append(f"{unknown} formed cells whose check did not finish are unknown, not failed.")
        anchors = [(anchor(robot, target, "equivalence"), f"{_label(robot, target)} · equivalence") for robot in robots
                   if not _is_chain(robot)]
        if len(bad):
            anchors.append(("failures", "failures"))
        figure = None
        if draw:
            largest = max((r for r in robots if not _is_chain(r)), default=None,
                          key=lambda r: (checked[checked.robot == r].method.nunique(), r))
            if largest is not None:
                figure = Figure(f"finding_equivalence_{target}", f"{largest} · {TERMS[target]}: equivalence matrix",
                                plots.equivalence_matrix(now, largest, target=target))
        anchors = anchors or [(growth_anchor(target), f"growth · {TERMS[target]}")]     # the chains alone
        out.append(Finding("equivalence", " ".join(parts), anchors, figure))
    return out


KINDS = (fastest, smallest, floors, growth, published, peers, generated_code, equivalence)
"""The functions of the findings, in the order of the list."""


def compute(frame, measured=None, draw: bool = True) -> list[Finding]:
    """Every finding the stores support, numbered from 1.

    Parameters
    ----------
    frame : pandas.DataFrame
        :func:`~eombench.benchmarks.results.load.load_results` of the ``bench``/``scale`` stores (may be empty).
    measured : pandas.DataFrame, optional
        :func:`~eombench.reports.evaluation.load` of the ``evaluate`` stores.
    draw : bool
        Whether to draw the figures (the README's block needs the sentences only).

    Returns
    -------
    list of Finding
    """
    now = current(frame) if len(frame) else frame
    table = summary(now) if len(now) else None
    found: list[Finding] = []
    if table is not None and len(table):
        found += fastest(table, draw) + smallest(table, draw) + floors(table, draw) + growth(now, draw)
        found += published(now, draw)
        found += peers(table, draw)
    found += generated_code(measured, draw)
    if len(now):
        found += equivalence(now, draw)
    for number, finding in enumerate(found, start=1):
        finding.number = number
    return found


__all__ = ["Finding", "compute", "equivalence", "fastest", "floors", "generated_code", "glance", "growth",
           "growth_anchor", "peers", "published", "smallest"]
