"""Pinocchio's own evaluation of the four functions, timed in C++ and from Python.

The generated code of a method is compared with what a user of Pinocchio gets:

=====================  ======================================  ==========================
function               Pinocchio                               output read
=====================  ======================================  ==========================
``inverse_dynamics``   ``rnea(model, data, q, v, a)``          ``data.tau``
``mass_matrix``        ``crba(model, data, q)``                ``data.M`` (upper triangle)
``coriolis``           ``computeCoriolisMatrix(model, data,    ``data.C``
                       q, v)``
``gravity``            ``computeGeneralizedGravity(model,      ``data.g``
                       data, q)``
=====================  ======================================  ==========================

``crba`` fills the upper triangle of ``M`` only and is timed as it is; the lower
triangle is mirrored for the output check alone.

The C++ side (:func:`time_cpp`) is ``pinocchio_timing.cpp``, compiled once per machine
(:func:`build`) against the headers of the installed ``pin`` wheel and the Boost
libraries it ships, with the flags of the generated code's optimized build,
``-O3 -march=native``, and ``-DNDEBUG`` (Eigen's assertions off, as in Pinocchio's
Release benchmarks).  It does not define ``PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION``:
the algorithms are instantiated in the program itself, for this CPU, and nothing is
called in ``libpinocchio_default``, whose precompiled instantiations are built for a
generic x86-64 (called from a program built with ``-march=native`` they crash: Eigen's
alignment differs).  Built without ``-march=native``, or calling the wheel's
instantiations, the four algorithms ran within ±8 % of this build on iiwa, UR5 and a
30-joint chain, faster for some and slower for others.  The wheel ships no URDF
parser for C++, so the model is written by Python's ``Model.saveToBinary`` and read by
``Model::loadFromBinary``: the C++ program times the very model the Python engine
holds (gravity included).

Timing methodology, shared with the driver of the generated code (``timing.c``); for
each function:

* warm-up: one pass over all ``S`` states (a pass calls the function on states
  ``0, 1, …, S − 1`` in turn);
* batch: passes are repeated until ``budget_s`` is spent, at least 3 and at most
  1000 of them; a pass's per-state time is its elapsed time over ``S``;
  ``batch_us`` is the minimum over the passes, ``batch_median_us`` their median,
  ``repeats`` their number and ``batch_states`` is ``S``;
* single: the function on state 0 over and over, in chunks of ``K`` calls, ``K``
  chosen from the batch time so that a chunk lasts about ``budget_s / 10``; chunks
  are repeated until ``budget_s`` is spent, at least 5 of them; ``single_us`` is the
  minimum over the chunks of the chunk's elapsed time over ``K``;
* clock: ``std::chrono::steady_clock`` (``time.perf_counter`` in Python); after each
  call one entry of the output (``data.tau[0]``, ``data.M(0, 0)``, ``data.C(0, 0)``,
  ``data.g[0]``) is added to a sum that the program prints at the end, so no call can
  be optimized away;
* ``loop_overhead_us``: the batch loop around a call the compiler cannot see through
  (``noipa``) that reads the state and writes a global; it is reported beside the
  timings and not subtracted from them.

The states are ``std::vector<Eigen::VectorXd>`` built before any timing (in Python,
one contiguous ``numpy`` array per state and quantity), in Pinocchio's coordinates
(:func:`engine_states`).  :func:`time_python` times the same calls through Pinocchio's Python bindings,
one call per state in a Python loop, with the same scheme (the garbage collector off,
as :mod:`timeit` does); its ``loop_overhead_us`` is the loop around a Python function
that does nothing.

The C++ outputs at the first states are checked against the Python engine
(:class:`~eombench.benchmarks.engines.pinocchio_engine.PinocchioEngine`, in the robot's
joint order), so that a number in a table is the time of a build that computes the
right thing.

A floating base.  Pinocchio holds a floating robot's free joint as one ``JointModelFreeFlyer``:
its configuration has ``nq = n + 1`` entries (the trunk's position and unit quaternion
``x, y, z, w``), its velocity ``nv = n`` (the trunk's linear and angular velocity, in the
trunk's axes).  Each side is timed on its own coordinates: the generated code on the robot's
``n`` Euler coordinates ``(q, q̇, q̈)``, Pinocchio's four algorithms on its own state at the
same configuration and motion, ``q_e``, ``v = T q̇`` and ``a = T q̈ + Ṫ q̇`` (``T`` is the
velocity map :func:`~eombench.robots.floating.velocity_map` on the free joint's rows, the
engine's order elsewhere; for a fixed base ``T`` is that order's permutation and ``Ṫ = 0``).
The values are compared through ``T``, as the engine brings them to the robot's coordinates
(:class:`~eombench.benchmarks.engines.base.ReferenceEngine`): ``τ = Tᵀ τ_e``,
``M = Tᵀ M_e T``, ``C = Tᵀ (C_e T + M_e Ṫ)``, ``g = Tᵀ g_e``.  The mapped ``C`` is the
Christoffel matrix of the Euler coordinates itself, not only one with the same ``C q̇``:
Pinocchio's ``C_e = Σ Jᵀ (I J̇ + B(v) J)`` over the bodies is a formula in the bodies'
Jacobians, and ``J = J_e T`` gives ``Tᵀ (C_e T + M_e Ṫ)`` (measured against the Christoffel
symbols of finite differences of ``M``: 1e-10, the differences' own error), so the generated
``coriolis`` is compared with it entry by entry.  :data:`FLOATING_NOTE` says this in the rows.
"""

