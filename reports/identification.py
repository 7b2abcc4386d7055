"""The report's identification section: what ``eombench identify`` measured, from its store
(``identification.jsonl``, :data:`~eombench.benchmarks.results.schema.IDENTIFICATION_FILENAME`).

Per experiment (robot, method, backend, seed; the newest row of each): the base parameters and the standard ones,
the trajectory's condition number before and after its design, and at each noise level the largest error of the
identified base parameters against their true values ``K π`` of the file, their median relative error and the
torques' residual; whether zero noise recovered them; the table of every base parameter (true, identified, error)
behind a disclosure; and two figures: identified against true (every base parameter, each noise level) and the
torque residuals ``τ − W_b π̂_b`` along the trajectory at the largest noise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eombench.benchmarks.results.store import read_records
from eombench.reports import plots
from eombench.reports.render import Details, Figure, Heading, Items, Picture, Table, Text, anchor, fmt

TITLE = "Identification of the base parameters"
INTRO = ("eombench identify: an exciting trajectory (a finite Fourier series per joint, its condition number of "
         "Y_b minimized within the joints' limits), Pinocchio's inverse dynamics of the file's robot along it with "
         "Gaussian noise (a share of each joint's RMS torque), least squares for the base parameters π_b, each "
         "against its true value K π of the file. At zero noise the base parameters come back to rounding: Y_b and "
         "K checked against Pinocchio's dynamics of the same file.")
KEY = ("robot", "method", "backend", "seed")


def load(paths) -> tuple[list[dict], list[str]]:
    """The newest row of each experiment in the identification stores at ``paths``, and the lines skipped."""
    newest: dict[tuple, dict] = {}
    problems: list[str] = []
    for path in paths:
        rows, skipped = read_records(Path(path))
        problems += skipped
        for row in rows:
            if all(k in row for k in ("robot", "estimates", "true")):
                newest[tuple(row.get(k) for k in KEY)] = row
            else:
                problems.append(f"{path}: a line is not a row of 'eombench identify'; skipped")
    return list(newest.values()), problems


def _summary(row: dict) -> list[dict]:
    out = []
    for e in row["estimates"]:
        finite = [x for x in e["relative_errors"] if x is not None]
        out.append({"noise": fmt(e["noise"]), "largest error / largest true value": fmt(e["largest_error"], ".2e"),
                    "median relative error": fmt(float(np.median(finite)) if finite else None, ".2e"),
                    "torque residual RMS per joint": ", ".join(fmt(r) for r in e["residual_rms"]),
                    "RMS torque per joint": ", ".join(fmt(r) for r in e["torque_rms"])})
    return out


def _parameters(row: dict) -> list[dict]:
    out = []
    for b, (name, true) in enumerate(zip(row["base"], row["true"])):
        entry = {"": str(b + 1), "base parameter": name, "true": fmt(true, ".6g")}
        for e in row["estimates"]:
            error = e["relative_errors"][b]
            entry[f"noise {fmt(e['noise'])}"] = fmt(e["identified"][b], ".6g")
            entry[f"error at {fmt(e['noise'])}"] = (fmt(error, ".2e") if error is not None else
                                                    f"abs {abs(e['identified'][b] - true):.2e}")
        out.append(entry)
    return out


def true_against_identified(row: dict):
    """Above, each base parameter's true value and its identified values, one marker per noise level, on a
    symmetric logarithmic axis (the values span orders of magnitude and both signs); below, each one's error: relative
    to its true value, or (a hollow marker) relative to the largest true value where its own is zero."""
    figure = plots._figure(7.5, 5.6)
    top, bottom = figure.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    true = np.asarray(row["true"], dtype=float)
    index = np.arange(1, len(true) + 1)
    scale = float(np.max(np.abs(true))) or 1.0
    top.bar(index, true, width=0.8, color="0.85", edgecolor="0.6", linewidth=0.5, label="true (K π of the file)")
    for k, (e, marker) in enumerate(zip(row["estimates"], "o^sDv")):
        colour = f"C{k}"
        identified = np.asarray(e["identified"], dtype=float)
        top.scatter(index, identified, marker=marker, s=18, facecolors="none", edgecolors=colour,
                    label=f"identified, noise {e['noise']:g}")
        error = np.abs(identified - true)
        relative = np.where(true != 0, error / np.where(true != 0, np.abs(true), 1.0), np.nan)
        floor = 1e-17
        bottom.scatter(index, np.maximum(relative, floor), marker=marker, s=18, color=colour,
                       label=f"noise {e['noise']:g}")
        zeros = true == 0
        bottom.scatter(index[zeros], np.maximum(error[zeros] / scale, floor), marker=marker, s=18,
                       facecolors="none", edgecolors=colour)
    top.set_yscale("symlog", linthresh=1e-4 * scale)
    top.set_ylabel(r"$\pi_b$ and $\hat\pi_b$")
    top.set_title(f"{row['robot']}: {row['base_parameters']} base parameters, true and identified")
    top.legend(fontsize=7)
    bottom.set_yscale("log")
    bottom.set_ylabel("error")
    bottom.set_xlabel("base parameter (from 1)")
    bottom.legend(fontsize=7)
    return figure


def torque_residuals(row: dict):
    """``τ − W_b π̂_b`` of each joint along the trajectory at the largest noise level."""
    figure = plots._figure(7.0, 4.2)
    ax = figure.add_subplot()
    estimate = max(row["estimates"], key=lambda e: e["noise"])
    residuals = np.asarray(estimate["residuals"], dtype=float)
    times = np.asarray(row["times"], dtype=float)
    for j in range(residuals.shape[1]):
        ax.plot(times, residuals[:, j], linewidth=0.8, label=f"joint {j + 1} (RMS {estimate['residual_rms'][j]:.2g})")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\tau - W_b\,\hat\pi_b$ (N m or N)")
    ax.set_title(f"{row['robot']}: torque residuals at noise {estimate['noise']:g} of the RMS torque")
    ax.legend(fontsize=7, ncol=2)
    return figure


def build(paths) -> dict | None:
    """The section's content from the stores at ``paths``, or ``None`` without a row."""
    rows, problems = load(paths)
    if not rows:
        return None
    experiments = []
    for row in sorted(rows, key=lambda r: (r.get("dof", 0), r["robot"], r["method"], r["backend"])):
        safe = anchor(row["robot"], row["method"], row["backend"])
        zero = row.get("zero_noise")
        checks = [f"{'ok' if c['ok'] else 'FAILS'}: {c['name']} ({c['detail']})" for c in row.get("checks", [])]
        if zero:
            checks.insert(0, f"{'ok' if zero['ok'] else 'FAILS'}: zero noise recovers the base parameters to "
                             f"{zero['tol']:g} of the largest true value ({zero['detail']})")
        experiments.append({
            "row": row, "id": anchor("identification", safe),
            "text": (f"{row['robot']} ({row['dof']} DoF): {row['base_parameters']} base parameters of "
                     f"{row['standard_parameters']} standard ones (Y by {row['method']} on {row['backend']}); "
                     f"{row['harmonics']} harmonics per joint, period {row['trajectory']['period']:g} s, "
                     f"{row['samples']} samples; condition number of Y_b along the trajectory "
                     f"{fmt(row['condition_initial'], '.4g')} before its design, {fmt(row['condition'], '.4g')} "
                     f"after ({row['optimizer']})."),
            "summary": _summary(row), "parameters": _parameters(row), "checks": checks,
            "figures": [Figure(f"identification_{safe}_true", f"{row['robot']}: identified against true base "
                               "parameters", true_against_identified(row)),
                        Figure(f"identification_{safe}_residuals", f"{row['robot']}: torque residuals",
                               torque_residuals(row))]})
    return {"experiments": experiments, "problems": problems}


