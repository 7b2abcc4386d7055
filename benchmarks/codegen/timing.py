"""Builds and times generated code: per state, one state at a time and in a batch, in C and in NumPy.

C: the generated file is compiled once per build (:data:`BUILDS`, ``$CC``) into an object
(``compile_s`` is that compile), which is linked twice: into a shared library, loaded by
:func:`~.build.check` (the code that is timed is the code that was checked), and into the timing
driver (``timing.c`` with ``noop.c``, the same flags; see its header for the scheme), which loops
over the states in C.  NumPy: the generated module called on all states at once (batch, per
state = elapsed / S) and on one state (single), with the same repeat scheme.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import statistics
import struct
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eombench.benchmarks.codegen.build import CompileError, compiler, run_compiler
from eombench.benchmarks.codegen.terms import BASE_REGRESSOR, FUNCTIONS, SIGNATURES

BUILDS: dict[str, list[str]] = {"O2": ["-O2"], "O3-native": ["-O3", "-march=native"]}
"""The C builds that are timed (``$CC`` is honoured; ``$CFLAGS`` is not: the builds are these)."""
HERE = Path(__file__).resolve().parent
BATCH_STATES = 10_000
BUDGET_S = 0.3
MAX_PASSES = 1000


def write_states(path: str | os.PathLike, q, qd, qdd) -> None:
    """Write states in the binary format the C and C++ timing programs read.

    Little-endian: ``int64 S``, ``int64 n``, then ``q`` (``S·nq`` ``float64``), ``qd`` and ``qdd``
    (``S·n`` each), row-major (state ``k`` of ``q`` at ``[k·nq, (k + 1)·nq)``), in the order given.
    ``n`` is the width of ``qd`` and ``qdd``; ``q``'s width ``nq`` is the reader's: ``n`` for the
    generated code, Pinocchio's model's ``nq`` for its program (``n + 1`` for a floating base, whose
    configuration holds a quaternion), which checks the file's size against it.

    Parameters
    ----------
    path : str
        The file to write.
    q : array_like, shape (S, nq)
        Positions (configurations), one row per state.
    qd, qdd : array_like, shape (S, n)
        Velocities and accelerations, one row per state.
    """
    arrays = [np.asarray(x, dtype=float) for x in (q, qd, qdd)]
    shape = arrays[1].shape
    if len(shape) != 2 or arrays[2].shape != shape or arrays[0].ndim != 2 or arrays[0].shape[0] != shape[0]:
        raise ValueError(f"qd and qdd must be arrays of the same shape (S, n), and q of shape (S, nq) with the same "
                         f"S; got {', '.join(str(x.shape) for x in arrays)}")
    with open(path, "wb") as f:
        f.write(struct.pack("<qq", *shape))
        for x in arrays:
            f.write(np.ascontiguousarray(x, dtype="<f8").tobytes())


@dataclass
class Build:
    """One compiled build of a generated file."""

    name: str
    flags: list[str]
    library: Path
    driver: Path
    compile_s: float
    link_s: float
    object_bytes: int
    """Bytes of the object's code (``.text``, from ``size``; the file's size if ``size`` is missing)."""


def _text_bytes(path: Path) -> int:
    try:
        done = subprocess.run(["size", str(path)], capture_output=True, text=True, timeout=60)
        return int(done.stdout.splitlines()[1].split()[0])
    except (OSError, IndexError, ValueError, subprocess.SubprocessError):
        return path.stat().st_size


def compile_build(source: Path, prefix: str, name: str, flags: list[str], folder: Path,
                  timeout: float | None = None) -> Build:
    """Object, shared library and timing driver of ``source`` with ``flags`` (in ``folder``); the driver times the
    base regressor too where the file has one."""
    obj = folder / f"{prefix}-{name}.o"
    compile_s = run_compiler(["-std=c99", *flags, "-fPIC", "-c", "-o", str(obj), str(source)],
                             f"{source.name} ({name})", timeout)
    library, driver = folder / f"lib{prefix}-{name}.so", folder / f"timing-{name}"
    start = time.perf_counter()
    run_compiler([*flags, "-shared", "-o", str(library), str(obj), "-lm"], f"the library of {source.name}", timeout)
    regressor = ["-DEOM_BASE_REGRESSOR"] if f"{prefix}_{BASE_REGRESSOR}(" in source.read_text(encoding="utf-8") else []
    run_compiler(["-std=c99", *flags, f"-DEOM_PREFIX={prefix}", *regressor, "-o", str(driver),
                  str(HERE / "timing.c"), str(HERE / "noop.c"), str(obj), "-lm"], "the timing driver", timeout)
    return Build(name, flags, library, driver, compile_s, time.perf_counter() - start, _text_bytes(obj))


def compile_builds(source: Path, prefix: str, folder: Path, builds: dict[str, list[str]] = BUILDS,
                   timeout: float | None = None, parallel: bool = True) -> dict[str, Build]:
    """Every build of ``source``; the builds compile side by side when ``parallel`` (one per core)."""
    compiler()                                                   # a missing compiler: one line, before any work
    if not parallel:
        return {name: compile_build(source, prefix, name, flags, folder, timeout) for name, flags in builds.items()}
    with cf.ThreadPoolExecutor(len(builds)) as pool:
        futures = {name: pool.submit(compile_build, source, prefix, name, flags, folder, timeout)
                   for name, flags in builds.items()}
        return {name: f.result() for name, f in futures.items()}


def time_c(build: Build, states_path: Path, budget_s: float = BUDGET_S, timeout: float = 600.0) -> dict:
    """The driver's numbers: ``{function: {batch_us, batch_median_us, single_us, repeats}}``,
    ``loop_overhead`` the same for the empty call, and ``batch_states``."""
    try:
        done = subprocess.run([str(build.driver), str(states_path), repr(budget_s)], capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        raise CompileError(f"the timing driver of build {build.name} ran past {timeout:g} s") from None
    if done.returncode != 0:
        raise CompileError(f"the timing driver of build {build.name} failed: {done.stderr.strip() or done.returncode}")
    return json.loads(done.stdout)


def _passes(run, count: int, budget_s: float) -> list[float]:
    """Per-item times of repeated ``run()`` calls over ``count`` items, until the budget is spent."""
    times: list[float] = []
    spent = 0.0
    run()                                                        # warm-up
    while len(times) < MAX_PASSES and (len(times) < 3 or spent < budget_s):
        start = time.perf_counter()
        run()
        elapsed = time.perf_counter() - start
        spent += elapsed
        times.append(elapsed / count)
    return times


def time_numpy(module, q, qd, qdd, budget_s: float = BUDGET_S) -> dict:
    """The generated NumPy functions: a batch of all states in one call, and one state per call."""
    inputs = {"q": np.ascontiguousarray(q), "qd": np.ascontiguousarray(qd), "qdd": np.ascontiguousarray(qdd)}
    out: dict = {"batch_states": int(q.shape[0])}
    for name in FUNCTIONS + ((BASE_REGRESSOR,) if hasattr(module, BASE_REGRESSOR) else ()):
        function = getattr(module, name)
        arrays = [inputs[a] for a in SIGNATURES[name][0]]
        batch = _passes(lambda: function(*arrays), q.shape[0], budget_s)
        firsts = [a[0] for a in arrays]
        single = _passes(lambda: function(*firsts), 1, budget_s / 3)
        out[name] = {"batch_us": 1e6 * min(batch), "batch_median_us": 1e6 * statistics.median(batch),
                     "single_us": 1e6 * min(single), "repeats": len(batch)}
    return out


__all__ = ["BATCH_STATES", "BUDGET_S", "BUILDS", "Build", "compile_build", "compile_builds", "time_c", "time_numpy",
           "write_states"]
