"""The comparison report: a static site (``index.html``), Markdown (``report.md``), LaTeX (``report.tex``) and PDF
(``report.pdf``) of the same content.

``write_report(frame, out, formats)`` writes, for the results DataFrame of
:func:`~eombench.benchmarks.results.load.load_results`:

* ``index.html`` — one self-contained file: figures embedded as PNG data, no
  script, font or style from the network, so it opens from disk anywhere;
* ``report.md`` with its figures beside it in ``figures/`` (for issues and notes);
* ``report.tex`` — the tables as booktabs tables and the findings as an itemized list, a standalone document
  that includes ``figures/`` (:mod:`~eombench.reports.tex`);
* ``report.pdf`` — findings, tables and captioned figures on A4 landscape pages (:mod:`~eombench.reports.pdf`).

The order is the reader's: the **Findings** (:mod:`~eombench.reports.findings`: numbered sentences computed from
the rows, each with its figure and the tables it rests on), *at a glance* (per target and robot the fastest and
slowest rows and each peer as a multiple), then **per target** each robot's table (method × backend: status, median
time and spread, operation counts before and after CSE, the check), its peers beside eombench's fastest and
slowest rows and its bar chart; then **per robot** its equivalence matrices (one per target), constraints and
published counts; over the degrees of freedom of the random chains, time and size against N with the fitted
exponents and their confidence intervals; for the ``--target tau`` study, the multiplications and additions of τ
against N beside the published counts (:mod:`~eombench.reports.literature`); the evaluation section
(:mod:`~eombench.reports.evaluation`) when a store holds rows of ``eombench evaluate``; what failed, by cell; the
runs and their environment; older rows that a newer run replaced.  A cell that formed but whose check ran out is
"check timeout", never a formation timeout.  The content is built once as blocks (:mod:`~eombench.reports.render`)
that every format writes.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from eombench.benchmarks.harness.verify import MUJOCO_CONSTRAINED_TOL
from eombench.benchmarks.results.analysis import (
    fit_growth,
    formation_seconds,
    peer_comparison,
    scale_summary,
    stopped_at,
    summary,
)
from eombench.benchmarks.results.load import current
from eombench.benchmarks.results.schema import REFUSED, TARGETS, TERMS, TITLES
from eombench.reports import evaluation, findings, identification, literature, pdf, plots, render, tex
from eombench.reports.render import (
    Details,
    Figure,
    Findings,
    Heading,
    Items,
    Picture,
    Table,
    Text,
    anchor,
    figures_of,
    fmt,
)

FORMATS = ("html", "md", "tex", "pdf")


@dataclass
class Report:
    """What the report shows, built once and written in each format (``blocks``: the layout every format walks)."""

    generated: str
    stores: list[str]
    problems: list[str]
    runs: list[dict]
    glance: dict | None = None                            # {table, growth, figure}: the opening
    robots: list[dict] = field(default_factory=list)      # {name, dof, targets, figures, equivalence, ...}
    growth: dict | None = None                            # {table, figures} of the canonical form's chains
    growths: dict = field(default_factory=dict)           # target -> {table, figures}
    tau: dict | None = None                               # {table, literature, note, figures}
    evaluation: dict | None = None                        # {intro, robots, figures, ratios, chains_unfinished}
    identification: dict | None = None                    # {experiments, problems}: eombench identify
    findings: list = field(default_factory=list)          # of findings.Finding
    failures: list[str] = field(default_factory=list)
    superseded: list[dict] = field(default_factory=list)
    blocks: list = field(default_factory=list)


def _runs(frame) -> list[dict]:
    out = []
    for run_id, g in frame.groupby("run_id", sort=False, dropna=False):
        first = {k: (fmt(v) if v is None or (isinstance(v, float) and not math.isfinite(v)) else v)
                 for k, v in g.iloc[0].items()}
        run_id = fmt(run_id) if not isinstance(run_id, str) else run_id
        out.append({"run": run_id, "kind": first.get("kind"), "cells": len(g),
                    "from": str(g.finished_at.min())[:19], "to": str(g.finished_at.max())[:19],
                    "host": first.get("host"), "cpu": f"{first.get('cpu')} ({first.get('cpus')} cores)",
                    "python": first.get("python"),
                    "versions": f"sympy {first.get('sympy_version')}, symengine {first.get('symengine_version')}, "
                                f"casadi {first.get('casadi_version')}, numpy {first.get('numpy_version')}",
                    "eombench": f"{first.get('eombench_version')} @ {str(first.get('commit') or '?')[:12]}"})
    return out


MEDIAN, SPREAD, EQUATIONS, FLOOR = "median (s)", "min–max (s)", "equations (s)", "÷ floor (×)"
OPS_BEFORE, OPS_AFTER, TAU_OPS = "ops before CSE", "ops after CSE", "ops of τ after CSE"
VS_ENGINES = "largest difference from the engines"
SUMMARY_COLUMNS = ("method", "backend", "formed", "status", "runs", MEDIAN, SPREAD, EQUATIONS, FLOOR, OPS_BEFORE,
                   OPS_AFTER, TAU_OPS, "check", "equivalent", VS_ENGINES, "note")
"""The columns of a robot's table of one target: ``median (s)`` is the time of the target's terms
(``a, Γ, Q``; ``M, h, g``; ``τ``), the operations before and after CSE are of those terms (``–`` for ``tau``: see
``ops of τ after CSE``), ``equations (s)`` the time of the equations alone, ``÷ floor (×)`` the median of each
repetition's time over its floor (``floor_s``: the backend building the row's final expressions once).  A column
empty in every row is left out (:func:`~eombench.reports.render.shown_columns`), and so is ``formed`` where every
row formed the target's terms (the heading says which)."""


