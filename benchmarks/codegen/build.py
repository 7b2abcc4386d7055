"""Compile, load and check generated code: it is checked against Pinocchio, not trusted.

The C compiler is ``$CC`` (default ``cc``) with ``$CFLAGS`` (default ``-O2``), as ``make``
has them.  :func:`check` evaluates all four functions of the compiled library (or of the NumPy
module) at seeded random states and compares them with Pinocchio's ``rnea``, ``crba``,
``computeCoriolisMatrix`` and ``computeGeneralizedGravity`` (the ``pin`` engine of
:mod:`eombench.benchmarks.engines`), each function's largest entrywise difference relative to
its largest entry over the states (:func:`~eombench.benchmarks.harness.compare.relative_difference` of the
stacked values).  Not per state: where a state's ``q̇`` is small, ``C`` is small, and Pinocchio's own
rounding in ``computeCoriolisMatrix`` is then 1e-12 of it (measured on the scara: 1.1e-12 against
200-bit arithmetic at a state with max|C| = 5e-5, where the generated code was 1.9e-13 off).

A floating robot's functions take its Euler coordinates; Pinocchio's free flyer has its own (a
quaternion, the trunk's twist in its own axes), and the engine brings its values to the robot's
through the velocity map ``T`` (:class:`~eombench.benchmarks.engines.base.ReferenceEngine`).  All four
functions are compared, the Coriolis matrix entry by entry: the mapped ``Tᵀ (C_e T + M_e Ṫ)`` is the
Christoffel matrix of the Euler coordinates (:mod:`.pinocchio_cpp` says why), not only a matrix with
the same ``C q̇`` (:data:`FLOATING_CHECK`).
"""

from __future__ import annotations

import ctypes
import importlib.util
import os
import shlex
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eombench.benchmarks.codegen import Generated
from eombench.benchmarks.codegen.terms import BASE_REGRESSOR, FUNCTIONS, SIGNATURES
from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.states import random_states
from eombench.errors import InputError
from eombench.robots.inertial import inertial_parameters

CHECK_TOL = 1e-12
CHECK_STATES = 20
CHECK_SEED = 12

FLOATING_CHECK = ("floating base: compared with Pinocchio's free flyer through the velocity map T (v = T q̇): "
                  "τ, g = Tᵀ of Pinocchio's, M = Tᵀ M_e T, C = Tᵀ (C_e T + M_e Ṫ), the Christoffel C of the Euler "
                  "coordinates")
"""How :func:`check` compares a floating robot's functions (said by ``eombench codegen --check``)."""


class CompileError(RuntimeError):
    """The C compiler rejected a file (one line: which, why)."""


class CompilerMissing(InputError):
    """``$CC`` (default ``cc``) is not on ``PATH`` (an input error: one line, exit 2)."""


def compiler() -> list[str]:
    """``$CC`` split as a shell would (default ``cc``)."""
    cc = shlex.split(os.environ.get("CC", "") or "cc")
    if shutil.which(cc[0]) is None:
        raise CompilerMissing(f"the C compiler '{cc[0]}' (from $CC, default cc) is not on PATH; install one or set CC")
    return cc


def cflags(default: str = "-O2") -> list[str]:
    """``$CFLAGS`` split as a shell would, ``default`` if unset."""
    flags = os.environ.get("CFLAGS")
    return shlex.split(default if flags is None else flags)


def write(generated: Generated, folder: str | os.PathLike) -> list[Path]:
    """The generated files in ``folder`` (created if needed)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in generated.files.items():
        path = folder / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def run_compiler(arguments: list[str], what: str, timeout: float | None = None) -> float:
    """Run the compiler with ``arguments``; its wall time.  A failure is one line naming ``what``."""
    command = compiler() + arguments
    start = time.perf_counter()
    try:
        returncode, stderr = run_group(command, timeout)
    except subprocess.TimeoutExpired:
        raise CompileError(f"compiling {what} took longer than {timeout:g} s") from None
    if returncode != 0:
        errors = [line for line in stderr.splitlines() if "error" in line] or stderr.strip().splitlines()
        raise CompileError(f"compiling {what} failed ({shlex.join(command[:1])} exit {returncode}): "
                           + (errors[0].strip() if errors else "no message"))
    return time.perf_counter() - start


def run_group(command: list[str], timeout: float | None = None) -> tuple[int, str]:
    """Run ``command`` in a process group of its own; its exit code and standard error.  However the wait ends —
    the time limit (``subprocess.TimeoutExpired``, raised once the group is dead), Ctrl-C, an error — the whole
    group is killed: ``cc`` and ``g++`` are only drivers, and their child ``cc1`` would go on compiling (minutes
    and gigabytes on a big file) if only the driver were killed, as ``subprocess.run`` does."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=timeout)
    except BaseException:
        _kill_group(process)
        raise
    return process.returncode, stderr


