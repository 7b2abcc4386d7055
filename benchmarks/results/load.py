"""Benchmark results as one pandas DataFrame: ``load_results(paths)``.

>>> from eombench.benchmarks.results.load import load_results
>>> frame = load_results(["results"])          # doctest: +SKIP
>>> frame[frame.current].groupby(["robot", "method", "backend"]).canonical_s.median()   # doctest: +SKIP

Reads one or more stores (a folder holding ``results.jsonl``, or the file
itself) and merges them: every row is kept, and the column ``current`` marks
the newest row of each cell ``(robot, method, backend, repetition)``; older
rows of a cell stay in the frame (``current == False``) so a report can still
list them.  The cell key includes ``target`` (:mod:`~eombench.benchmarks.results.schema`:
``"canonical"``, the full form a, Γ, Q; ``"mhg"``, M, h, g; ``"tau"``, the inverse
dynamics τ); rows of stores written before the column existed are canonical.  ``status`` is the outcome of the
formation alone, ``check_status`` that of the harness's check and operation
counting (rows that lack it get ``"ok"``/``"failed"`` from ``equivalent``, or
``""``; ``check_status_derived`` says so).  A line that is not a complete row (the last line of a store a
run is writing now, or one torn by a killed run; see :mod:`~eombench.benchmarks.results.store`) is reported in
``frame.attrs["problems"]`` and skipped; the rest is still read.  A store that is missing or empty, or
written by a newer schema than this eombench reads, is an error that says so.
A folder may also hold (or only hold) the store of ``eombench evaluate``,
``evaluation.jsonl`` (or it may be given itself): its path is listed in
``frame.attrs["evaluation"]`` for the report's evaluation section
(:mod:`~eombench.reports.evaluation`); and that of ``eombench identify``, ``identification.jsonl``, listed in
``frame.attrs["identification"]`` for its section (:mod:`~eombench.reports.identification`); a folder with none of
the stores is the error above.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from eombench.benchmarks.results.schema import (  # noqa: F401 - TARGETS re-exported for the report
    CELL_COLUMNS,
    EVALUATION_FILENAME,
    EVALUATION_KEY,
    IDENTIFICATION_FILENAME,
    TARGETS,
    TERMS,
)
from eombench.benchmarks.results.store import FILENAME, KEY, SCHEMA_VERSION, read_records
from eombench.errors import InputError
from eombench.graph.dag import OPERATION_KINDS

STATUS_ORDER = ("ok", "timeout", "memory", "error", "skipped")
CHECK_STATUSES = ("ok", "failed", "timeout", "memory", "error", "skipped")
CELL_KEY = tuple(CELL_COLUMNS)

NUMERIC_COLUMNS = (
    "canonical_s", "equations_s", "peak_rss_mb", "ops_before_cse", "ops_after_cse", "ops_equations_before_cse",
    "ops_equations_after_cse", "max_rel_error", "vs_pinocchio", "vs_mujoco", "vs_pybullet", "timeout_s",
    "mobility", "qdd_vs_pinocchio", "qdd_vs_mujoco",
    "check_s", "check_timeout_s", "startup_s", "floor_s", "floor_job_s",
    *(f"ops_{part}{kind}_after_cse" for part in ("", "equations_") for kind in OPERATION_KINDS))


class ResultsError(InputError):
    """A store that cannot be read (one line, exit 2)."""


def _store_file(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.is_dir():
        path = path / FILENAME
    if not path.exists():
        raise ResultsError(f"{path}: no such results store; give a folder written by 'eombench bench' or "
                           "'eombench scale' (it holds results.jsonl) or by 'eombench evaluate' "
                           f"({EVALUATION_FILENAME}), or the file itself")
    return path


def read_rows(path: str | os.PathLike) -> tuple[list[dict], list[str]]:
    """The rows of one store and the problems met (one sentence per skipped line)."""
    path = _store_file(path)
    records, problems = read_records(path)
    rows = []
    for number, row in enumerate(records, start=1):
        if not all(k in row for k in KEY):
            problems.append(f"{path}: row {number} is not a benchmark row (it lacks {', '.join(KEY)}); skipped")
            continue
        schema = row.get("schema", 1)
        if not isinstance(schema, int) or schema > SCHEMA_VERSION:
            raise ResultsError(f"{path}: row {number} has schema version {schema}, newer than this eombench "
                               f"reads ({SCHEMA_VERSION}); upgrade eombench to read it")
        row["store"] = str(path)
        rows.append(row)
    if not rows:
        raise ResultsError(f"{path}: the store has no results" + (f" ({problems[0]})" if problems else "")
                           + "; run 'eombench bench' or 'eombench scale' into it first")
    return rows, problems


def _side_store(path: str | os.PathLike, filename: str = EVALUATION_FILENAME) -> Path | None:
    """The store ``filename`` (``eombench evaluate``'s, ``eombench identify``'s) at ``path`` (the folder's, or the
    file itself), if there is one."""
    path = Path(path)
    store = path / filename if path.is_dir() else path
    return store if store.name == filename and store.is_file() else None


def load_results(paths: Iterable[str | os.PathLike] | str | os.PathLike):
    """All rows of the stores at ``paths`` as a DataFrame (see the module docstring)."""

    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    rows, problems, evaluations, identifications = [], [], [], []
    for path in paths:
        evaluation, identification = _side_store(path), _side_store(path, IDENTIFICATION_FILENAME)
        if evaluation is not None:
            evaluations.append(str(evaluation))
        if identification is not None:
            identifications.append(str(identification))
        sides = [s for s in (evaluation, identification) if s is not None]
        if sides and (Path(path) in sides or not (Path(path) / FILENAME).exists()):
            continue                                   # an evaluation or identification alone: no formation rows
        more, trouble = read_rows(path)
        rows += more
        problems += trouble
    # an evaluation alone still makes a report: the formation's sections then have no rows
    frame = pd.DataFrame(rows) if rows else pd.DataFrame(columns=[*KEY, "dof", "status", "store"])
    for column in NUMERIC_COLUMNS:
        if column not in frame:
            frame[column] = float("nan")
        frame[column] = pd.to_numeric(frame[column], errors="coerce")
    for column in ("equivalent", "error", "check", "run_id", "commit", "finished", "kind", "target", "check_status",
                   "terms"):
        if column not in frame:
            frame[column] = None
    _fill_new_columns(frame)
    frame["finished_at"] = pd.to_datetime(frame["finished"], utc=True, errors="coerce")
    frame = frame.sort_values("finished_at", kind="stable").reset_index(drop=True)
    newest = frame.groupby(list(CELL_KEY), dropna=False).cumcount(ascending=False) == 0
    frame["current"] = newest.values
    frame.attrs["problems"] = problems
    frame.attrs["evaluation"] = evaluations
    frame.attrs["identification"] = identifications
    return frame


def results_to_report(paths: Iterable[str | os.PathLike] | str | os.PathLike):
    """:func:`load_results` of the stores a report is made of, refused (:class:`~eombench.errors.InputError`) where
    there is nothing to report: no row in any results store and none in an evaluation store, or an evaluation store
    whose lines are none of them a row of ``eombench evaluate``.  What ``eombench report`` and
    ``eombench.report`` read."""
    paths = [paths] if isinstance(paths, (str, os.PathLike)) else list(paths)
    frame = load_results(paths)
    evaluated = [_has_evaluation_rows(path) for path in frame.attrs.get("evaluation", [])]
    evaluated += [bool(read_records(path)[0]) for path in frame.attrs.get("identification", [])]
    if frame.empty and not any(evaluated):
        raise InputError(f"{', '.join(map(str, paths))}: no results to report (the evaluation store is empty); run "
                         "'eombench evaluate' (or 'bench', 'scale') into it first")
    return frame


def _has_evaluation_rows(path: str) -> bool:
    """Whether the ``evaluation.jsonl`` at ``path`` has a row; one with lines but none of them a row of
    ``eombench evaluate`` is refused (one line) before the report is built."""
    rows, skipped = read_records(path)              # one sentence per line that is not a JSON row
    if any(all(k in row for k in EVALUATION_KEY) for row in rows):
        return True
    lines = len(rows) + len(skipped)
    if lines:
        raise InputError(f"{path}: none of its {lines} lines is a row of 'eombench evaluate' (with "
                         f"{', '.join(EVALUATION_KEY)}); give the folder of an evaluate run, or run 'eombench "
                         "evaluate' into it again")
    return False


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and value != value) or value == ""


def _from_equivalent(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "ok" if value else "failed"
    return ""


def _fill_new_columns(frame) -> None:
    """``target``, ``check_status`` and ``terms`` for rows of stores written before those columns."""
    frame["target"] = [("canonical" if _missing(t) else str(t)) for t in frame["target"]]
    derived = [_missing(c) for c in frame["check_status"]]
    frame["check_status_derived"] = derived
    frame["check_status"] = [(_from_equivalent(e) if d else str(c))
                             for c, e, d in zip(frame["check_status"], frame["equivalent"], derived)]
    frame["terms"] = [(_default_terms(m, t) if _missing(x) else x)
                      for x, m, t in zip(frame["terms"], frame["method"], frame["target"])]


def _default_terms(method: str, target: str) -> str:
    """What a row of an older store formed: the sympy.physics.mechanics peers of the stores written before the
    ``terms`` column (the only peers then) their mass matrix and forcing, every other row its target's."""
    if str(method).startswith("sympy_"):
        return "M, forcing"
    return TERMS.get(target, "a, Γ, Q")


def current(frame):
    """The newest row of every cell."""
    return frame[frame["current"]]


__all__ = ["CELL_KEY", "CHECK_STATUSES", "ResultsError", "TARGETS", "current", "load_results", "read_rows"]