def _cell_status(row) -> str:
    """What happened to one row: ``ok``, ``formation timeout``/``formation memory`` (the formation was
    killed), ``check timeout`` (it formed, its check ran out; also ``check memory``, ``check error``),
    ``error``, ``skipped``; rows of older stores, where the limit covered the whole cell, say ``timeout``."""
    status = row.status
    derived = bool(getattr(row, "check_status_derived", True))
    check = getattr(row, "check_status", "")
    if status == "ok":
        return f"check {check}" if check in ("timeout", "memory", "error") else "ok"
    if status in ("timeout", "memory") and not derived:
        return f"formation {status}"
    return str(status)


def _check_text(c) -> str:
    """The check of a cell's rows: each ``check_status`` with its count, and the median ``check_s``
    (or the limit where it ran out)."""
    if "check_status" not in c:
        return "–"
    parts = []
    for status, g in c.groupby(c.check_status.fillna(""), sort=False):
        if not status:
            continue
        seconds = g.check_s.median() if "check_s" in g else float("nan")
        limit = g.check_timeout_s.max() if "check_timeout_s" in g else float("nan")
        detail = (f"limit {fmt(limit)} s" if status == "timeout" and math.isfinite(limit)
                  else f"{fmt(seconds)} s" if math.isfinite(seconds) else "")
        parts.append(status + (f" ×{len(g)}" if len(g) != len(c) else "") + (f" ({detail})" if detail else ""))
    return ", ".join(parts) or "–"


def _equivalent(ok):
    """True when every checked row is equivalent, False when one is not, None when none was checked (a
    check that ran out leaves its row unknown, not failed)."""
    checked = ok.equivalent.dropna()
    return None if not len(checked) else bool(checked.astype(bool).all())


def _robot_table(g) -> list[dict]:
    """One row per (method, backend) of one robot and one target (``g`` holds that target's rows)."""

    rows = []
    g = g.assign(_seconds=formation_seconds(g))
    for (method, backend), c in g.groupby(["method", "backend"], sort=False):
        if c.status.isin(REFUSED).all():              # never ran: said in one line below the table (_refused_text)
            continue
        ok = c[c.status == "ok"]
        counts = c.apply(_cell_status, axis=1).value_counts()
        status = "ok" if counts.get("ok", 0) == len(c) else ", ".join(f"{k} ×{v}" for k, v in counts.items())
        engines = [ok[f"vs_{e}"].max() for e in plots._engines(ok) if f"vs_{e}" in ok and ok[f"vs_{e}"].notna().any()]
        note = next((t for t in list(c.check) + list(c.error) if isinstance(t, str) and t), "")
        equivalent = _equivalent(ok)
        formed = next((t for t in c.get("terms", []) if isinstance(t, str) and t), "")
        rows.append({
            "method": method, "backend": backend, "formed": formed, "status": status, "runs": len(ok),
            MEDIAN: fmt(ok._seconds.median()) if ok._seconds.notna().any() else "–",
            SPREAD: (f"{fmt(ok._seconds.min())}–{fmt(ok._seconds.max())}" if len(ok) > 1 else "–"),
            EQUATIONS: fmt(ok.equations_s.median()),
            FLOOR: (fmt((ok._seconds / ok.floor_s).median(), ".2f")
                    if "floor_s" in ok and ok.floor_s.notna().any() else "–"),
            OPS_BEFORE: fmt(ok.ops_before_cse.median(), ",.0f"),
            OPS_AFTER: fmt(ok.ops_after_cse.median(), ",.0f"),
            TAU_OPS: fmt(ok.ops_equations_after_cse.median(), ",.0f"),
            "check": _check_text(c),
            "equivalent": fmt(equivalent),
            VS_ENGINES: fmt(max(engines), ".1e") if engines else "–",
            "note": note,
            "_rank": ok._seconds.median() if len(ok) else math.inf,
        })
    rows.sort(key=lambda r: (r["_rank"] if math.isfinite(r["_rank"]) else math.inf))
    return rows


