"""The contract of a reference engine: ``M(q)``, ``C(q, q̇) q̇`` and ``g(q)`` of form (10.9).

In robotics notation the handout's form (10.9) reads

.. math::

    M(q)\\,\\ddot q + C(q, \\dot q)\\,\\dot q + g(q) = \\tau ,

with ``M = [a_αγ]`` (10.8), ``(C q̇)_γ = Σ_αβ Γ_αβ,γ q̇^α q̇^β`` (10.6) and
``g = −Q|_{τ=0}`` (10.10).  A reference engine is a numeric rigid-body library
(Pinocchio, MuJoCo, PyBullet, Drake) that returns these three quantities at a state;
the methods of :mod:`eombench.methods` are checked against them.

Armature and joint friction (:class:`~eombench.robots.model.Joint`).  ``M`` is the engine's with the rotors'
armature on its diagonal where the engine carries armature (an engine that cannot refuses the robot:
:meth:`ReferenceEngine.limit_exceeded`); ``h`` stays ``C(q, q̇) q̇``, and the joints' friction is a term apart,
:attr:`EngineResult.friction`, the torques ``D(q̇)`` the engine applies — of the kinds it has a force law for
(:attr:`ReferenceEngine.friction_terms`: ``viscous`` ``f_v q̇``, ``dry`` ``f_c sgn q̇``), so that what is compared
is like with like.

Every engine reads the robot only through the meshless exporters
(:func:`~eombench.robots.export.to_urdf`, :func:`~eombench.robots.export.to_mjcf`),
so that all engines and all methods start from the same numbers.  Engines
number their coordinates in their own traversal order; this base class maps
them to the robot's joint order (``q[k]`` belongs to ``robot.joints[k]``), so
callers never see the engine's order.
"""

from __future__ import annotations

import abc
import importlib.metadata
import resource
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from eombench.robots.floating import BODY, trunk_pose, velocity_map
from eombench.robots.model import Robot, validate


@dataclass(frozen=True, eq=False)
class EngineResult:
    """The terms of (10.9) at one state ``(q, q̇)``, in the robot's joint order.

    Attributes
    ----------
    M : ndarray, shape (n, n)
        Mass matrix (metric tensor ``a_αγ``), full and symmetric.
    h : ndarray, shape (n,)
        Velocity term ``C(q, q̇) q̇`` (Coriolis and centrifugal forces; gravity excluded).
    g : ndarray, shape (n,)
        Gravity term ``g(q) = −Q(q)`` for gravity alone.
    C : ndarray, shape (n, n), or None
        A Coriolis matrix built from Christoffel symbols (so that ``Ṁ − 2C`` is
        skew-symmetric), where the engine provides one.
    friction : ndarray, shape (n,), or None
        The joints' friction ``D(q̇)`` as the engine applies it (the parts of
        :attr:`ReferenceEngine.friction_terms`), so that ``M q̈ + h + g + D = τ``; ``None`` for a robot
        without friction or an engine with no friction law.
    """

    M: np.ndarray
    h: np.ndarray
    g: np.ndarray
    C: np.ndarray | None = None
    friction: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class ConstrainedResult:
    """The constrained forward dynamics (10.40) at one state, in the robot's joint order.

    Attributes
    ----------
    qdd : ndarray, shape (n,)
        The accelerations ``q̈``.
    reaction : ndarray, shape (n,)
        The generalized reaction of the constraints ``Q^r = Jᵀ λ`` as the engine forms it (its own
        constraint rows and multipliers), so that engines with different rows can be compared.
    method : str
        How the engine solved it (e.g. ``"constraintDynamics (rigid constraint models)"``).
    """

    qdd: np.ndarray
    reaction: np.ndarray
    method: str = ""


class ConstraintsUnsupported(NotImplementedError):
    """The engine cannot take this robot's constraints (said in one line)."""


class EngineLimitExceeded(RuntimeError):
    """The engine cannot take this robot at all: a limit of the library, or of the machine for it (said in one
    line, with the figures; :meth:`ReferenceEngine.limit_exceeded`), found before the engine is asked to build
    a model it cannot hold or would evaluate wrongly."""


def available_memory() -> int | None:
    """Bytes this process can still allocate: the machine's available memory (``MemAvailable``), lowered to
    what is left under ``RLIMIT_DATA`` and ``RLIMIT_AS`` where those are set; ``None`` where the system does
    not say (no ``/proc``)."""

    fields = {}
    for path in ("/proc/meminfo", "/proc/self/status"):
        try:
            with open(path) as file:
                for line in file:
                    key, _, value = line.partition(":")
                    parts = value.split()
                    if len(parts) == 2 and parts[1] == "kB":
                        fields[key] = int(parts[0]) * 1024
        except OSError:
            return None
    if "MemAvailable" not in fields:
        return None
    available = fields["MemAvailable"]
    for limit, used in ((resource.RLIMIT_DATA, "VmData"), (resource.RLIMIT_AS, "VmSize")):
        soft, _ = resource.getrlimit(limit)
        if soft != resource.RLIM_INFINITY and used in fields:
            available = min(available, max(0, soft - fields[used]))
    return available