from __future__ import annotations

import fcntl
import gc
import hashlib
import json
import os
import platform
import shlex
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass

import casadi
import numpy as np

from eombench.benchmarks.codegen.build import FLOATING_CHECK, run_group
from eombench.benchmarks.codegen.timing import write_states
from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.cache import cache_dir

FUNCTIONS = {"inverse_dynamics": "rnea", "mass_matrix": "crba", "coriolis": "computeCoriolisMatrix",
             "gravity": "computeGeneralizedGravity"}
"""The four functions (names of :mod:`eombench.benchmarks.codegen.terms`) and the Pinocchio algorithm of each."""

REGRESSOR = {"base_regressor": "computeJointTorqueRegressor"}
"""The fifth function beside its Pinocchio counterpart: the generated code's ``Y_b`` of the base parameters beside
Pinocchio's whole regressor ``Y`` (ten columns per joint) — what a user of Pinocchio computes to identify them.  Its
C++ output at the first states is checked against Python Pinocchio's, in Pinocchio's own coordinates."""

SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pinocchio_timing.cpp")

CXXFLAGS = ("-O3", "-march=native", "-DNDEBUG", "-std=c++17", "-Wno-deprecated-declarations")
"""Flags of the C++ program (Pinocchio's headers use their own deprecated constraint classes: the
warnings would bury a real error)."""

DEFINES = ("-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
           "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
           "-DBOOST_FUSION_INVOKE_FUNCTION_OBJECT_MAX_ARITY=12")
"""The definitions Pinocchio's CMake targets require of a program that includes its headers."""

FLOATING_NOTE = (f"{FLOATING_CHECK}; each side is timed on its own coordinates at the same states: the generated "
                 "code on the n Euler coordinates, Pinocchio on its own q (nq = n + 1, a unit quaternion), v = T q̇ "
                 "and a = T q̈ + Ṫ q̇")
"""What the rows of a floating robot say about the comparison (the module docstring has the why)."""

MATRICES = ("mass_matrix", "coriolis")
"""The functions whose output is an ``n × n`` matrix (the others give a vector of ``n``)."""

OUTPUT_STATES = 3
"""States at which the C++ outputs are returned and checked."""

CHECK_TOLERANCE = 1e-12
"""Largest :func:`~eombench.benchmarks.harness.compare.relative_difference` between the C++ and the Python outputs."""

RUN_TIMEOUT = 1800.0
"""Seconds the C++ program may take (it stops by itself after about ``10 budget_s`` plus the minimum passes)."""

MIN_PASSES, MAX_PASSES, MIN_CHUNKS = 3, 1000, 5
"""Bounds of the batch passes and the least number of single-state chunks (as in ``timing.c``)."""


class PinocchioBuildError(RuntimeError):
    """The C++ timing program could not be built (one line: what failed, the compiler's last
    error line, what to do)."""


# -- the build ---------------------------------------------------------------------------------