PEER_NOTE = ("like with like: each peer beside eombench's fastest and slowest rows of the same target (mhg: M, h = "
             "C q̇ and g; τ: the inverse dynamics), each timed from the robot model to those terms; operations after "
             "CSE by the same counter for every row (the canonical form has no peer: its section says why).")


def constrained_note(g) -> str | None:
    """For a constrained robot (mobility below its coordinates): what (10.40) adds to the check, and the
    largest differences of the cells' constrained accelerations from Pinocchio and MuJoCo."""

    if "mobility" not in g or not g.mobility.notna().any():
        return None
    dof, mobility = int(g.dof.dropna().iloc[0]), int(g.mobility.dropna().iloc[0])
    worst = {e: g[f"qdd_vs_{e}"].max() for e in ("pinocchio", "mujoco")
             if f"qdd_vs_{e}" in g and g[f"qdd_vs_{e}"].notna().any()}
    seen = "; ".join(f"{e} {v:.1e}" for e, v in worst.items()) or "none recorded"
    return (f"A constrained mechanism (10.40): {dof} coordinates of its tree, mobility {mobility}. Each cell forms "
            "(10.40) with the multipliers of the cuts; its check adds the multiplier terms (−∂f/∂q, exactly the "
            "harness's own constraint Jacobian) and the accelerations of the KKT system at consistent states, "
            "against Pinocchio's constraint dynamics (part of the verdict) and beside MuJoCo's equality "
            "constraints, which are soft: with the stiffest settings MuJoCo accepts they differ from the hard "
            f"constraint by up to its stated tolerance {MUJOCO_CONSTRAINED_TOL:g} (its regularizer, 1e-4 of the "
            f"constraint-space inertia's diagonal). Largest differences of the accelerations seen here: {seen}.")


def _peer_table(g) -> tuple[list[dict], list[str]]:
    """The peers of one robot and target beside eombench's fastest and slowest rows of that target, and the
    plain sentences for a peer faster than every eombench row."""

    rows, plain = [], []
    for _, c in peer_comparison(summary(g)).iterrows():
        ok = c.status == "ok" and math.isfinite(c.ratio)
        if c.status in REFUSED:
            continue
        rows.append({"peer": c.peer, "backend": c.backend, "forms": c.terms, "status": c.status,
                     "peer (s)": fmt(c.seconds) if ok else "–", "eombench's fastest": c.ours,
                     "fastest (s)": fmt(c.ours_seconds),
                     "peer / fastest (×)": fmt(c.ratio, ",.3g") if ok else "–",
                     "eombench's slowest": c.slowest, "slowest (s)": fmt(c.slowest_seconds),
                     "peer ops after CSE": fmt(c.peer_ops, ",.0f") if ok else "–",
                     "eombench's fewest ops after CSE": fmt(c.ours_fewest_ops, ",.0f"),
                     "note": "faster than every eombench row" if c.faster_than_all else str(c.error or "")})
        if c.faster_than_all:
            plain.append(f"{c.peer} forms {c.terms} of {c.robot} faster than every eombench row: {fmt(c.seconds)} s, "
                         f"against {fmt(c.ours_seconds)} s for eombench's fastest ({c.ours}).")
    return rows, plain