class ReferenceEngine(abc.ABC):
    """A numeric rigid-body library that evaluates the terms of (10.9).

    Parameters
    ----------
    robot : Robot
        The robot; a parametric robot is evaluated at its default parameter
        values (:meth:`Robot.numeric`).  Gravity is ``robot.gravity``.

    Notes
    -----
    Subclasses implement :meth:`_load` (build the engine's model and return the
    engine's coordinate index of each robot joint) and the ``_…`` evaluators,
    which take and return arrays in the engine's order.  Sizes are checked and
    orders mapped here, once for all engines.  An engine may hold native
    resources: use it as a context manager or call :meth:`close`.
    """

    name: ClassVar[str]
    """Registry name: ``'pinocchio'``, ``'mujoco'``, ``'pybullet'`` or ``'drake'``."""

    distribution: ClassVar[str]
    """The Python distribution that provides the engine (for its version)."""

    friction_terms: ClassVar[tuple[str, ...]] = ()
    """The joint friction the engine has a force law for, ``viscous`` (``f_v q̇``) and ``dry`` (``f_c sgn q̇``);
    :meth:`joint_friction` gives those parts, and comparisons take the same parts of the model's."""

    friction_left_out: ClassVar[str] = ""
    """Why the engine has no force law for the friction not in :attr:`friction_terms`, in one clause (for the
    reports)."""

    free_velocity: ClassVar[tuple[str, str]] = (BODY, BODY)
    """The axes of the engine's free-joint velocity: ``(linear, angular)``, each ``'world'`` or ``'body'``
    (:func:`~eombench.robots.floating.velocity_map`)."""

    def __init__(self, robot: Robot):
        if robot.is_parametric:
            robot = robot.numeric()
        reason = self.limit_exceeded(robot)
        if reason is not None:
            raise EngineLimitExceeded(reason)
        self.robot: Robot = validate(robot)
        self.dof: int = robot.dof
        index = np.asarray(self._load(self.robot), dtype=int)
        if sorted(index.tolist()) != list(range(self.dof)):
            raise RuntimeError(f"{self.name}: coordinate indices {index.tolist()} of robot '{robot.name}' are not "
                               f"a permutation of 0..{self.dof - 1}")
        self._engine_index = index

    # -- what subclasses provide ---------------------------------------------
    @abc.abstractmethod
    def _load(self, robot: Robot) -> Sequence[int]:
        """Build the engine's model of ``robot``; return, for each robot joint
        ``k``, the index of its coordinate in the engine.

        A floating robot is loaded with the engine's own free joint: the first six entries are then the
        engine's velocity indices of the trunk's linear velocity (x, y, z) and angular velocity (x, y, z), in
        the axes of :attr:`free_velocity`, and the evaluators take the engine's configuration vector
        (:meth:`_configuration`) and velocity vector (``nv`` = the robot's ``dof``)."""

    def _configuration(self, position: np.ndarray, rotation: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """A floating robot's configuration in the engine's layout: the trunk's ``position`` and ``rotation``
        (world) and the other joints' values ``joints`` in the engine's velocity order (the free joint's six
        entries left as they are).  Engines that take floating robots implement it."""
        raise NotImplementedError(f"{self.name} does not take floating robots here")

    @abc.abstractmethod
    def _mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Full symmetric ``M(q)``, engine order."""

    @abc.abstractmethod
    def _velocity_term(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``C(q, q̇) q̇`` without gravity, engine order."""

    @abc.abstractmethod
    def _gravity_term(self, q: np.ndarray) -> np.ndarray:
        """``g(q)``, engine order."""

    def _coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """A Christoffel-consistent ``C(q, q̇)``, engine order; ``None`` if the engine has none."""
        return None

    def _joint_friction(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray | None:
        """The joints' friction forces ``D(q̇)`` the engine applies (its :attr:`friction_terms`), engine order
        (a floating robot: the engine's velocities); ``None`` if it applies none."""
        return None

    # -- the interface -------------------------------------------------------
    @classmethod
    def friction_parts(cls, robot: Robot) -> tuple[list[str], list[str]]:
        """The parts of ``robot``'s joint friction (``viscous``, ``dry``) the engine has a force law for, and those
        it has not (:attr:`friction_terms`; :attr:`friction_left_out` says why)."""
        present = [part for part, key in (("viscous", "damping"), ("dry", "friction")) if robot.has_joint_dynamics(key)]
        return ([p for p in present if p in cls.friction_terms], [p for p in present if p not in cls.friction_terms])

    @classmethod
    def limit_exceeded(cls, robot: Robot) -> str | None:
        """Why this engine cannot take ``robot`` at all (a limit of the library, or of the machine for it),
        in one line, or ``None``; asked before a model is built (the constructor raises
        :class:`EngineLimitExceeded` with it), so callers can leave the engine out beforehand."""
        return None

    @classmethod
    def version(cls) -> str:
        """Version of the installed library, e.g. ``'4.1.0'`` (``'unknown'`` if not recorded)."""
        try:
            return importlib.metadata.version(cls.distribution)
        except importlib.metadata.PackageNotFoundError:
            return "unknown"

    def mass_matrix(self, q) -> np.ndarray:
        """The mass matrix ``M(q)`` (metric tensor ``a_αγ``, (10.8)), shape ``(n, n)``, symmetric."""
        if self.robot.floating:
            return self._floating_terms(q, None, "M").M
        return self._to_robot_order(self._mass_matrix(self._to_engine_order(q, "q")))

    def velocity_term(self, q, qd) -> np.ndarray:
        """``C(q, q̇) q̇``: the velocity-product part of (10.9), gravity excluded, shape ``(n,)``."""
        if self.robot.floating:
            return self._floating_terms(q, qd, "h").h
        return self._to_robot_order(self._velocity_term(self._to_engine_order(q, "q"), self._to_engine_order(qd, "qd")))

    def gravity_term(self, q) -> np.ndarray:
        """``g(q)``: the generalized force of gravity moved to the left side of (10.9), shape ``(n,)``."""
        if self.robot.floating:
            return self._floating_terms(q, None, "g").g
        return self._to_robot_order(self._gravity_term(self._to_engine_order(q, "q")))

    def joint_friction(self, q, qd) -> np.ndarray | None:
        """The joints' friction ``D(q̇)`` as the engine applies it (:attr:`friction_terms`), robot order, so that
        ``M q̈ + C q̇ + g + D = τ``; ``None`` for a robot without friction or an engine without a friction law.
        A floating robot's is ``Tᵀ D_e`` of the engine's at ``v = T q̇`` (its free joint has none)."""
        if not self.friction_terms or not (self.robot.has_joint_dynamics("damping")
                                           or self.robot.has_joint_dynamics("friction")):
            return None
        if self.robot.floating:
            q_e, v, T, _ = self.floating_state(q, qd)
            D = self._joint_friction(q_e, v)
            return None if D is None else T.T @ D
        D = self._joint_friction(self._to_engine_order(q, "q"), self._to_engine_order(qd, "qd"))
        return None if D is None else self._to_robot_order(D)

    def coriolis_matrix(self, q, qd) -> np.ndarray | None:
        """A Coriolis matrix with ``C(q, q̇) q̇`` equal to :meth:`velocity_term` and ``Ṁ − 2C``
        skew-symmetric, or ``None`` if the engine does not provide one.

        For a floating robot the engine's ``C_e`` (in its free joint's velocities) is brought to the robot's
        coordinates as ``Tᵀ (C_e T + M_e Ṫ)``: the same ``C q̇`` and skew-symmetry, but not necessarily the
        Christoffel matrix of the Euler coordinates (such ``C`` differ by a skew ``D`` with ``D q̇ = 0``)."""
        if self.robot.floating:
            return self._floating_terms(q, qd, "C").C
        C = self._coriolis_matrix(self._to_engine_order(q, "q"), self._to_engine_order(qd, "qd"))
        return None if C is None else self._to_robot_order(C)

    def _floating_terms(self, q, qd, terms: str = "MhgC") -> EngineResult:
        """The ``terms`` of a floating robot from the engine's at one :meth:`floating_state` (its ``M_e`` once):
        ``M = Tᵀ M_e T``, ``C q̇ = Tᵀ (M_e Ṫ q̇ + C_e v)``, ``g = Tᵀ g_e``, ``C = Tᵀ (C_e T + M_e Ṫ)``; the others
        ``None``."""
        q_e, v, T, dT = self.floating_state(q, qd)
        M_e = self._mass_matrix(q_e) if set(terms) & set("MhC") else None
        out = dict.fromkeys("MhgC")
        if "M" in terms:
            out["M"] = T.T @ M_e @ T
        if "h" in terms:
            out["h"] = T.T @ (M_e @ (dT @ self._checked(qd, "qd")) + self._velocity_term(q_e, v))
        if "g" in terms:
            out["g"] = T.T @ self._gravity_term(q_e)
        if "C" in terms:
            C_e = self._coriolis_matrix(q_e, v)
            out["C"] = None if C_e is None else T.T @ (C_e @ T + M_e @ dT)
        return EngineResult(**out)

    def floating_state(self, q, qd):
        """A floating robot's state in the engine: its configuration ``q_e``, velocity ``v = T q̇`` and the
        velocity map ``T`` (``nv × n``: the free joint's ``S`` (:func:`~eombench.robots.floating.velocity_map`)
        on its six rows, the joints' order elsewhere) and ``Ṫ`` (along ``q̇``; zero without ``qd``)."""
        q = self._checked(q, "q")
        qd = np.zeros(self.dof) if qd is None else self._checked(qd, "qd")
        S, dS = velocity_map(q, qd, linear=self.free_velocity[0], angular=self.free_velocity[1])
        T, dT = np.zeros((self.dof, self.dof)), np.zeros((self.dof, self.dof))
        free = self._engine_index[:6]
        T[np.ix_(free, range(6))], dT[np.ix_(free, range(6))] = S, dS
        rest = self._engine_index[6:]
        T[rest, range(6, self.dof)] = 1.0
        position, rotation = trunk_pose(q)
        joints = np.zeros(self.dof)
        joints[rest] = q[6:]
        return self._configuration(position, rotation, joints), T @ qd, T, dT

    def evaluate(self, q, qd) -> EngineResult:
        """All terms of (10.9) at ``(q, q̇)``, and the joints' friction there."""
        friction = self.joint_friction(q, qd)
        if self.robot.floating:
            terms = self._floating_terms(q, qd)
            return EngineResult(terms.M, terms.h, terms.g, terms.C, friction)
        return EngineResult(M=self.mass_matrix(q), h=self.velocity_term(q, qd), g=self.gravity_term(q),
                            C=self.coriolis_matrix(q, qd), friction=friction)

    def constrained_dynamics(self, q, qd, tau) -> ConstrainedResult:
        """``q̈`` and the generalized reaction of the robot's constraints at a consistent state, under
        the drives ``τ`` (form (10.40)); raises :class:`ConstraintsUnsupported` if the engine has none.

        A floating robot's are brought from the engine's free joint: the engine is driven by ``τ_e`` with
        ``Tᵀ τ_e = τ``, its acceleration ``v̇ = T q̈ + Ṫ q̇`` gives ``q̈``, its reaction ``Q_e`` gives ``Tᵀ Q_e``."""
        if self.robot.floating:
            q_e, v, T, dT = self.floating_state(q, qd)
            vdot, reaction, how = self._constrained_dynamics(q_e, v, np.linalg.solve(T.T, self._checked(tau, "tau")))
            qdd = np.linalg.solve(T, vdot - dT @ self._checked(qd, "qd"))
            return ConstrainedResult(qdd, T.T @ reaction, how)
        qdd, reaction, how = self._constrained_dynamics(self._to_engine_order(q, "q"), self._to_engine_order(qd, "qd"),
                                                        self._to_engine_order(tau, "tau"))
        return ConstrainedResult(self._to_robot_order(qdd), self._to_robot_order(reaction), how)

    def _constrained_dynamics(self, q, qd, tau):
        raise ConstraintsUnsupported(f"{self.name} does not solve constrained dynamics here")

    def close(self) -> None:  # noqa: B027 - not abstract: an engine without native resources has nothing to close
        """Release native resources (nothing to release by default)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(robot={self.robot.name!r}, dof={self.dof})"

    # -- sizes and orders ----------------------------------------------------
    def _checked(self, values, label: str) -> np.ndarray:
        """``values`` as a float vector of one entry per joint (robot order), after checking its size."""
        vector = np.asarray(values, dtype=float)
        if vector.shape != (self.dof,):
            received = f"shape {vector.shape}" if vector.ndim != 1 else f"{vector.shape[0]} entries"
            raise ValueError(f"{self.name}: {label} must have {self.dof} entries (one per joint of robot "
                             f"'{self.robot.name}'), received {received}")
        return vector

    def _to_engine_order(self, values, label: str) -> np.ndarray:
        """``values`` (robot order) as a float vector in engine order, after checking its size."""
        engine_vector = np.empty(self.dof)
        engine_vector[self._engine_index] = self._checked(values, label)
        return engine_vector

    def _to_robot_order(self, values: np.ndarray) -> np.ndarray:
        """An engine-order vector or square matrix, in robot order (a fresh array)."""
        values = np.asarray(values, dtype=float)
        if values.ndim == 1:
            return values[self._engine_index].copy()
        return values[np.ix_(self._engine_index, self._engine_index)].copy()