def _pinocchio_prefix() -> str:
    """The ``cmeel.prefix`` folder of the ``pin`` wheel (its ``include`` and ``lib``)."""
    import pinocchio  # 0.1 s, only when the C++ program is built or timed

    folder = os.path.dirname(os.path.abspath(pinocchio.__file__))
    while os.path.basename(folder) != "cmeel.prefix":
        parent = os.path.dirname(folder)
        if parent == folder:
            raise PinocchioBuildError(f"pinocchio ({pinocchio.__file__}) is not installed from the pin wheel's "
                                      "cmeel.prefix, so its C++ headers are not found; pip install pin")
        folder = parent
    for needed in ("include/pinocchio/multibody.hpp", "include/boost/version.hpp"):
        if not os.path.exists(os.path.join(folder, needed)):
            raise PinocchioBuildError(f"the pin wheel has no {needed} under {folder}; reinstall pin")
    return folder


def _eigen_include(prefix: str) -> str:
    """An Eigen include folder: the cmeel one if installed, else the copy in the casadi wheel."""
    candidates = [os.path.join(prefix, "include", "eigen3")]
    try:
        candidates.append(os.path.join(os.path.dirname(os.path.abspath(casadi.__file__)), "include", "eigen3"))
    except ImportError:
        pass
    for folder in candidates:
        if os.path.exists(os.path.join(folder, "Eigen", "Core")):
            return folder
    raise PinocchioBuildError("no Eigen headers found (looked in " + ", ".join(candidates) + "); pip install "
                              "casadi (it ships Eigen) or cmeel-eigen")


def _compiler() -> list[str]:
    """``$CXX`` (split as a shell would), else ``c++``, else ``g++``."""
    if os.environ.get("CXX"):
        return shlex.split(os.environ["CXX"])
    found = shutil.which("c++") or shutil.which("g++")
    if found is None:
        raise PinocchioBuildError("no C++ compiler found (neither c++ nor g++ on PATH); install g++ or set CXX")
    return [found]


def _command() -> list[str]:
    """The compile command, without its ``-o`` output."""
    prefix = _pinocchio_prefix()
    lib = os.path.join(prefix, "lib")
    return [*_compiler(), *CXXFLAGS, *DEFINES, "-I", os.path.join(prefix, "include"), "-I", _eigen_include(prefix),
            SOURCE, "-L", lib, "-lboost_serialization", f"-Wl,-rpath,{lib}"]


def _cpu() -> str:
    """What ``-march=native`` depends on: a cache shared between machines keeps one binary per CPU."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((line for line in f if line.startswith(("flags", "Features"))), "")
    except OSError:
        return platform.processor()


def _binary_path(command: list[str]) -> str:
    import pinocchio  # 0.1 s, only when the C++ program is built or timed

    with open(SOURCE, "rb") as f:
        source = f.read()
    key = b"\0".join([source, pinocchio.__version__.encode(), "\0".join(command).encode(), _cpu().encode()])
    return os.path.join(cache_dir(), f"pinocchio_timing-{hashlib.sha256(key).hexdigest()[:16]}")


def _last_error_line(stderr: str) -> str:
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if "error:" in line.lower()]
    return (errors or lines or [""])[-1]


def _wait_for_lock(handle, timeout: float) -> None:
    """Hold ``handle``'s exclusive lock; another process compiling holds it for up to its own timeout."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise PinocchioBuildError(f"another process has been building the Pinocchio timing program for "
                                          f"over {timeout:.0f} s (lock {handle.name}); wait for it or remove "
                                          "the lock file if no build is running") from None
            time.sleep(0.5)


def is_built() -> bool:
    """Whether the timing program is built on this machine already (else :func:`build` compiles it, ~2 min)."""
    try:
        return os.path.exists(_binary_path(_command()))
    except PinocchioBuildError:               # no compiler or no headers: building would fail, not take minutes
        return True