def _refused_text(g) -> str:
    """The peers that did not run for this target, with their reasons (one line per reason)."""

    refused = g[g.status.isin(REFUSED)]
    lines = []
    for (status, error), r in refused.groupby(["status", refused.error.fillna("")], sort=False):
        why = error.split(": ", 1)[1] if ": " in error and " cannot " in error.split(": ", 1)[0] else error
        lines.append(f"{status}: {', '.join(dict.fromkeys(r.method))} — {why}")
    return "; ".join(dict.fromkeys(lines))


def _exponent(row, name: str, fallback=None) -> str:
    """``k [low, high]`` from a scale_summary row (``name``, ``name_low``, ``name_high``), or ``fallback``
    (a :class:`~eombench.benchmarks.runner.bench.Growth`) when the summary has no interval."""
    k, low, high = (getattr(row, f, float("nan")) for f in (name, f"{name}_low", f"{name}_high"))
    if all(isinstance(v, (int, float)) and math.isfinite(v) for v in (k, low, high)):
        return f"{k:.2f} [{low:.2f}, {high:.2f}]"
    if fallback is not None and math.isfinite(fallback.exponent):
        return str(fallback)
    return fmt(k, ".2f")


def _check_ran_out_text(g) -> str:
    late = plots._check_ran_out(g)
    if not len(late):
        return ""
    sizes = ", ".join(str(int(d)) for d in sorted(late.dof.dropna().unique()))
    return f"check ran out at N = {sizes}"


def _growth_table(chains) -> list[dict]:
    table = scale_summary(chains)
    seconds = chains.assign(_seconds=formation_seconds(chains))
    rows = []
    for r in table.itertuples():
        g = seconds[(seconds.method == r.method) & (seconds.backend == r.backend)]
        ok = g[g.status == "ok"]
        per_n = ok.groupby("dof")
        size = "ops_after_cse" if ok.ops_after_cse.notna().any() else "ops_equations_after_cse"
        t = per_n["_seconds"].median().dropna()
        z = per_n[size].median().dropna()
        summary_check = getattr(r, "check", "")
        rows.append({"method": r.method, "backend": r.backend, "largest N": fmt(r.n_max, "d"),
                     "s at largest N": fmt(r.seconds_at_n_max),
                     "time exponent": _exponent(r, "time_exponent", fit_growth(t.index, t.values)),
                     "size exponent": _exponent(r, "size_exponent", fit_growth(z.index, z.values)),
                     "equivalent": fmt(_equivalent(ok)),
                     "check": (summary_check if isinstance(summary_check, str) and summary_check
                               else _check_ran_out_text(g)),
                     "stopped": r.stopped or ""})
    return rows


def _tau_table(tau) -> list[dict]:
    """Per (method, backend) of the ``--target tau`` study: largest N formed, multiplications and additions
    of τ after CSE at N = 6 (the size the literature tabulates) and their fitted growth, the check, and
    where the formation stopped."""

    rows = []
    for (method, backend), g in tau.groupby(["method", "backend"], sort=True):
        ok = g[g.status == "ok"]
        row = {"method": method, "backend": backend, "largest N": fmt(int(ok.dof.max()) if len(ok) else None, "d")}
        for sign, kind in (("×", "multiplications"), ("+", "additions")):
            column = plots.TAU_COUNTS[kind]
            values = (ok.groupby("dof")[column].median().dropna() if column in ok and len(ok)
                      else ok.dof.iloc[0:0].astype(float))
            row[f"{sign} at N = 6"] = fmt(float(values[6]) if 6 in values.index else None, ",.0f")
            row[f"{sign} exponent"] = str(fit_growth(values.index, values.values))
        row["check"] = _check_ran_out_text(g) or _check_text(g)
        row["stopped"] = stopped_at(g)
        rows.append(row)
    return rows


def _published(robot: str, g) -> list[dict]:
    """:func:`~eombench.reports.literature.arm_table` of ``robot``: its published counts beside the median
    multiplications and additions of τ after CSE of each of its ``tau`` rows."""
    columns = list(plots.TAU_COUNTS.values())
    if not all(c in g for c in columns):
        return []
    tau = plots._target(g, "tau")
    ok = tau[tau.status == "ok"].dropna(subset=columns)
    formed = [{"method": method, "backend": backend,
               **{kind: float(c[column].median()) for kind, column in plots.TAU_COUNTS.items()}}
              for (method, backend), c in ok.groupby(["method", "backend"], sort=True)]
    return literature.arm_table(robot, formed) if formed else []


TAU_TITLE = "Inverse dynamics τ: operations after CSE against N"


