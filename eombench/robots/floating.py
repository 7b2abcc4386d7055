"""A floating base: the free joint between the world and a robot's trunk, as six one-coordinate joints.

The handout's form (10.9) covers a floating base as it stands: with the trunk's position and three angles as
generalized coordinates, the robot is a holonomic system like any other.  eombench writes the free joint as six
joints of the kinds every method already knows (:data:`~eombench.robots.model.FREE_JOINT_PARTS`):

============  ===========  ==============================================================
coordinate    joint        meaning
============  ===========  ==============================================================
``x, y, z``   prismatic    the position of the trunk's frame origin, in the world
``ψ`` (yaw)   revolute     about the world's ``z``
``θ`` (pitch) revolute     about the ``y`` the yaw turned
``φ`` (roll)  revolute     about the ``x`` the yaw and pitch turned
============  ===========  ==============================================================

so that the trunk's rotation is ``R = Rz(ψ) Ry(θ) Rx(φ)`` (Z–Y–X Euler angles), with five massless links between
the six joints.  Every method forms (10.9) for it without a line of its own; the massless links add nothing to
``a``, ``Γ`` or ``Q``.  Why six joints and not a joint kind of its own: the operation counts of both on ``solo12``
are in the README.

The singularity.  At ``θ = ±π/2`` yaw and roll turn about one axis: the velocity map :func:`velocity_map` loses
rank and the metric tensor ``a`` is singular there.  The form holds everywhere else; checks draw the pitch within
``±``:data:`PITCH_LIMIT`.

Engines have free joints of their own, with their own coordinates (a quaternion, and the trunk's twist in the
world's or the trunk's axes).  :func:`velocity_map` gives the exact map ``v = S(q) q̇`` from the rates of the six
coordinates to such a twist, and ``Ṡ q̇``, so that an engine's terms can be brought to these coordinates:
``M = Sᵀ M_e S``, ``C q̇ = Sᵀ (M_e Ṡ q̇ + C_e v)``, ``g = Sᵀ g_e``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from eombench.robots.constraints import JointCoupling
from eombench.robots.model import (
    FREE_JOINT_PARTS,
    FloatingBase,
    Joint,
    Link,
    ModelError,
    Robot,
    check_inertial,
    quaternion_from_rotation,
)

PITCH_LIMIT = math.pi / 2 - math.pi / 8
"""States for checks draw the pitch ``θ`` within ``±(π/2 − π/8)`` (±67.5°), away from the singular ±90°."""

POSITION_RANGE = (-1.0, 1.0)
"""States draw the trunk's position within this range (metres) along each world axis."""

FREE_RANGES = (POSITION_RANGE, POSITION_RANGE, POSITION_RANGE, (-math.pi, math.pi), (-PITCH_LIMIT, PITCH_LIMIT),
               (-math.pi, math.pi))
"""The sampling range of each of the six coordinates (the joints' ``lower``/``upper``, used only for states)."""

DEFAULT_NAME = "root_joint"
"""The free joint's name where the source gives none (Pinocchio's name for the free flyer it adds)."""


def free_joints(name: str) -> tuple[tuple[Link, ...], tuple[Joint, ...]]:
    """The five massless links and six joints of a free joint named ``name``: joint ``k`` moves link ``k + 1``
    from link ``k`` (link 0 the world, link 6 the trunk, not included)."""
    links, joints = [], []
    for k, ((part, kind, axis), (lower, upper)) in enumerate(zip(FREE_JOINT_PARTS, FREE_RANGES)):
        if k:
            links.append(Link(f"{name}_{FREE_JOINT_PARTS[k - 1][0]}_link"))
        joints.append(Joint(f"{name}_{part}", kind, k, k + 1, axis=axis, lower=lower, upper=upper))
    return tuple(links), tuple(joints)


def make_floating(robot: Robot, name: str = DEFAULT_NAME, *, world: str = "world") -> Robot:
    """``robot`` with its base set free: its root link becomes the trunk, moved by a free joint ``name``.

    Coordinates ``0..5`` are the free joint's (``x, y, z, yaw, pitch, roll``), the robot's own follow in their
    order.  A constraint on the old base (link 0) is on the trunk now; a joint coupling keeps its joints.  The
    old root link must have a physical mass and inertia (it moves now).  A robot that already floats is
    refused; so is a robot read from a Denavit–Hartenberg table of the same frames, whose table no longer
    describes the floating robot (the table is dropped).
    """
    if robot.floating:
        raise ModelError(f"already floating (free joint '{robot.base.name}')", source=robot.source or robot.name)
    parts = len(FREE_JOINT_PARTS)
    trunk = robot.links[0]
    try:
        check_inertial(trunk)
    except ModelError as error:
        raise ModelError(f"the root link '{trunk.name}' would be the floating trunk, and a moving body needs "
                         f"physical mass properties: {error.what}", source=robot.source or robot.name) from None
    used = {link.name for link in robot.links} | {joint.name for joint in robot.joints}
    virtual, free = free_joints(name)
    clashes = sorted(used & ({world} | {link.name for link in virtual} | {joint.name for joint in free}))
    if clashes:
        raise ModelError(f"the free joint '{name}' needs the names {', '.join(map(repr, clashes))}, which the "
                         "robot uses already; rename them", source=robot.source or robot.name)
    shift = lambda link: link + parts  # noqa: E731 - every old link moves down by the six new joints
    joints = free + tuple(replace(j, parent=shift(j.parent), child=shift(j.child)) for j in robot.joints)
    links = (Link(world),) + virtual + robot.links
    constraints = []
    for c in robot.constraints:
        if isinstance(c, JointCoupling):
            constraints.append(replace(c, joint=c.joint + parts, leader=c.leader + parts))
        else:
            constraints.append(replace(c, body1=shift(c.body1), body2=shift(c.body2)))
    assembly = None if robot.assembly is None else (0.0,) * parts + tuple(robot.assembly)
    return replace(robot, links=links, joints=joints, constraints=tuple(constraints), assembly=assembly,
                   base=FloatingBase(name), dh=None)


