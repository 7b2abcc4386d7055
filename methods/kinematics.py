"""Kinematics shared by every method: coordinates, frames, axes, centres of mass.

This is not a method; it is what all methods start from.  For body ``i``
(moved by joint ``i``) it gives, in the world frame and as functions of ``q``:
the orientation ``R_i``, the joint axis ``e_i``, a point ``o_i`` of the axis,
the centre of mass ``r_i`` (handout: the position vector of ``C_i``), the
central inertia ``J_Ci = R_i J_i R_iᵀ`` and the mass ``m_i``; and the placement
of body ``i`` in its parent (for the recursive method).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..robots.model import Robot
from .algebra import Backend, Mat, Vec, axis_rotation, mat, vec


@dataclass(frozen=True)
class Coordinates:
    """The symbols of a formation: ``q``, ``q̇``, ``q̈`` and the joint drives ``τ``."""

    q: list
    qd: list
    qdd: list
    tau: list

    @property
    def n(self) -> int:
        return len(self.q)


def coordinates(backend: Backend, n: int) -> Coordinates:
    """Symbols ``q1..qn``, ``dq1..dqn``, ``ddq1..ddqn``, ``tau1..taun``."""
    return Coordinates(backend.symbols("q", n), backend.symbols("dq", n), backend.symbols("ddq", n),
                       backend.symbols("tau", n))


@dataclass(frozen=True)
class BodyFrame:
    """Body ``i`` of the chain, its geometry and inertia.

    Local quantities (``R_local``, ``p_local``, ``axis_local``, ``com_local``,
    ``inertia_local``) are in the body's own frame or its parent's; the others
    are in the world frame.
    """

    index: int
    parent: int | None
    revolute: bool
    mass: object
    # local: placement of body i in its parent, and its own constants
    R_local: Mat          # body frame -> parent frame
    p_local: Vec          # body frame origin, in parent coordinates
    axis_local: Vec       # joint axis in the body frame
    com_local: Vec        # C_i in the body frame
    inertia_local: Mat    # J_Ci in the body frame
    # world
    R: Mat                # body frame -> world
    position: Vec         # origin of the body frame
    origin: Vec           # o_i: a point of joint axis i (the joint frame origin before motion)
    axis: Vec             # e_i: unit joint axis
    com: Vec              # r_i: position of the centre of mass C_i
    inertia: Mat          # J_Ci in world axes


def forward_kinematics(robot: Robot, backend: Backend, q: list) -> list[BodyFrame]:
    """Frames of all bodies as functions of the coordinates ``q``.

    Joint ``i`` first places its frame by the fixed origin ``(R0, p0)`` in the
    parent frame, then moves: a rotation by ``q^i`` about ``axis`` (revolute) or
    a translation ``q^i · axis`` (prismatic).
    """
    frames: list[BodyFrame] = []
    for i, joint in enumerate(robot.joints):
        link = robot.links[joint.child]
        parent = robot.parent_body(i)
        R0, p0 = mat(backend, joint.origin_rotation), vec(backend, joint.origin_xyz)
        axis_local = vec(backend, joint.axis)
        if joint.is_revolute:
            R_local = R0 @ axis_rotation(backend, axis_local, backend.cos(q[i]), backend.sin(q[i]))
            p_local = p0
        else:
            R_local = R0
            p_local = p0 + (R0 @ axis_local) * q[i]
        axis0 = R0 @ axis_local                      # the axis in the parent frame, fixed there
        if parent is None:
            R, p = R_local, p_local
            origin, axis = p0, axis0
        else:
            R_parent, p_parent = frames[parent].R, frames[parent].position
            R = R_parent @ R_local
            p = p_parent + R_parent @ p_local
            origin = p_parent + R_parent @ p0
            axis = R_parent @ axis0
        com_local = vec(backend, link.com)
        inertia_local = mat(backend, link.inertia)
        frames.append(BodyFrame(
            index=i, parent=parent, revolute=joint.is_revolute, mass=backend.constant(link.mass),
            R_local=R_local, p_local=p_local, axis_local=axis_local, com_local=com_local,
            inertia_local=inertia_local,
            R=R, position=p, origin=origin, axis=axis, com=p + R @ com_local,
            inertia=R @ inertia_local @ R.T,
        ))
    return frames


def moved_by(robot: Robot, i: int) -> list[int]:
    """The coordinates ``α`` that move body ``i`` (its ancestors and itself)."""
    return robot.ancestors(i)


def gravity(robot: Robot, backend: Backend) -> Vec:
    """The gravity vector ``g`` of the world."""
    return vec(backend, robot.gravity)


def angular_velocity_coefficients(robot: Robot, bodies: list[BodyFrame]) -> list[dict[int, Vec]]:
    """The non-zero ``Ω_α(i)``: the axis ``e_α`` of every revolute joint ``α`` that moves body ``i``."""
    return [{alpha: bodies[alpha].axis for alpha in robot.ancestors(i) if bodies[alpha].revolute}
            for i in range(robot.dof)]


def angular_velocity(coefficients: dict[int, Vec], qd: list, zero: Vec) -> Vec:
    """``ω_i = Σ_α Ω_α(i) q̇^α`` from the coefficients of one body."""
    w = zero
    for alpha, e in coefficients.items():
        w = w + e * qd[alpha]
    return w