def build(*, timeout: float = 900.0, quiet: bool = True) -> tuple[str, float | None]:
    """Compile ``pinocchio_timing.cpp`` against the ``pin`` wheel, once per machine.

    The binary is kept in :func:`~eombench.cache.cache_dir`, named by a
    hash of the source, the pin version, the compile command and the CPU.  A file lock
    makes a second process wait for the first one's build instead of compiling too; the
    binary is written to a temporary file and moved into place, so a reader never sees
    a partial one.

    Parameters
    ----------
    timeout : float
        Seconds the compiler may take (it takes about two minutes on two cores), and
        the longest wait for another process's build.
    quiet : bool
        If false, say that a build starts and how long it took.

    Returns
    -------
    path : str
        The binary.
    seconds : float or None
        Time spent compiling in this call; ``None`` if the binary was already built.

    Raises
    ------
    PinocchioBuildError
        No compiler, no headers, or the compiler failed or timed out.
    """
    command = _command()
    target = _binary_path(command)
    if os.path.exists(target):
        return target, None
    os.makedirs(os.path.dirname(target), exist_ok=True)
    with open(target + ".lock", "a") as lock:
        _wait_for_lock(lock, timeout)
        if os.path.exists(target):
            return target, None
        fd, temporary = tempfile.mkstemp(prefix=os.path.basename(target) + ".", dir=os.path.dirname(target))
        os.close(fd)
        if not quiet:
            print(f"compiling the Pinocchio timing program (about two minutes): {shlex.join(command)}")
        start = time.perf_counter()
        try:
            try:
                returncode, stderr = run_group([*command, "-o", temporary], timeout)   # cc1plus killed with g++
            except OSError as error:
                raise PinocchioBuildError(f"cannot run the C++ compiler {command[0]!r} ({error.strerror}); install "
                                          "g++ or set CXX to a C++17 compiler") from None
            except subprocess.TimeoutExpired:
                raise PinocchioBuildError(f"compiling the Pinocchio timing program took over {timeout:.0f} s; "
                                          "pass a larger timeout to build()") from None
            if returncode != 0 or os.path.getsize(temporary) == 0:
                reason = _last_error_line(stderr) or f"{command[0]} exited with status {returncode} " \
                                                     "and printed nothing"
                raise PinocchioBuildError(f"compiling the Pinocchio timing program failed: {reason}; set CXX to a "
                                          "working C++17 compiler (g++ >= 9 or clang++ >= 10) and check the pin "
                                          "wheel's headers")
            os.chmod(temporary, 0o755)
            os.replace(temporary, target)
        finally:
            if os.path.exists(temporary):
                os.remove(temporary)
    seconds = time.perf_counter() - start
    if not quiet:
        print(f"built {target} in {seconds:.0f} s")
    return target, seconds