# ---------------------------------------------------------------------------
# The trunk's pose and the velocity map to an engine's free joint
# ---------------------------------------------------------------------------


def _rot(axis: int, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    if axis == 0:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == 1:
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def trunk_pose(q) -> tuple[np.ndarray, np.ndarray]:
    """Position ``p`` and rotation ``R = Rz(ψ) Ry(θ) Rx(φ)`` of the trunk's frame in the world, from the six
    free-joint coordinates ``q[0:6] = (x, y, z, ψ, θ, φ)``."""
    x, y, z, yaw, pitch, roll = (float(v) for v in q[:6])
    return np.array([x, y, z]), _rot(2, yaw) @ _rot(1, pitch) @ _rot(0, roll)


def quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` of the rotation matrix ``R``."""
    return np.array(quaternion_from_rotation(R))


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


WORLD, BODY = "world", "body"
"""The axes an engine gives a free joint's linear or angular velocity in: the world's, or the trunk's own."""


def velocity_map(q, qd, *, linear: str, angular: str) -> tuple[np.ndarray, np.ndarray]:
    """``S`` and ``Ṡ`` (6 × 6) of the map ``(v, ω) = S(q) q̇`` from the rates of the six free-joint coordinates to
    the trunk's linear velocity ``v`` (of its frame origin) and angular velocity ``ω``, each in the ``world``'s or
    the ``body``'s axes.

    With ``R = Rz(ψ) Ry(θ) Rx(φ)`` and the rates ``(ψ̇, θ̇, φ̇)``:
    ``ω_world = E_w (ψ̇, θ̇, φ̇)``, ``E_w = [e_z, Rz e_y, Rz Ry e_x]``; ``ω_body = Rᵀ ω_world = E_b (ψ̇, θ̇, φ̇)``;
    ``v_world = ṗ``, ``v_body = Rᵀ ṗ``.  ``Ṡ`` is the time derivative along ``q̇``, so that the engine's
    acceleration is ``S q̈ + Ṡ q̇`` (``d/dt Rᵀ = −[ω_body]× Rᵀ``).
    """
    if linear not in (WORLD, BODY) or angular not in (WORLD, BODY):
        raise ValueError(f"linear and angular are '{WORLD}' or '{BODY}', got {linear!r}, {angular!r}")
    _, R = trunk_pose(q)
    yaw, pitch, roll = (float(v) for v in q[3:6])
    dyaw, dpitch, droll = (float(v) for v in qd[3:6])
    cy, sy, cp, sp, cr, sr = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch), math.cos(roll),
                              math.sin(roll))
    E_world = np.array([[0.0, -sy, cy * cp], [0.0, cy, sy * cp], [1.0, 0.0, -sp]])
    dE_world = np.array([[0.0, -cy * dyaw, -sy * cp * dyaw - cy * sp * dpitch],
                         [0.0, -sy * dyaw, cy * cp * dyaw - sy * sp * dpitch],
                         [0.0, 0.0, -cp * dpitch]])
    E_body = np.array([[-sp, 0.0, 1.0], [cp * sr, cr, 0.0], [cp * cr, -sr, 0.0]])
    dE_body = np.array([[-cp * dpitch, 0.0, 0.0],
                        [-sp * sr * dpitch + cp * cr * droll, -sr * droll, 0.0],
                        [-sp * cr * dpitch - cp * sr * droll, -cr * droll, 0.0]])
    omega_body = E_body @ np.array([dyaw, dpitch, droll])
    S, dS = np.zeros((6, 6)), np.zeros((6, 6))
    if linear == WORLD:
        S[0:3, 0:3] = np.eye(3)
    else:
        S[0:3, 0:3] = R.T
        dS[0:3, 0:3] = -_skew(omega_body) @ R.T
    S[3:6, 3:6], dS[3:6, 3:6] = (E_world, dE_world) if angular == WORLD else (E_body, dE_body)
    return S, dS
