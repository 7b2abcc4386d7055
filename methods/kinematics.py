"""Kinematics shared by every method: coordinates, frames, axes, centres of mass.

This is not a method; it is what all methods start from.  For body ``i``
(moved by joint ``i``) it gives, in the world frame and as functions of ``q``:
the orientation ``R_i``, the joint axis ``e_i``, a point ``o_i`` of the axis,
the centre of mass ``r_i`` (handout: the position vector of ``C_i``), the
central inertia ``J_Ci = R_i J_i R_iᵀ`` and the mass ``m_i``; and the placement
of body ``i`` in its parent (for the recursive method).

Besides the bodies, what the joints add (THEORY.md, "Armature and friction"): the rotors' reflected inertias
``I_a`` (:func:`rotor_inertias`) and the joints' friction ``f_v q̇ + f_c sgn q̇`` (:func:`joint_friction`,
:func:`dissipation_forces`) — the same data for every method, which each takes its own way (its docstring
says how); a robot without them gets empty results and forms exactly the equations of its rigid bodies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

from eombench.methods.algebra import Backend, Mat, Vec, axis_rotation, mat, numbers_times, placed, vec
from eombench.robots.constraints import JointCoupling, Weld, vee_skew
from eombench.robots.model import IDENTITY3, ZERO3, Joint, Link, Robot


@dataclass(frozen=True)
class Coordinates:
    """The symbols of a formation: ``q``, ``q̇``, ``q̈``, the joint drives ``τ`` and, for a
    constrained robot, the multipliers ``λ_ν`` of its kept constraint rows (10.40)."""

    q: list
    qd: list
    qdd: list
    tau: list
    lam: list = ()

    @property
    def n(self) -> int:
        return len(self.q)


def coordinates(backend: Backend, n: int, multipliers: int = 0) -> Coordinates:
    """Symbols ``q1..qn``, ``dq1..dqn``, ``ddq1..ddqn``, ``tau1..taun`` and ``lam1..lamm``."""
    return Coordinates(backend.symbols("q", n), backend.symbols("dq", n), backend.symbols("ddq", n),
                       backend.symbols("tau", n), backend.symbols("lam", multipliers) if multipliers else [])


@dataclass(frozen=True)
class BodyFrame:
    """Body ``i`` of the chain, its geometry and inertia.

    Local quantities (``R_local``, ``p_local``, ``axis_local``, ``com_local``,
    ``inertia_local``) are in the body's own frame or its parent's, the placement formed with the frame, the body's
    constants (``mass``, ``com_local``, ``inertia_local``) as backend scalars when first asked for; the world
    quantities (``R``, ``position``, ``origin``, ``axis``, ``com``, ``inertia``) are formed when a method first
    asks for them (and once): a recursion in body axes (Newton–Euler, the composite bodies) never builds the
    world rotations and the world inertias ``R J Rᵀ``, the longest expressions of the kinematics.
    """

    index: int
    parent: int | None
    revolute: bool
    # local: placement of body i in its parent, and its own constants
    R_local: Mat          # body frame -> parent frame
    p_local: Vec          # body frame origin, in parent coordinates
    axis_local: Vec       # joint axis in the body frame
    joint_origin: Vec     # the joint frame's origin in the parent frame (before motion)
    joint: Joint = field(repr=False, compare=False)   # its fixed origin in the parent (model numbers)
    link: Link = field(repr=False, compare=False)
    backend: Backend = field(repr=False, compare=False)
    parent_frame: BodyFrame | None = field(default=None, repr=False, compare=False)

    # the body's own constants, made when a method first asks (the composite bodies fold them in Python first)
    @cached_property
    def mass(self):
        """``m_i``."""
        return self.backend.constant(self.link.mass)

    @cached_property
    def com_local(self) -> Vec:
        """``C_i`` in the body frame."""
        return vec(self.backend, self.link.com)

    @cached_property
    def inertia_local(self) -> Mat:
        """``J_Ci`` in the body frame."""
        return mat(self.backend, self.link.inertia)

    @cached_property
    def joint_axis(self) -> Vec:
        """The joint axis in the parent frame (fixed there): ``R0 e``, folded in the model's numbers."""
        return vec(self.backend, numbers_times(self.joint.origin_rotation, self.joint.axis))

    # world
    @cached_property
    def R(self) -> Mat:
        """Body frame -> world."""
        return self.R_local if self.parent_frame is None else self.parent_frame.R @ self.R_local

    @cached_property
    def position(self) -> Vec:
        """The origin of the body frame."""
        up = self.parent_frame
        return self.p_local if up is None else up.position + up.R @ self.p_local

    @cached_property
    def origin(self) -> Vec:
        """``o_i``: a point of joint axis ``i`` (the joint frame origin before motion)."""
        up = self.parent_frame
        return self.joint_origin if up is None else up.position + up.R @ self.joint_origin

    @cached_property
    def axis(self) -> Vec:
        """``e_i``: the unit joint axis."""
        return self.joint_axis if self.parent_frame is None else self.parent_frame.R @ self.joint_axis

    @cached_property
    def com(self) -> Vec:
        """``r_i``: the position of the centre of mass ``C_i``."""
        return self.position + self.R @ self.com_local

    @cached_property
    def inertia(self) -> Mat:
        """``J_Ci`` in world axes, ``R_i J_i R_iᵀ``."""
        return self.R @ self.inertia_local @ self.R.T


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
        R0, p0 = joint.origin_rotation, vec(backend, joint.origin_xyz)
        axis_local = vec(backend, joint.axis)
        if joint.is_revolute:       # R0 (numbers) times the turn: a quarter turn of the file costs only signs
            R_local = placed(backend, R0, axis_rotation(backend, axis_local, backend.cos(q[i]), backend.sin(q[i])))
            p_local = p0
        else:
            R_local = mat(backend, R0)
            p_local = p0 + vec(backend, numbers_times(R0, joint.axis)) * q[i]
        frames.append(BodyFrame(
            index=i, parent=parent, revolute=joint.is_revolute, R_local=R_local, p_local=p_local,
            axis_local=axis_local, joint_origin=p0, joint=joint, link=link, backend=backend,
            parent_frame=None if parent is None else frames[parent]))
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