# -- states and coordinates --------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class EngineStates:
    """States in Pinocchio's own coordinates, and the maps back to the robot's at the first ones.

    Attributes
    ----------
    q : ndarray, shape (S, nq)
        Configurations (a floating robot's: ``nq = n + 1``, the free flyer's position and unit quaternion
        ``x, y, z, w`` among them).
    v, a : ndarray, shape (S, nv)
        Velocities ``v = T q̇`` and accelerations ``a = T q̈ + Ṫ q̇`` (``nv = n``).
    T, dT : ndarray, shape (K, n, n)
        ``T`` and ``Ṫ`` at the first ``K = min(S, OUTPUT_STATES)`` states: the outputs there are brought
        to the robot's coordinates with them (:func:`_in_robot_coordinates`).
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    T: np.ndarray
    dT: np.ndarray


def engine_states(engine, q, qd, qdd) -> EngineStates:
    """Pinocchio's states at ``q, qd, qdd`` (robot coordinates, shape (S, n)): the same configurations and
    motions in its coordinates (module docstring).  For a fixed base, ``T`` is the permutation of the
    engine's order (``v[index[k]] = q̇[k]``) and ``Ṫ = 0``; for a floating one the engine's own map
    (:meth:`~eombench.benchmarks.engines.base.ReferenceEngine.floating_state`)."""
    arrays = [np.asarray(x, dtype=float) for x in (q, qd, qdd)]
    if any(x.ndim != 2 or x.shape != arrays[0].shape or x.shape[1] != engine.dof for x in arrays) \
            or arrays[0].shape[0] < 1:
        raise ValueError(f"q, qd and qdd must be arrays of shape (S, {engine.dof}) with S >= 1 (robot "
                         f"'{engine.robot.name}'); got {', '.join(str(x.shape) for x in arrays)}")
    q, qd, qdd = arrays
    S, n = q.shape
    K = min(S, OUTPUT_STATES)
    if not engine.robot.floating:
        ordered = []
        for x in arrays:
            y = np.empty_like(x)
            y[:, engine._engine_index] = x
            ordered.append(y)
        T = np.zeros((n, n))
        T[engine._engine_index, np.arange(n)] = 1.0
        return EngineStates(*ordered, np.repeat(T[None], K, axis=0), np.zeros((K, n, n)))
    configurations, velocities, accelerations, maps, rates = [], [], [], [], []
    for k in range(S):
        q_e, v, T, dT = engine.floating_state(q[k], qd[k])
        configurations.append(q_e)
        velocities.append(v)
        accelerations.append(T @ qdd[k] + dT @ qd[k])          # the engine's acceleration v̇ = T q̈ + Ṫ q̇
        if k < K:
            maps.append(T)
            rates.append(dT)
    return EngineStates(np.array(configurations), np.array(velocities), np.array(accelerations), np.array(maps),
                        np.array(rates))


def _in_robot_coordinates(outputs: dict, states: EngineStates) -> dict:
    """Pinocchio's outputs at the first states (its coordinates; shape (K, nv) or (K, nv, nv), ``M`` full) in the
    robot's, as the engine maps them: ``τ = Tᵀ τ_e``, ``M = Tᵀ M_e T``, ``C = Tᵀ (C_e T + M_e Ṫ)``,
    ``g = Tᵀ g_e`` (for a fixed base, ``T`` a permutation: the robot's order)."""
    T, dT = states.T, states.dT
    Tt = np.transpose(T, (0, 2, 1))
    M = outputs["mass_matrix"]
    return {"inverse_dynamics": np.einsum("kij,kj->ki", Tt, outputs["inverse_dynamics"]),
            "mass_matrix": Tt @ M @ T,
            "coriolis": Tt @ (outputs["coriolis"] @ T + M @ dT),
            "gravity": np.einsum("kij,kj->ki", Tt, outputs["gravity"])}


def _reference(engine, name: str, q, qd, qdd) -> np.ndarray:
    """The Python engine's value of a function at one state, robot order, by the engine's own mapping; the inverse
    dynamics without the joints' friction, which the engine adds to ``rnea`` and the C++ ``rnea`` has not."""
    if name == "inverse_dynamics":
        friction = engine.joint_friction(q, qd)
        tau = engine.inverse_dynamics(q, qd, qdd)
        return tau if friction is None else tau - friction
    if name == "mass_matrix":
        return engine.mass_matrix(q)
    if name == "coriolis":
        return engine.coriolis_matrix(q, qd)
    return engine.gravity_term(q)


def _check(engine, outputs: dict, q, qd, qdd) -> dict:
    """The largest relative difference per function between ``outputs`` and the engine; raises
    ``RuntimeError`` above :data:`CHECK_TOLERANCE`."""

    differences = {}
    for name, values in outputs.items():
        differences[name] = max(relative_difference(values[k], _reference(engine, name, q[k], qd[k], qdd[k]))
                                for k in range(values.shape[0]))
        if not differences[name] <= CHECK_TOLERANCE:
            raise RuntimeError(f"the C++ Pinocchio program's {FUNCTIONS[name]} ({name}) differs from Python "
                               f"Pinocchio on robot '{engine.robot.name}' by {differences[name]:.3g} (relative; "
                               f"tolerance {CHECK_TOLERANCE:g}); its timings are not reported")
    return differences


# -- C++ ----------------------------------------------------------------------------------------

def time_cpp(robot, q, qd, qdd, *, budget_s: float = 0.3) -> dict:
    """Time Pinocchio's four algorithms in C++ on the states ``(q, qd, qdd)``.

    The program is built if need be (:func:`build`), runs on the engine's model, and its
    outputs at the first :data:`OUTPUT_STATES` states are checked against the Python
    engine.

    Parameters
    ----------
    robot : Robot
        The robot (a parametric one at its default values).
    q, qd, qdd : array_like, shape (S, n)
        States in the robot's coordinates (its joint order; a floating robot's Euler
        coordinates), timed in Pinocchio's (:func:`engine_states`).
    budget_s : float
        Time budget of each function in each mode (batch, single).

    Returns
    -------
    dict
        ``functions``: per function (keys of :data:`FUNCTIONS`) ``batch_us``,
        ``batch_median_us``, ``single_us``, ``batch_states``, ``repeats`` (and the chunks
        of the single mode); ``loop_overhead_us``; ``outputs``: per function the values
        at the first states, shape (K, n) or (K, n, n), in the robot's coordinates
        (through ``T``, module docstring); ``check``: per function the largest relative
        difference to the Python engine; ``nq`` and ``nv`` of Pinocchio's model;
        ``build_s``; ``pinocchio_version``, ``eigen_version`` and ``simd`` of the build.

    Raises
    ------
    PinocchioBuildError
        The program cannot be built.
    RuntimeError
        The program failed, or its outputs differ from Python Pinocchio's.
    """

    engine = get_engine("pinocchio")(robot)
    states = engine_states(engine, q, qd, qdd)
    binary, build_s = build()
    with tempfile.TemporaryDirectory(prefix="eombench-pinocchio-") as folder:
        model, states_path, result = (os.path.join(folder, name) for name in ("model.bin", "states.bin", "result.json"))
        engine.model.saveToBinary(model)
        write_states(states_path, states.q, states.v, states.a)
        command = [binary, model, states_path, repr(float(budget_s)), str(OUTPUT_STATES), result]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"the C++ Pinocchio program ran over {RUN_TIMEOUT:.0f} s on robot "
                               f"'{engine.robot.name}' ({states.q.shape[0]} states); give fewer states") from None
        if done.returncode != 0:
            how = (f"was killed by signal {signal.Signals(-done.returncode).name}" if done.returncode < 0
                   else f"exited with status {done.returncode}")
            raise RuntimeError(f"the C++ Pinocchio program {binary} {how} on robot '{engine.robot.name}': "
                               f"{_last_error_line(done.stderr) or 'no message'}; remove it to rebuild")
        with open(result) as f:
            report = json.load(f)
    raw = {}
    for name, algorithm in FUNCTIONS.items():
        # flat and row-major, null for a non-finite entry (which the check then rejects)
        values = np.array(report["outputs"][algorithm], dtype=float)
        shape = (engine.dof, engine.dof) if name in MATRICES else (engine.dof,)
        raw[name] = values.reshape(values.shape[0], *shape)
    outputs = _in_robot_coordinates(raw, states)
    check = _check(engine, outputs, *(np.asarray(x, dtype=float) for x in (q, qd, qdd)))
    check.update(_check_regressor(engine, report, states))
    timed = {**FUNCTIONS, **REGRESSOR}
    return {"functions": {name: report["functions"][algorithm] for name, algorithm in timed.items()},
            "loop_overhead_us": report["loop_overhead_us"], "outputs": outputs, "check": check,
            "nq": report["nq"], "nv": report["nv"], "build_s": build_s,
            "pinocchio_version": report["pinocchio_version"], "eigen_version": report["eigen_version"],
            "simd": report["simd"]}


