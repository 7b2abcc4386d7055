"""Where and with what a row was formed: the environment (machine, versions, commit) and the hash of the source
that forms and checks a method's cells (asv's habit: results of edited code never pass for the current code)."""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import platform
import subprocess
from importlib import metadata

from eombench.benchmarks.peers import PEERS
from eombench.methods.registry import get_method
from eombench.robots import snapping


def environment() -> dict:
    """Where and with what the cell ran (columns of every row)."""
    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return ""

    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cpus": os.cpu_count(),
        "host": platform.node(),
        "eombench_version": version("eombench"),
        "sympy_version": version("sympy"),
        "symengine_version": version("symengine"),
        "casadi_version": version("casadi"),
        "numpy_version": version("numpy"),
        "commit": _commit(),
        "snap": "off" if snapping.tolerance() is None else f"{snapping.tolerance():g}",
    }


SHARED_SOURCES = ("eombench.methods.algebra", "eombench.methods.backends", "eombench.methods.base",
                  "eombench.methods.kinematics", "eombench.graph.dag", "eombench.graph.sympy_reader",
                  "eombench.graph.symengine_reader", "eombench.graph:symengine_graph.cpp",
                  "eombench.graph.casadi_reader", "eombench.graph:casadi_rows.cpp", "eombench.graph.compiled",
                  "eombench.benchmarks.harness.canonical", "eombench.benchmarks.harness.reduction",
                  "eombench.benchmarks.harness.regressor", "eombench.robots.inertial",
                  "eombench.benchmarks.runner.cell")
"""The sources whose code decides a cell's result, besides the method's own file (asv's habit: results of
edited code never pass for results of the current code): modules by name, and a package's data file as
``package:file``, so that they follow the code wherever it moves (:func:`source_files`)."""


def source_files(names=SHARED_SOURCES) -> list[str]:
    """The file of each module (``package:file``: a file of a package) of ``names``, found without importing it.

    Raises
    ------
    ModuleNotFoundError
        For a name that is no module here (a source moved or renamed without this list).
    FileNotFoundError
        For a data file that is not there.
    """
    files = []
    for name in names:
        module, _, data = name.partition(":")
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None:
            raise ModuleNotFoundError(f"the hashed source {name!r} is no module of this eombench")
        path = os.path.join(os.path.dirname(spec.origin), data) if data else spec.origin
        if not os.path.isfile(path):
            raise FileNotFoundError(f"the hashed source {name!r} is not at {path}")
        files.append(path)
    return files


PACKAGE_ROOTS = ("eombench", "eombench.methods", "eombench.robots", "eombench.benchmarks", "eombench.reports")
"""The package root and its four rooms: one folder in an installed wheel, five in the repository (``core/``,
``methods/``, ``robots/``, ``benchmarks/``, ``reports/``, mapped by ``pyproject.toml``'s ``package-dir``)."""


def package_folders() -> list[str]:
    """The folders that hold eombench's sources, found without importing them: the folder of each of
    :data:`PACKAGE_ROOTS` that lies in no other (an installed wheel: one; the repository: five)."""
    folders: list[str] = []
    for name in PACKAGE_ROOTS:
        spec = importlib.util.find_spec(name)
        for folder in (spec.submodule_search_locations or []) if spec else []:
            folder = os.path.abspath(folder)
            if not any(folder == f or folder.startswith(f + os.sep) for f in folders):
                folders.append(folder)
    return folders


def source_hash(method: str) -> str:
    """A short hash of the source code that forms and checks ``method``'s cells: the method's (or peer's) own file
    and :data:`SHARED_SOURCES`."""
    own = inspect.getsourcefile(PEERS[method] if method in PEERS else type(get_method(method)))
    digest = hashlib.sha256()
    for path in (own, *source_files()):
        with open(path, "rb") as f:
            digest.update(f.read())
    return digest.hexdigest()[:12]


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _commit() -> str:
    """The git commit of the eombench sources (``+dirty`` if they have local changes), or ``""``."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return ""
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""


__all__ = ["PACKAGE_ROOTS", "SHARED_SOURCES", "environment", "package_folders", "source_files", "source_hash"]
