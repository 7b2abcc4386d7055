"""Benchmark results as one pandas DataFrame: ``load_results(paths)``.

>>> from eombench.reports.results import load_results
>>> frame = load_results(["results"])          # doctest: +SKIP
>>> frame[frame.current].groupby(["robot", "method", "backend"]).canonical_s.median()   # doctest: +SKIP

Reads one or more stores (a folder holding ``results.jsonl``, or the file
itself) and merges them: every row is kept, and the column ``current`` marks
the newest row of each cell ``(robot, method, backend, repetition)``; older
rows of a cell stay in the frame (``current == False``) so a report can still
list them.  A line that is not valid JSON (e.g. a truncated last line of a
store copied while it was written) is reported in ``frame.attrs["problems"]``
and skipped; the rest is still read.  A store that is missing or empty, or
written by a newer schema than this eombench reads, is an error that says so.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

from eombench.benchmarks.cli import CommandLineError
from eombench.benchmarks.store import FILENAME, KEY, SCHEMA_VERSION

STATUS_ORDER = ("ok", "timeout", "memory", "error", "skipped")


class ResultsError(CommandLineError):
    """A store that cannot be read (one line, exit 2)."""


def _store_file(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.is_dir():
        path = path / FILENAME
    if not path.exists():
        raise ResultsError(f"{path}: no such results store; give a folder written by 'eombench bench' or "
                           "'eombench scale' (it holds results.jsonl), or the file itself")
    return path


def read_rows(path: str | os.PathLike) -> tuple[list[dict], list[str]]:
    """The rows of one store and the problems met (one sentence per skipped line)."""
    path = _store_file(path)
    rows, problems = [], []
    lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as error:
            where = "the last line" if number == len(lines) else f"line {number}"
            problems.append(f"{path}: {where} is not a complete JSON row ({error.msg}); skipped")
            continue
        if not isinstance(row, dict) or not all(k in row for k in KEY):
            problems.append(f"{path}: line {number} is not a benchmark row (it lacks {', '.join(KEY)}); skipped")
            continue
        schema = row.get("schema", 1)
        if not isinstance(schema, int) or schema > SCHEMA_VERSION:
            raise ResultsError(f"{path}: line {number} has schema version {schema}, newer than this eombench "
                               f"reads ({SCHEMA_VERSION}); upgrade eombench to read it")
        row["store"] = str(path)
        rows.append(row)
    if not rows:
        raise ResultsError(f"{path}: the store has no results" + (f" ({problems[0]})" if problems else "")
                           + "; run 'eombench bench' or 'eombench scale' into it first")
    return rows, problems


def load_results(paths: Iterable[str | os.PathLike] | str | os.PathLike):
    """All rows of the stores at ``paths`` as a DataFrame (see the module docstring)."""
    import pandas as pd

    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    rows, problems = [], []
    for path in paths:
        more, trouble = read_rows(path)
        rows += more
        problems += trouble
    frame = pd.DataFrame(rows)
    for column in ("canonical_s", "equations_s", "peak_rss_mb", "ops_before_cse", "ops_after_cse",
                   "ops_equations_before_cse", "ops_equations_after_cse", "max_rel_error",
                   "vs_pinocchio", "vs_mujoco", "vs_pybullet"):
        if column not in frame:
            frame[column] = float("nan")
        frame[column] = pd.to_numeric(frame[column], errors="coerce")
    for column in ("equivalent", "error", "check", "run_id", "commit", "finished", "kind"):
        if column not in frame:
            frame[column] = None
    frame["finished_at"] = pd.to_datetime(frame["finished"], utc=True, errors="coerce")
    frame = frame.sort_values("finished_at", kind="stable").reset_index(drop=True)
    newest = frame.groupby(list(KEY), dropna=False).cumcount(ascending=False) == 0
    frame["current"] = newest.values
    frame.attrs["problems"] = problems
    return frame


def current(frame):
    """The newest row of every cell."""
    return frame[frame["current"]]


__all__ = ["ResultsError", "current", "load_results", "read_rows"]