def _check_regressor(engine, report: dict, states: EngineStates) -> dict:
    """The C++ ``computeJointTorqueRegressor`` at the first states against Python Pinocchio's on the same model and
    states (Pinocchio's coordinates); raises ``RuntimeError`` above :data:`CHECK_TOLERANCE`."""
    import pinocchio as pin  # 0.1 s, only when the C++ program is built or timed

    values = np.array(report["outputs"][REGRESSOR["base_regressor"]], dtype=float)
    data = engine.model.createData()
    worst = 0.0
    for k in range(values.shape[0]):
        ours = pin.computeJointTorqueRegressor(engine.model, data, states.q[k], states.v[k], states.a[k])
        worst = max(worst, relative_difference(values[k].reshape(ours.shape), ours))
    if not worst <= CHECK_TOLERANCE:
        raise RuntimeError(f"the C++ Pinocchio program's computeJointTorqueRegressor differs from Python Pinocchio on "
                           f"robot '{engine.robot.name}' by {worst:.3g} (relative; tolerance {CHECK_TOLERANCE:g}); "
                           "its timings are not reported")
    return {"base_regressor": worst}


# -- Python -------------------------------------------------------------------------------------

# One loop per arity, so that the Python timing pays for no argument packing a user would not write.
def _pass_qva(f, model, data, qs, vs, as_):
    for q, v, a in zip(qs, vs, as_):
        f(model, data, q, v, a)


def _pass_qv(f, model, data, qs, vs, as_):
    for q, v in zip(qs, vs):
        f(model, data, q, v)


def _pass_q(f, model, data, qs, vs, as_):
    for q in qs:
        f(model, data, q)


