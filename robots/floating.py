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
``a``, ``Γ`` or ``Q``.  Why six joints and not a joint kind of its own: the six joints are exactly the handout's
chain (one coordinate, one axis ``e_α`` or slide per body), so every method's ``T_α(i)``, ``Ω_α(i)`` and
recursions hold as they are, and a new method needs to know nothing of floating bases; what the massless links
cost the recursive methods is the passing of the trunk's motion and wrench through five frames at one point
(single-axis rotations, which the backends' folding of the zero masses and offsets leaves small).  A joint kind
of its own was not built to compare with.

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


WORLD_LINK = "world"
"""The name a URDF gives the world link its root is fixed to (``<link name="world"/>`` and a fixed joint)."""


def root_left_unattached(robot: Robot) -> bool:
    """Whether ``robot`` is a URDF file's robot whose root link the file attaches to nothing (no ``world`` link
    above it): read on a fixed base by convention, as Pinocchio and PyBullet read it, though most legged robots'
    files mean it to float.  An arm whose file welds it to ``world``, a DH table's or an MJCF file's robot (their
    base is the world) and a robot that floats are not."""
    return (not robot.floating and robot.source.lower().endswith(".urdf")
            and robot.links[0].name.lower() != WORLD_LINK)


def describe_base(robot: Robot) -> str:
    """One line on the robot's base for the verbs' reports, or ``""`` where there is nothing to say: where it
    floats, its free joint and coordinates; where a URDF file leaves its root unattached
    (:func:`root_left_unattached`), that its root link is welded to the world and how to set it free (a file's
    floating robot read with its root welded says nothing of it itself).  A fixed base the file fixes itself
    needs no line."""
    if robot.floating:
        parts = " ".join(part for part, _, _ in FREE_JOINT_PARTS)
        return (f"floating base: free joint '{robot.base.name}' moves '{robot.links[robot.base.trunk].name}', "
                f"coordinates {parts} (Z-Y-X Euler angles, pitch drawn within ±{math.degrees(PITCH_LIMIT):.1f}°); "
                "engines' own free joints compared through v = S(q) q̇")
    if root_left_unattached(robot):
        return (f"fixed base: the file leaves its root link '{robot.links[0].name}' unattached, read here as welded "
                "to the world (append '+floating' to the robot to set it free)")
    return ""


# ---------------------------------------------------------------------------
# The trunk's pose and the velocity map to an engine's free joint
# ---------------------------------------------------------------------------


def rotation_zyx(yaw, pitch, roll, cos, sin) -> list[list]:
    """``Rz(ψ) Ry(θ) Rx(φ)`` written out, for any scalars with ``cos`` and ``sin``."""
    cy, sy, cp, sp, cr, sr = cos(yaw), sin(yaw), cos(pitch), sin(pitch), cos(roll), sin(roll)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def trunk_pose(q) -> tuple[np.ndarray, np.ndarray]:
    """Position ``p`` and rotation ``R = Rz(ψ) Ry(θ) Rx(φ)`` of the trunk's frame in the world, from the six
    free-joint coordinates ``q[0:6] = (x, y, z, ψ, θ, φ)``."""
    x, y, z, yaw, pitch, roll = (float(v) for v in q[:6])
    return np.array([x, y, z]), np.array(rotation_zyx(yaw, pitch, roll, math.cos, math.sin))


def quaternion_wxyz(R: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` of the rotation matrix ``R``."""
    return np.array(quaternion_from_rotation(R))


WORLD, BODY = "world", "body"
"""The axes an engine gives a free joint's linear or angular velocity in: the world's, or the trunk's own."""


def velocity_map(q, qd, *, linear: str, angular: str) -> tuple[np.ndarray, np.ndarray]:
    """``S`` and ``Ṡ`` (6 × 6 float arrays) of :func:`velocity_map_entries` at a numeric state."""
    S, dS = velocity_map_entries([float(v) for v in q[:6]], [float(v) for v in qd[:6]], linear=linear,
                                 angular=angular, cos=math.cos, sin=math.sin)
    return np.array(S, dtype=float), np.array(dS, dtype=float)


def velocity_map_entries(q, qd, *, linear: str, angular: str, cos, sin) -> tuple[list[list], list[list]]:
    """``S`` and ``Ṡ`` (6 × 6, as lists of rows) of the map ``(v, ω) = S(q) q̇`` from the rates of the six
    free-joint coordinates to the trunk's linear velocity ``v`` (of its frame origin) and angular velocity
    ``ω``, each in the ``world``'s or the ``body``'s axes; for any scalars (floats, sympy, casadi, Drake
    expressions) with their ``cos`` and ``sin``.

    With ``R = Rz(ψ) Ry(θ) Rx(φ)`` and the rates ``(ψ̇, θ̇, φ̇)``:
    ``ω_world = E_w (ψ̇, θ̇, φ̇)``, ``E_w = [e_z, Rz e_y, Rz Ry e_x]``; ``ω_body = Rᵀ ω_world = E_b (ψ̇, θ̇, φ̇)``;
    ``v_world = ṗ``, ``v_body = Rᵀ ṗ``.  ``Ṡ`` is the time derivative along ``q̇``, so that the engine's
    acceleration is ``S q̈ + Ṡ q̇`` (``d/dt Rᵀ = −[ω_body]× Rᵀ``).
    """
    if linear not in (WORLD, BODY) or angular not in (WORLD, BODY):
        raise ValueError(f"linear and angular are '{WORLD}' or '{BODY}', got {linear!r}, {angular!r}")
    yaw, pitch, roll = q[3:6]
    dyaw, dpitch, droll = qd[3:6]
    cy, sy, cp, sp, cr, sr = cos(yaw), sin(yaw), cos(pitch), sin(pitch), cos(roll), sin(roll)
    zero = 0 * dyaw
    one = zero + 1
    if angular == WORLD:
        E = [[zero, -sy, cy * cp], [zero, cy, sy * cp], [one, zero, -sp]]
        dE = [[zero, -cy * dyaw, -sy * cp * dyaw - cy * sp * dpitch],
              [zero, -sy * dyaw, cy * cp * dyaw - sy * sp * dpitch],
              [zero, zero, -cp * dpitch]]
    else:
        E = [[-sp, zero, one], [cp * sr, cr, zero], [cp * cr, -sr, zero]]
        dE = [[-cp * dpitch, zero, zero],
              [-sp * sr * dpitch + cp * cr * droll, -sr * droll, zero],
              [-sp * cr * dpitch - cp * sr * droll, -cr * droll, zero]]
    if linear == WORLD:
        L = [[one if i == j else zero for j in range(3)] for i in range(3)]
        dL = [[zero] * 3 for _ in range(3)]
    else:
        R = rotation_zyx(yaw, pitch, roll, cos, sin)
        L = [[R[j][i] for j in range(3)] for i in range(3)]                    # Rᵀ
        w = [-sp * dyaw + droll, cp * sr * dyaw + cr * dpitch, cp * cr * dyaw - sr * dpitch]     # ω_body
        W = [[zero, -w[2], w[1]], [w[2], zero, -w[0]], [-w[1], w[0], zero]]
        dL = [[-sum((W[i][k] * L[k][j] for k in range(1, 3)), W[i][0] * L[0][j]) for j in range(3)]
              for i in range(3)]                                               # −[ω_body]× Rᵀ
    S = [L[i] + [zero] * 3 for i in range(3)] + [[zero] * 3 + E[i] for i in range(3)]
    dS = [dL[i] + [zero] * 3 for i in range(3)] + [[zero] * 3 + dE[i] for i in range(3)]
    return S, dS