# ---------------------------------------------------------------------------
# What the joints add to the rigid bodies: rotors and friction
# ---------------------------------------------------------------------------


def rotor_inertias(robot: Robot, backend: Backend) -> dict[int, object]:
    """``{γ: I_a}`` of the coordinates whose joint carries an armature: the reflected inertia ``I_a = G² I_m``
    of a rotor turning with ``q̇^γ`` about the joint's axis (or a reflected mass along a slide).

    In the model every engine uses (MuJoCo's ``armature``, Pinocchio's ``model.armature``, Drake's reflected
    inertia) the rotor's kinetic energy is ``½ I_a (q̇^γ)²``: its angular-velocity coefficient is ``e_γ`` for
    its own coordinate alone (the carrier's rotation and the gyroscopic coupling left out), so it adds the
    constant ``I_a`` to ``a_γγ`` (10.8) and nothing to ``Γ`` (8.20) or ``Q``.  A robot without armature: ``{}``."""
    return {k: backend.constant(j.armature) for k, j in enumerate(robot.joints) if j.armature != 0}


def joint_friction(robot: Robot, backend: Backend, qd: list, *, viscous: bool = True,
                   dry: bool = True) -> dict[int, object]:
    """``{γ: D_γ}``, the friction torque (force, for a slide) of joint ``γ`` against its motion,
    ``D_γ = f_v q̇^γ + f_c sgn q̇^γ``, for the coordinates whose joint has friction (``viscous``, ``dry``: which
    parts).  It is the pair of couples (forces) ``∓D_γ e_γ`` across the joint, on the body and on its carrier:
    its virtual work is ``−D_γ δq^γ``, so it is the non-potential active force ``Q^f_γ = −D_γ`` of (10.10), and
    ``E_γ`` of (10.9) gains ``+D_γ``.  A robot without friction: ``{}``.

    Dry friction is the sign model ``f_c sgn q̇``, with ``sgn 0 = 0``, not a smooth ``f_c tanh(q̇/ε)``:

    * the check stays exact: ``sgn`` of a rational is −1, 0 or 1, so the residuals are still evaluated in exact
      rational arithmetic (a ``tanh`` is transcendental, and its ``ε`` is a number no robot file gives);
    * it is what the files mean: URDF's ``friction`` and MuJoCo's ``frictionloss`` are Coulomb friction, a force
      of size ``f_c`` against the motion; and it is linear in ``f_c`` with the regressor column ``sgn q̇`` that
      SymPyBotics and OpenSYMORO use;
    * at rest the true force is anywhere in the cone ``[−f_c, f_c]`` (whatever holds the joint), not a function
      of the state; ``sgn 0 = 0`` takes its middle, so ``Q = −E(q, 0, 0)`` and ``g`` stay gravity's;
    * its derivative is zero wherever it has one, so ``½ ∂²E/∂q̇²`` stays the Christoffel symbols.

    A simulator that integrates through ``q̇ = 0`` must smooth it or solve the sticking (MuJoCo's
    ``frictionloss`` is such a constraint); the equations formed here hold for every ``q̇``, with ``sgn 0 = 0``."""
    out = {}
    for k, j in enumerate(robot.joints):
        terms = []
        if viscous and j.damping != 0:
            terms.append(backend.constant(j.damping) * qd[k])                  # f_v q̇^γ
        if dry and j.friction != 0:
            terms.append(backend.constant(j.friction) * backend.sign(qd[k]))   # f_c sgn q̇^γ
        if terms:
            out[k] = terms[0] if len(terms) == 1 else terms[0] + terms[1]
    return out