def _refused_once(rows) -> list[str]:
    """The peers that did not run for one target, one sentence per reason with the robots it holds for — said once
    for the target, not under every robot's table."""
    refused = rows[rows.status.isin(REFUSED)]
    lines = []
    for (status, error), r in refused.groupby(["status", refused.error.fillna("")], sort=False):
        why = error.split(": ", 1)[1] if ": " in error and " cannot " in error.split(": ", 1)[0] else error
        robots = ", ".join(dict.fromkeys(r.robot))
        lines.append(f"{status}: {', '.join(dict.fromkeys(r.method))} — {why} ({robots})")
    return list(dict.fromkeys(lines))


def _robots_of(now) -> list[tuple[str, object]]:
    """The robots the report has sections for (catalogue robots and single chains; the chains of a scale run are
    shown as growth), by degrees of freedom then name."""
    chains = now.robot.str.startswith("chain:")
    out = []
    for robot, g in now.groupby("robot", sort=False):
        if robot.startswith("chain:") and (chains.sum() > len(g) or (g.target == "tau").all()):
            continue
        out.append((robot, g))
    return sorted(out, key=lambda item: (item[1].dof.min() if item[1].dof.notna().any() else math.inf, item[0]))


def build(frame, stores: list[str], tol: float = 1e-8) -> Report:
    """Gather the content (tables and matplotlib figures) of the report, and lay it out as blocks: Findings, at a
    glance, per target (each robot's table, peers and chart), per robot (its equivalence matrices, constraints,
    published counts), the random chains, the τ study, the evaluation, then the failures, the runs and the rows
    that newer runs replaced."""
    now = current(frame)
    report = Report(generated=datetime.now(UTC).isoformat(timespec="seconds"), stores=stores,
                    problems=list(frame.attrs.get("problems", [])), runs=_runs(frame))
    robots = _robots_of(now)
    for robot, g in robots:
        dof = int(g.dof.dropna().iloc[0]) if g.dof.notna().any() else None
        safe = robot.replace(":", "_").replace("/", "_")
        sections, figures = [], []
        for target in TARGETS:
            t = plots._target(g, target)
            if not len(t):
                continue
            peers, plain = _peer_table(t)
            table = _robot_table(t)
            if all(r["formed"] in ("", TERMS[target]) for r in table):
                for r in table:
                    r["formed"] = ""                   # the heading names the target's terms
            sections.append({"target": target, "title": TITLES[target], "table": table, "peers": peers,
                             "plain": plain, "refused": _refused_text(t),
                             "figure": Figure(f"{safe}_times" + ("" if target == "canonical" else f"_{target}"),
                                              f"{robot}: formation of {TERMS[target]}",
                                              plots.robot_bars(frame, robot, target))})
            if (t.status == "ok").any():
                figures.append((target, Figure(f"{safe}_equivalence" + ("" if target == "canonical" else f"_{target}"),
                                               f"{robot} · {TERMS[target]}: equivalence matrix",
                                               plots.equivalence_matrix(frame, robot, tol, target))))
        report.robots.append({"name": robot, "dof": dof, "targets": sections, "figures": [f for _, f in figures],
                              "equivalence": figures, "constrained": constrained_note(g),
                              "published": _published(robot, g)})
    on_chains = now[now.robot.str.startswith("chain:")]
    for target in ("canonical", "mhg"):
        chains = plots._target(on_chains, target)
        if chains[chains.status == "ok"].dof.nunique() >= 3:
            suffix = "" if target == "canonical" else f"_{target}"
            report.growths[target] = {
                "table": _growth_table(chains),
                "figures": [Figure(f"growth_time{suffix}", f"Formation time of {TERMS[target]} against N",
                                   plots.time_against_dof(chains, target)),
                            Figure(f"growth_size{suffix}", f"Size of {TERMS[target]} against N",
                                   plots.size_against_dof(chains, target))]}
    report.growth = report.growths.get("canonical")
    tau = plots._target(on_chains, "tau")
    if len(tau):
        report.tau = {
            "table": _tau_table(tau), "literature": literature.table(), "note": literature.note(),
            "figures": [Figure("tau_operations", TAU_TITLE, plots.tau_operations_against_dof(tau))]}
    report.glance = _glance(now, report)
    measured = evaluation.load(frame.attrs.get("evaluation", []))
    report.problems += measured.attrs.get("problems", [])
    report.evaluation = evaluation.build(measured)
    if report.evaluation:
        report.runs += _runs(evaluation.cells(measured))
    report.identification = identification.build(frame.attrs.get("identification", []))
    if report.identification:
        report.problems += report.identification["problems"]
    report.findings = findings.compute(frame, measured)
    for r in now.itertuples():
        where = f"{r.robot} · {r.method} · {r.backend} · #{int(r.repetition) + 1} · {r.target}"
        if r.status == "error":
            report.failures.append(f"{where}: error: {r.error}")
        elif r.equivalent is False:
            report.failures.append(f"{where}: not equivalent: {r.check}")
    report.failures += identification.error_text(report.identification)
    old = frame[~frame["current"]]
    report.superseded = [{"cell": f"{r.robot} · {r.method} · {r.backend} · #{int(r.repetition) + 1} · {r.target}",
                          "status": r.status,
                          "seconds": fmt(formation_seconds(old.loc[[r.Index]]).iloc[0]), "run": r.run_id,
                          "finished": str(r.finished)} for r in old.itertuples()]
    report.blocks = _layout(report, now)
    return report