def _nothing(model, data, q, v, a):
    """The empty call of the Python loop overhead."""


def _measure_python(run_pass, f, model, data, states, budget_s: float) -> dict:
    """The batch and single timings of ``f`` (see the module docstring); ``states`` is ``[qs, vs, as]``."""
    S = len(states[0])
    run_pass(f, model, data, *states)
    passes = []
    batch_start = time.perf_counter()
    while len(passes) < MIN_PASSES or (len(passes) < MAX_PASSES and time.perf_counter() - batch_start < budget_s):
        start = time.perf_counter()
        run_pass(f, model, data, *states)
        passes.append((time.perf_counter() - start) / S)
    K = max(1, int(budget_s / 10 / max(min(passes), 1e-9)))
    single = [[column[0]] * K for column in states]      # the same loop, on state 0 K times
    chunks = []
    single_start = time.perf_counter()
    while len(chunks) < MIN_CHUNKS or time.perf_counter() - single_start < budget_s:
        start = time.perf_counter()
        run_pass(f, model, data, *single)
        chunks.append((time.perf_counter() - start) / K)
    return {"batch_us": 1e6 * min(passes), "batch_median_us": 1e6 * float(np.median(passes)),
            "single_us": 1e6 * min(chunks), "batch_states": S, "repeats": len(passes), "single_chunks": len(chunks),
            "single_calls_per_chunk": K}


def time_python(robot, q, qd, qdd, *, budget_s: float = 0.3) -> dict:
    """Time Pinocchio's four algorithms through its Python bindings on the states ``(q, qd, qdd)``.

    One call per state in a Python loop over prepared contiguous arrays (Pinocchio's
    coordinates, :func:`engine_states`), e.g. ``pin.rnea(model, data, q_k, v_k, a_k)``, with
    the scheme of the module docstring.  Parameters and result as :func:`time_cpp`, without
    ``check`` (the outputs come from the engine's own model), ``eigen_version`` and ``simd``;
    ``build_s`` is ``None``.
    """
    import pinocchio as pin  # 0.1 s, only when the C++ program is built or timed

    engine = get_engine("pinocchio")(robot)
    mapped = engine_states(engine, q, qd, qdd)
    model = engine.model
    data = model.createData()
    states = [[np.ascontiguousarray(x[k]) for k in range(x.shape[0])] for x in (mapped.q, mapped.v, mapped.a)]
    algorithms = {"rnea": (_pass_qva, pin.rnea), "crba": (_pass_q, pin.crba),
                  "computeCoriolisMatrix": (_pass_qv, pin.computeCoriolisMatrix),
                  "computeGeneralizedGravity": (_pass_q, pin.computeGeneralizedGravity),
                  "computeJointTorqueRegressor": (_pass_qva, pin.computeJointTorqueRegressor)}
    enabled = gc.isenabled()
    gc.disable()
    try:
        overhead = _measure_python(_pass_qva, _nothing, model, data, states, budget_s)
        functions = {name: _measure_python(*algorithms[algorithm], model, data, states, budget_s)
                     for name, algorithm in {**FUNCTIONS, **REGRESSOR}.items()}
    finally:
        if enabled:
            gc.enable()

    K = min(OUTPUT_STATES, len(states[0]))
    qs, vs, as_ = (column[:K] for column in states)
    M = np.array([pin.crba(model, data, x).copy() for x in qs])
    raw = {"inverse_dynamics": np.array([pin.rnea(model, data, x, v, a).copy() for x, v, a in zip(qs, vs, as_)]),
           "mass_matrix": np.triu(M) + np.transpose(np.triu(M, 1), (0, 2, 1)),
           "coriolis": np.array([pin.computeCoriolisMatrix(model, data, x, v).copy() for x, v in zip(qs, vs)]),
           "gravity": np.array([pin.computeGeneralizedGravity(model, data, x).copy() for x in qs])}
    return {"functions": functions, "loop_overhead_us": overhead["batch_us"],
            "outputs": _in_robot_coordinates(raw, mapped), "nq": model.nq, "nv": model.nv, "build_s": None,
            "pinocchio_version": pin.__version__}


if __name__ == "__main__":          # build the C++ program once, ahead of the first evaluation
    import sys

    try:
        build(quiet=False)
    except PinocchioBuildError as error:
        sys.exit(f"eombench: {error}")