def dissipation_forces(robot: Robot, backend: Backend, qd: list) -> tuple[object | None, dict[int, object]]:
    """Rayleigh's dissipation function of the viscous friction, ``ℛ = ½ Σ_γ f_v (q̇^γ)²`` (``None`` without
    damping), and the friction forces that come from it, ``{γ: ∂ℛ/∂q̇^γ + f_c sgn q̇^γ}`` — the derivative on the
    backend, the dry part (the derivative of ``f_c |q̇^γ|``) written out, since no backend differentiates an
    absolute value to a sign: :func:`joint_friction`'s ``D_γ`` by the energy methods' route."""
    half, R = backend.constant(1) / 2, None
    for k, j in enumerate(robot.joints):
        if j.damping != 0:
            term = half * backend.constant(j.damping) * qd[k] * qd[k]
            R = term if R is None else R + term
    dR_dqd = backend.jacobian([R], qd)[0] if R is not None else [backend.zero] * len(qd)     # ∂ℛ/∂q̇^γ
    dry = joint_friction(robot, backend, qd, viscous=False)
    forces = {}
    for k, j in enumerate(robot.joints):
        parts = ([dR_dqd[k]] if j.damping != 0 else []) + ([dry[k]] if k in dry else [])
        if parts:
            forces[k] = parts[0] if len(parts) == 1 else parts[0] + parts[1]
    return R, forces


# ---------------------------------------------------------------------------
# Constraints (10.40): where the cuts are, and what their multipliers stand for
# ---------------------------------------------------------------------------


def link_frame(backend: Backend, bodies: list[BodyFrame], link: int) -> tuple[Mat, Vec]:
    """World rotation and origin of link ``link`` (``0``: the fixed base, the world frame)."""
    if link == 0:
        return mat(backend, IDENTITY3), vec(backend, ZERO3)
    return bodies[link - 1].R, bodies[link - 1].position


def body_of(link: int) -> int | None:
    """The body (= coordinate) index of a link; ``None`` for the base, which does not move."""
    return None if link == 0 else link - 1


@dataclass(frozen=True)
class CutReaction:
    """A force ``force`` applied at the world point ``point`` of body ``body`` and a couple ``moment``
    (world axes), linear in the multipliers ``λ``."""

    body: int
    point: Vec
    force: Vec
    moment: Vec