GLANCE_COLUMNS = ("forms", "robot", "eombench's fastest", "fastest (s)", "eombench's slowest", "slowest / fastest (×)",
                  "peers (time / eombench's fastest, ×)")


def _glance(now, report: Report) -> dict | None:
    """The opening: per target and robot (grouped by target, robots by DoF), eombench's fastest row, its slowest (as a
    multiple) and each peer (as a multiple of the fastest), the growth exponents of the random chains, and one figure
    of it all."""
    shown = {r["name"] for r in report.robots}
    glance = findings.glance(summary(now[now.robot.isin(shown)]))
    if not len(glance):
        return None
    rows = []
    for r in glance.itertuples():
        peers = "; ".join(f"{name} {fmt(ratio, ',.3g')}×" if status == "ok" and math.isfinite(ratio) else
                          f"{name} {status}" for name, (_, ratio, status) in r.peers.items())
        rows.append({"forms": r.terms, "robot": r.robot, "eombench's fastest": r.fastest,
                     "fastest (s)": fmt(r.fastest_seconds), "eombench's slowest": r.slowest,
                     "slowest / fastest (×)": fmt(r.slowest_ratio, ",.3g"),
                     "peers (time / eombench's fastest, ×)": peers or "–"})
    growth = [{k: row[k] for k in ("method", "backend", "largest N", "time exponent", "size exponent")}
              for row in (report.growth or {}).get("table", [])]
    return {"table": rows, "growth": growth,
            "figure": Figure("at_a_glance", "At a glance: each robot's fastest and slowest eombench row beside the "
                             "peers", plots.at_a_glance(glance))}


NUMERIC = {"peer (s)", "fastest (s)", "slowest (s)", "peer / fastest (×)", "peer ops after CSE",
           "eombench's fewest ops after CSE", "runs", MEDIAN, SPREAD, EQUATIONS, FLOOR, OPS_BEFORE, OPS_AFTER, TAU_OPS,
           VS_ENGINES, "largest N", "s at largest N", "time exponent", "size exponent", "cells",
           "slowest / fastest (×)",
           "× at N = 6", "+ at N = 6", "× exponent", "+ exponent", "× at n = 6", "+ at n = 6"}
INTRO = ("Each cell forms the terms of its target — canonical: a, Γ, Q (eombench's methods alone); mhg: M, h = C q̇, "
         "g; tau: the inverse dynamics τ; regressor: Y of τ = Y π, π the bodies' standard parameters (eombench's "
         "methods alone, checked τ = Y π and against Pinocchio's computeJointTorqueRegressor) — and rows are compared "
         "only within a target. Every cell ran in a fresh process. Indices (repetitions #, coordinates) count from 1.")
FINDINGS_NOTE = ("Computed from the stores by eombench.reports.findings, each with the tables it rests on; a finding "
                 "the stores cannot support is left out.")
GLANCE_NOTE = ("grouped by target, robots by degrees of freedom: eombench's fastest (method, backend) row and its "
               "time, the slowest row as a multiple of it, and each peer's time as a multiple of it — only rows of one "
               "target are compared; the sections below have every row")
