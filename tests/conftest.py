"""Fixtures shared by test modules: what an end-to-end test builds once per run and several read.

Under pytest-xdist each worker is a process of its own with its own session fixtures, so what several modules read
(a demo, a small store) is built once for the whole run by whichever worker asks first, in the workers' common
temporary folder, under a lock (:func:`built_once`); the others wait for it and read it.  Every run of ``bench`` and
``scale`` the suite starts leaves the floors out (``EOMBENCH_FLOOR=0``: a process a cell), except where a test asks
for them (``tests/test_floor.py``).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")

os.environ.setdefault("EOMBENCH_FLOOR", "0")      # inherited by the CLI runs and the cells the tests start


def built_once(tmp_path_factory, name: str, build) -> tuple[Path, dict]:
    """The folder ``name`` built by ``build(folder) -> dict`` (JSON-able: what to remember of the build) once for the
    whole run, and that dict."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent                          # every worker's base folder lies in this one
    folder, done = root / f"shared-{name}", root / f"shared-{name}.json"
    with open(root / f"shared-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            if folder.exists():                     # a build that died half-way
                shutil.rmtree(folder)
            folder.mkdir()
            done.write_text(json.dumps(build(folder)))
    return folder, json.loads(done.read_text())


def _run(*args, timeout=900) -> dict:
    done = subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)
    return {"returncode": done.returncode, "stdout": done.stdout, "stderr": done.stderr}


@pytest.fixture(scope="session")
def planar_2r_demo(tmp_path_factory):
    """``eombench demo`` (planar_2r, the default methods) run once: its finished process and its folder — read by
    the report tests (the files, the summary), the browser tests (the page) and the notebook's test."""
    out, done = built_once(tmp_path_factory, "demo-planar_2r", lambda folder: _run("demo", "--out", str(folder)))
    return SimpleNamespace(**done), out


def _small_store(folder: Path) -> dict:
    bench = _run("bench", "--robots", "planar_2r", "--methods", "newton_euler,general_laws,dalembert,sympy_kane",
                 "--backends", "sympy,casadi", "--target", "canonical,mhg", "--repeat", "2", "--out", str(folder),
                 "--quiet")
    if bench["returncode"] != 0:
        return {"bench": bench}
    return {"bench": bench, "scale": _run("scale", "--n", "1..4", "--methods", "newton_euler", "--backends",
                                          "casadi,symengine", "--out", str(folder), "--quiet")}


@pytest.fixture(scope="session")
def small_store(tmp_path_factory):
    """A real store, built once: a bench of planar_2r (four methods and a peer on sympy and casadi, the canonical
    form and M, h, g, two repetitions) and a scale over chain:1..4 — read by the report and browser tests (each
    copies it before adding to it)."""
    folder, runs = built_once(tmp_path_factory, "small-store", _small_store)
    for name, run in runs.items():
        assert run["returncode"] == 0, f"{name}: {run['stderr']}{run['stdout']}"
    return folder