def cut_reactions(robot: Robot, backend: Backend, bodies: list[BodyFrame], q: list, lam: list) -> list[CutReaction]:
    """The reactions of the cuts that the multipliers ``λ_ν`` stand for (the table of
    :mod:`eombench.robots.constraints`), on the moving bodies only.

    * loop closure: ``F = Σ λ_ν e_ν`` (world axes, kept rows) on body 1 at ``P1``, ``−F`` on body 2 at ``P2``;
    * weld: the same force at the frame origins, and the couple ``μ = F_1 Bᵀ λ_rot``
      (``B = ½(tr G · I − G)``, ``G = F_1ᵀ F_2``) on body 1, ``−μ`` on body 2;
    * joint coupling ``q_j = p(q_i)``: a drive ``λ`` across joint ``j`` (a couple ``λ e_j`` on body ``j``
      and ``−λ e_j`` on its parent, or for a prismatic joint a force pair along ``e_j`` at one point) and
      ``−λ p'(q_i)`` across joint ``i``.
    """
    zero = Vec((backend.zero,) * 3)
    half = backend.constant(1) / 2
    out: list[CutReaction] = []

    def on(link, point, force, moment):
        if body_of(link) is not None:
            out.append(CutReaction(body_of(link), point, force, moment))

    def across(joint: int, drive):
        """A drive across joint ``joint``: on its body, and the opposite on its parent, at one point."""
        b = bodies[joint]
        force, moment = (zero, b.axis * drive) if b.revolute else (b.axis * drive, zero)
        on(joint + 1, b.position, force, moment)
        on(robot.joints[joint].parent, b.position, -force, -moment)

    nu = 0
    for c in robot.constraints:
        values = [backend.zero] * c.size            # λ on the kept rows, 0 on the dropped ones
        for r in c.rows:
            values[r] = lam[nu]
            nu += 1
        if isinstance(c, JointCoupling):
            slope, power = backend.zero, backend.constant(1)          # p'(q_i) = Σ_k k c_k q_i^(k−1)
            for k, ck in enumerate(c.coefficients[1:], start=1):
                slope = slope + backend.constant(ck) * k * power
                power = power * q[c.leader]
            across(c.joint, values[0])
            across(c.leader, -(values[0] * slope))
            continue
        (R1, p1), (R2, p2) = link_frame(backend, bodies, c.body1), link_frame(backend, bodies, c.body2)
        F = Vec(values[:3])
        couple = zero
        if isinstance(c, Weld):
            F1, F2 = R1 @ mat(backend, c.rotation1), R2 @ mat(backend, c.rotation2)
            G = F1.T @ F2                                              # relative rotation of the weld frames
            trace = G[0, 0] + G[1, 1] + G[2, 2]
            B_T = Mat(tuple(((trace if i == j else backend.zero) - G[j, i]) * half for j in range(3))
                      for i in range(3))
            couple = F1 @ (B_T @ Vec(values[3:]))                      # μ = F_1 Bᵀ λ_rot
        on(c.body1, p1 + R1 @ vec(backend, c.point1), F, couple)
        on(c.body2, p2 + R2 @ vec(backend, c.point2), -F, -couple)
    return out


def constraint_equations(robot: Robot, backend: Backend, bodies: list[BodyFrame], q: list) -> list:
    """The kept rows ``f^ν(q)`` of the robot's constraints, from the bodies' frames: ``r_P1 − r_P2`` for a
    loop closure; that and ``½ vee(Gᵀ − G)`` of the weld frames' relative rotation ``G = F_1ᵀ F_2`` for a
    weld; ``q_j − Σ c_k q_i^k`` for a coupling."""
    f = []
    for c in robot.constraints:
        if isinstance(c, JointCoupling):
            follow, power = backend.zero, backend.constant(1)
            for ck in c.coefficients:
                follow = follow + backend.constant(ck) * power
                power = power * q[c.leader]
            rows = [q[c.joint] - follow]
        else:
            (R1, p1), (R2, p2) = link_frame(backend, bodies, c.body1), link_frame(backend, bodies, c.body2)
            rows = list((p1 + R1 @ vec(backend, c.point1)) - (p2 + R2 @ vec(backend, c.point2)))
            if isinstance(c, Weld):
                G = (R1 @ mat(backend, c.rotation1)).T @ (R2 @ mat(backend, c.rotation2))
                rows += list(vee_skew(G.rows))
        f += [rows[r] for r in c.rows]
    return f