GLANCE_GROWTH = "Growth with the number of joints N of random chains (exponent k of t ≈ c·N^k, 95 % interval):"
GROWTH_NOTE = ("exponent k of t ≈ c·N^k and ops ≈ c·N^k, least squares in log-log over N ≥ 3, with its 95 % "
               "confidence interval [low, high]; “check ran out”: the formation finished (its time counts) but "
               "the harness's check and operation counting did not, so its equivalence is unknown")
TAU_NOTE = ("eombench scale --target tau: only the inverse dynamics τ(q, q̇, q̈) is formed and timed; counted after "
            "CSE on one graph (an integer power as the multiplications of repeated squaring, a factor −1 free, "
            "x − y one addition); k as above")
CANONICAL_NOTE = "No peer forms the Christoffel symbols Γ of (10.9): the canonical form has eombench's methods alone."


def _layout(report: Report, now) -> list:
    """The report as blocks (:mod:`~eombench.reports.render`), in the order a reader asks: findings, at a glance,
    per target, per robot, then the machinery."""
    b: list = [Heading(1, "eombench — formation of the equations of motion (10.9): comparison report"),
               Text(f"generated {report.generated} from {', '.join(report.stores)}. {INTRO}", "muted")]
    if report.problems:
        b += [Heading(2, "Problems reading the stores", "problems"), Items(report.problems, "warn")]
    if report.findings:
        b += [Heading(2, "Findings", "findings"), Text(FINDINGS_NOTE, "muted"), Findings(report.findings)]
    if report.glance:
        g = report.glance
        b += [Heading(2, "At a glance", "at-a-glance"), Text(GLANCE_NOTE, "muted"),
              Table(g["table"], GLANCE_COLUMNS, NUMERIC, "at-a-glance-table",
                    "At a glance: per target and robot, eombench's fastest and slowest rows and the peers"),
              Picture(g["figure"])]
        if g["growth"]:
            b += [Text(GLANCE_GROWTH, "muted"), Table(g["growth"], numeric=NUMERIC, caption="Growth exponents "
                                                     "of the random chains (95 % intervals)")]
    for target in TARGETS:
        parts = [(r, t) for r in report.robots for t in r["targets"] if t["target"] == target]
        if not parts:
            continue
        b += [Heading(2, f"{TITLES[target][0].upper()}{TITLES[target][1:]} (--target {target})", anchor(target))]
        if target == "canonical":
            b.append(Text(CANONICAL_NOTE, "muted"))
        elif any(t["peers"] for _, t in parts):
            b.append(Text(f"The peers: {PEER_NOTE}", "muted"))
        of_target = plots._target(now, target)
        refused = _refused_once(of_target[of_target.robot.isin([r["name"] for r, _ in parts])])
        if refused and target != "canonical":
            b += [Text("Peers that did not run for this target:", "muted"), Items(refused, "muted")]
        for robot, t in parts:
            name = robot["name"]
            b.append(Heading(3, f"{name} ({robot['dof']} DoF): {TERMS[target]}"))
            b += [Text(line, "strong") for line in t["plain"]]
            b.append(Table(t["table"], SUMMARY_COLUMNS, NUMERIC, anchor(name, target),
                           f"{name}: formation of {TERMS[target]}, per method and backend"))
            if t["peers"]:
                b += [Heading(4, f"{name}: the peers beside eombench"),
                      Table(t["peers"], numeric=NUMERIC, id=anchor(name, target, "peers"),
                            caption=f"{name}: the peers beside eombench's fastest and slowest rows, {TERMS[target]}")]
            b.append(Picture(t["figure"]))
    for robot in report.robots:
        name = robot["name"]
        b.append(Heading(2, f"{name} ({robot['dof']} DoF)", anchor(name)))
        if robot.get("constrained"):
            b.append(Text(robot["constrained"], "note"))
        for target, figure in robot["equivalence"]:
            b.append(Picture(figure, anchor(name, target, "equivalence")))
        if robot.get("published"):
            b += [Heading(3, f"{name}: τ beside the published count"), Text(literature.ARM_NOTE, "muted"),
                  Table(robot["published"], id=anchor(name, "tau", "published"),
                        caption=f"{name}: operations of τ beside the published count")]
    for target, growth in report.growths.items():
        b += [Heading(2, f"Growth with the number of joints (random chains): {TERMS[target]}",
                      anchor("growth", target)),
              Text(GROWTH_NOTE, "muted"),
              Table(growth["table"], numeric=NUMERIC, caption=f"Growth of {TERMS[target]} with N: exponents with "
                    "95 % intervals")]
        b += [Picture(f) for f in growth["figures"]]
    if report.tau:
        b += [Heading(2, TAU_TITLE, "tau"), Text(TAU_NOTE, "muted"),
              Table(report.tau["table"], numeric=NUMERIC, caption="τ after CSE of the random chains: at N = 6 and "
                    "the growth")]
        b += [Picture(f) for f in report.tau["figures"]]
        b += [Text(report.tau["note"], "muted"),
              Heading(3, "Published counts for a general n-link arm (Hollerbach 1980)"),
              Table(report.tau["literature"], numeric=NUMERIC, id="tau-published",
                    caption="Published operation counts of the inverse dynamics of a general n-link arm")]
    if report.evaluation:
        b += evaluation.blocks(report.evaluation)
    if report.identification:
        b += identification.blocks(report.identification)
    if report.failures:
        b += [Heading(2, "Failures", "failures"), Items(report.failures, "bad")]
    b += [Heading(2, "Runs", "runs"), Table(report.runs, numeric={"cells"}, caption="The runs and their machines")]
    if report.superseded:
        b += [Heading(2, "Older results", "older"),
              Details(f"{len(report.superseded)} rows replaced by a newer run of the same cell",
                      [Table(report.superseded, caption="Rows replaced by a newer run of the same cell")])]
    return b