def blocks(section: dict) -> list:
    """The section as the report's blocks."""
    out = [Heading(2, TITLE, "identification"), Text(INTRO, "muted")]
    for x in section["experiments"]:
        row = x["row"]
        out += [Heading(3, f"{row['robot']} · {row['method']} on {row['backend']}", x["id"]), Text(x["text"]),
                Table(x["summary"], id=anchor(x["id"], "errors"),
                      caption=f"{row['robot']}: the identified base parameters' errors at each noise level")]
        if x["checks"]:
            out.append(Items(x["checks"], "" if all(c.startswith("ok") for c in x["checks"]) else "bad"))
        out += [Picture(f) for f in x["figures"]]
        out.append(Details(f"every base parameter of {row['robot']}, true and identified",
                           [Table(x["parameters"], caption=f"{row['robot']}: every base parameter, true (K π of the "
                                                           "file) and identified at each noise level")]))
    return out


def error_text(section: dict | None) -> list[str]:
    """The experiments whose zero-noise recovery or checks failed, one sentence each (the report's failures)."""
    if not section:
        return []
    out = []
    for x in section["experiments"]:
        bad = [c for c in x["checks"] if c.startswith("FAILS")]
        out += [f"identify {x['row']['robot']} ({x['row']['method']} on {x['row']['backend']}): {c}" for c in bad]
    return out


__all__ = ["TITLE", "blocks", "build", "error_text", "load", "torque_residuals", "true_against_identified"]