def _kill_group(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except OSError:
        pass
    process.wait()


def compile_shared(source: str | os.PathLike, target: str | os.PathLike, flags: list[str] | None = None,
                   timeout: float | None = None) -> float:
    """Compile ``source`` (C99) into the shared library ``target``; the compile time in seconds."""
    flags = cflags() if flags is None else flags
    return run_compiler(["-std=c99", *flags, "-fPIC", "-shared", "-o", str(target), str(source), "-lm"],
                        str(source), timeout)


class Library:
    """A compiled generated library, called one state at a time through ctypes (robot order)."""

    def __init__(self, path: str | os.PathLike, prefix: str):
        self._lib = ctypes.CDLL(str(path))
        self.prefix = prefix
        self.n = getattr(self._lib, f"{prefix}_dof")()
        counted = getattr(self._lib, f"{prefix}_base_parameters", None)
        self.base_parameters = counted() if counted is not None else None
        """``b`` of the base regressor, ``None`` where the library has none."""
        pointer = ctypes.POINTER(ctypes.c_double)
        self._functions = {}
        for name in self.names:
            function = getattr(self._lib, f"{prefix}_{name}")
            function.argtypes = [pointer] * (len(SIGNATURES[name][0]) + 1)
            function.restype = None
            self._functions[name] = function

    @property
    def names(self) -> tuple[str, ...]:
        """The library's functions: the four of (10.9), and the base regressor where it has one."""
        return FUNCTIONS + ((BASE_REGRESSOR,) if self.base_parameters is not None else ())

    def __call__(self, name: str, *inputs) -> np.ndarray:
        n = self.n
        arrays = [np.ascontiguousarray(x, dtype=float) for x in inputs]
        if any(a.shape != (n,) for a in arrays):
            raise ValueError(f"{self.prefix}_{name}: every input must have {n} entries")
        out = np.empty((n, n) if name in ("mass_matrix", "coriolis") else (n, self.base_parameters)
                       if name == BASE_REGRESSOR else n)
        pointer = ctypes.POINTER(ctypes.c_double)
        self._functions[name](*[a.ctypes.data_as(pointer) for a in arrays], out.ctypes.data_as(pointer))
        return out


def load_python(path: str | os.PathLike):
    """Import a generated NumPy module from ``path``."""
    path = Path(path)
    spec = importlib.util.spec_from_file_location(f"eombench_generated_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@dataclass
class CheckResult:
    """The largest relative difference from Pinocchio of each function, at ``states`` states."""

    differences: dict[str, float]
    states: int
    tol: float

    @property
    def passed(self) -> bool:
        return all(d <= self.tol for d in self.differences.values())

    def failures(self) -> list[str]:
        return [f"{name} differs from Pinocchio by {d:.2e} (relative; tolerance {self.tol:g})"
                for name, d in self.differences.items() if not d <= self.tol]


def pinocchio_values(robot, states, base: tuple[int, ...] | None = None) -> dict[str, np.ndarray]:
    """Pinocchio's four functions at ``states`` (``[(q, q̇, q̈)]``), robot order, stacked; with ``base`` (the base
    set's columns of ``π``) the columns ``base`` of its ``computeJointTorqueRegressor`` too (``base_regressor``)."""

    with get_engine("pinocchio")(robot) as engine:
        out = {"inverse_dynamics": np.array([engine.inverse_dynamics(q, qd, qdd) for q, qd, qdd in states]),
               "mass_matrix": np.array([engine.mass_matrix(q) for q, _, _ in states]),
               "coriolis": np.array([engine.coriolis_matrix(q, qd) for q, qd, _ in states]),
               "gravity": np.array([engine.gravity_term(q) for q, _, _ in states])}
        if base is not None:
            parameters = inertial_parameters(robot)
            out[BASE_REGRESSOR] = np.array([engine.regressor(q, qd, qdd, parameters)[:, list(base)]
                                            for q, qd, qdd in states])
        return out


def generated_values(evaluate, states, names=FUNCTIONS) -> dict[str, np.ndarray]:
    """The functions ``names`` of ``evaluate(name, q, qd, qdd)`` at ``states``, stacked like
    :func:`pinocchio_values`."""
    out = {}
    for name in names:
        count = len(SIGNATURES[name][0])
        out[name] = np.array([evaluate(name, *state[:count]) for state in states])
    return out


def _check_states(robot, states: int = CHECK_STATES, seed: int = CHECK_SEED):

    return random_states(robot, states, seed)


def check_reference(robot, *, states: int = CHECK_STATES, seed: int = CHECK_SEED,
                    base: tuple[int, ...] | None = None) -> dict[str, np.ndarray]:
    """Pinocchio's values at the check's states, for several :func:`check` calls of one robot (``base``: with its
    regressor's base columns, :func:`pinocchio_values`)."""
    return pinocchio_values(robot, _check_states(robot, states, seed), base)


def check(robot, evaluate, *, states: int = CHECK_STATES, seed: int = CHECK_SEED, tol: float = CHECK_TOL,
          reference: dict | None = None, base: tuple[int, ...] | None = None) -> CheckResult:
    """Compare ``evaluate(name, q, …)`` (a :class:`Library` or :func:`python_evaluator`) with Pinocchio;
    ``reference``: :func:`check_reference` of the same ``states``, ``seed`` and ``base``, when it is at hand.  With
    ``base`` (the base set's columns of ``π``) the base regressor too, against those columns of Pinocchio's
    ``computeJointTorqueRegressor``."""

    chosen = _check_states(robot, states, seed)
    reference = reference or pinocchio_values(robot, chosen, base)
    names = FUNCTIONS + ((BASE_REGRESSOR,) if base is not None else ())
    values = generated_values(evaluate, chosen, names)
    return CheckResult({name: relative_difference(values[name], reference[name]) for name in names}, states, tol)


def python_evaluator(module):
    """``evaluate(name, q, …)`` of a generated NumPy module, one state at a time."""
    return lambda name, *inputs: getattr(module, name)(*inputs)


__all__ = ["CHECK_TOL", "FLOATING_CHECK", "CheckResult", "CompileError", "Library", "cflags", "check",
           "check_reference", "compile_shared", "compiler", "load_python", "pinocchio_values", "python_evaluator",
           "run_compiler", "run_group", "write"]
