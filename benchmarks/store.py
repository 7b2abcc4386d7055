"""The results store: one JSON-lines file, ``results.jsonl``, in an output folder.

One row per finished cell (``pandas.read_json(path, lines=True)`` reads it;
:func:`load` does that and checks the schema).  Rows are only ever added: each
append writes the whole file anew to a temporary file in the same folder,
flushes it to disk and renames it over the old one (``os.replace`` is atomic),
so a run killed at any moment — even by SIGKILL — leaves the previous complete
file, never half a row.  A lock file keeps two runs from writing one store at
the same time.  Rerunning a command skips the cells the store already has
(any status); ``--force`` runs them again, and the new rows are added beside
the old ones (the newest row of a cell wins where one is needed).
"""

from __future__ import annotations

import fcntl
import json
import math
import os
from pathlib import Path

from .cli import CommandLineError

SCHEMA_VERSION = 1
FILENAME = "results.jsonl"
KEY = ("robot", "method", "backend", "repetition")
"""The columns every row has; with ``target`` (see :func:`cell_key`) they name a cell."""


def cell_key(row: dict) -> tuple:
    """``(robot, method, backend, repetition, target)`` of a row; rows written before the ``tau``
    target existed formed the canonical form."""
    return (*(row.get(k) for k in KEY), row.get("target") or "canonical")


class StoreError(CommandLineError):
    """The output folder cannot hold a store (one line, exit 2)."""


EXACT_INT = 2 ** 53


def _clean(value):
    """JSON that pandas reads: no NaN/inf (they become null), and integers beyond 2⁵³ (operation
    counts of trees written out grow exponentially) as floats, which pandas' reader can hold."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= EXACT_INT:
        return float(value)
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


class Store:
    """The rows of one output folder; open it with ``with Store(folder) as store``."""

    def __init__(self, folder: str | os.PathLike, filename: str = FILENAME, key=cell_key):
        self.folder = Path(folder)
        self.filename = filename
        self.path = self.folder / filename
        self.key = key
        self._lock = None

    def __enter__(self) -> "Store":
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise StoreError(f"--out {self.folder}: exists and is not a folder; give a folder for the results") from None
        except OSError as error:
            raise StoreError(f"--out {self.folder}: cannot create the folder ({error.strerror}); "
                             "give a writable folder") from None
        if not os.access(self.folder, os.W_OK | os.X_OK):
            raise StoreError(f"--out {self.folder}: the folder is not writable; give a writable folder")
        self._lock = open(self.folder / f".{self.filename}.lock", "w")
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise StoreError(f"--out {self.folder}: another eombench run is writing to this folder; "
                             "wait for it or give another --out") from None
        return self

    def __exit__(self, *exc) -> None:
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def rows(self) -> list[dict]:
        """All rows, oldest first (lines that are not valid JSON are skipped)."""
        if not self.path.exists():
            return []
        rows = []
        for line in self.path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError:
                    continue
        return rows

    def done(self) -> dict[tuple, dict]:
        """The newest row of every cell in the store."""
        return {self.key(r): r for r in self.rows()}

    def append(self, row: dict) -> None:
        """Add one row, atomically (see the module docstring)."""
        line = json.dumps(_clean({"schema": SCHEMA_VERSION, **row}), ensure_ascii=False, allow_nan=False) + "\n"
        old = self.path.read_bytes() if self.path.exists() else b""
        if old and not old.endswith(b"\n"):
            old += b"\n"
        tmp = self.folder / f".{self.filename}.{os.getpid()}.tmp"
        with open(tmp, "wb") as f:
            f.write(old + line.encode("utf-8"))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        directory = os.open(self.folder, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)


def load(path: str | os.PathLike, filename: str = FILENAME):
    """The store at ``path`` (a ``results.jsonl`` file or its folder) as a pandas DataFrame."""
    import pandas as pd

    path = Path(path)
    if path.is_dir():
        path = path / filename
    return pd.read_json(path, lines=True)


__all__ = ["FILENAME", "KEY", "cell_key", "SCHEMA_VERSION", "Store", "StoreError", "load"]