def _render_png(report: Report, dpi: int = 110) -> None:
    for f in figures_of(report.blocks):
        buffer = io.BytesIO()
        f.figure.savefig(buffer, format="png", dpi=dpi)
        f.png = buffer.getvalue()


# ---------------------------------------------------------------------------
# HTML and Markdown (the papers' formats: :mod:`.tex`, :mod:`.pdf`)
# ---------------------------------------------------------------------------

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto; max-width: 78em;
       padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; } h3 { margin-top: 1.5em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0 1em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.nowrap { white-space: nowrap; }
.bad { color: #b00020; font-weight: 600; } .warn { color: #8a5a00; } .ok { color: #1b7f3b; }
img { max-width: 100%; height: auto; display: block; margin: 0.5em 0 0.3em; }
figure { margin: 0 0 1.5em; } figcaption { color: #555; font-size: 0.9em; }
.note { max-width: 60em; font-size: 0.9em; } .muted { color: #666; font-size: 0.9em; }
ol.findings > li { margin-bottom: 1.2em; } ol.findings p { margin: 0.2em 0; max-width: 60em; }
p.rows { color: #555; font-size: 0.9em; }
"""


def to_html(report: Report) -> str:
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>eombench report</title>"
            f"<style>{STYLE}</style></head><body>\n{render.to_html(report.blocks)}\n</body></html>")


def to_markdown(report: Report) -> str:
    return render.to_markdown(report.blocks)


def write_report(frame, out: str | Path, formats=("html", "md"), stores: list[str] | None = None,
                 tol: float = 1e-8) -> dict[str, Path]:
    """Write the report in ``formats`` (some of :data:`FORMATS`) under ``out``; returns the paths written:
    ``index.html``, ``report.md`` and ``report.tex`` (with ``figures/``), ``report.pdf``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if stores is None:
        stores = sorted({*(frame["store"] if "store" in frame else ()), *frame.attrs.get("evaluation", []),
                         *frame.attrs.get("identification", [])})
    report = build(frame, stores, tol)
    _render_png(report)
    written: dict[str, Path] = {}
    if "html" in formats:
        written["html"] = out / "index.html"
        written["html"].write_text(to_html(report), encoding="utf-8")
    if "md" in formats or "tex" in formats:
        folder = out / "figures"
        folder.mkdir(exist_ok=True)
        for f in figures_of(report.blocks):
            (folder / f"{f.name}.png").write_bytes(f.png)
    if "md" in formats:
        written["md"] = out / "report.md"
        written["md"].write_text(to_markdown(report), encoding="utf-8")
    if "tex" in formats:
        written["tex"] = out / "report.tex"
        written["tex"].write_text(tex.document(report.blocks), encoding="ascii")
    if "pdf" in formats:
        _render_png(report, dpi=pdf.DPI)               # sharper figures for print
        written["pdf"] = out / "report.pdf"
        pdf.write(report.blocks, written["pdf"])
    return written


__all__ = ["FORMATS", "Report", "build", "to_html", "to_markdown", "write_report"]
