"""MuJoCo as a reference engine: the joint-space inertia and the bias force of ``mj_forward``.

=====================  ==========================================================
``M(q)``               ``mj_fullM`` of ``d.qM`` after ``mj_forward``
``C(q, q̇) q̇``          ``qfrc_bias`` of a copy of the model with zero gravity
``g(q)``               ``qfrc_bias`` at ``q̇ = 0``
=====================  ==========================================================

Constrained dynamics (10.40): the MJCF carries the robot's constraints as ``<equality>`` (``connect``,
``weld``, ``joint`` with ``polycoef``; :func:`~eombench.robots.export.to_mjcf`).  MuJoCo's equality
constraints are soft: the constraint force solves ``(A + R) f = a_ref − J q̈₀`` with the regularizer
``R = (1 − d)/d · diag(A)`` from the impedance ``d`` of ``solimp``.  The engine uses the stiffest settings
MuJoCo accepts (:data:`STIFF_SOLIMP`, :data:`STIFF_SOLREF`), so ``q̈`` differs from the hard constraint by
about ``(1 − d)/d`` relative; ``q̈ = qacc`` and the generalized reaction ``qfrc_constraint`` after
``mj_forward`` with ``qfrc_applied = τ``.

MuJoCo's ``qfrc_bias`` is ``C(q, q̇) q̇ + g(q)``; splitting it with a gravity-free
copy of the model avoids subtracting two large numbers.  The model comes from
:func:`~eombench.robots.export.to_mjcf`: no geoms (so no contacts), no limits, no springs, so MuJoCo adds
nothing to (10.9) but what the robot's joints carry; this is checked when the model is loaded.

Armature and friction.  Each joint's ``armature`` is on the diagonal of ``qM`` (MuJoCo's reflected inertia, the
model's ``I_a``).  Its ``damping`` is MuJoCo's passive force ``qfrc_passive = −f_v q̇`` (MuJoCo keeps it out of
``qfrc_bias``): the engine's :meth:`~.base.ReferenceEngine.joint_friction` is ``−qfrc_passive``, so that
``M q̈ + h + g + D = τ`` is MuJoCo's ``qM q̈ + qfrc_bias − qfrc_passive``.  Its ``frictionloss`` is not a force
law: MuJoCo solves it as a constraint, with the contacts, a force within ``[−f_c, f_c]`` found with the
accelerations (soft, by ``solref``/``solimp``), which appears in ``qfrc_constraint`` and in none of ``qM``,
``qfrc_bias``, ``qfrc_passive``.  So the engine has no dry friction to compare (:attr:`friction_terms` is
``viscous`` alone: eombench's ``f_c sgn q̇`` is compared with Pinocchio's), takes ``frictionloss`` out of its model
(so that its constrained accelerations carry the bodies, the drives and the damping), and does not solve the
constrained dynamics of a robot with dry friction (:class:`~.base.ConstraintsUnsupported`).

Deep trees.  MuJoCo reads XML with a parser that stops at
:data:`~eombench.robots.export.MUJOCO_XML_MAX_BODY_DEPTH` nested bodies, and MJCF nests one body per
link, so a chain of more joints than that has no MJCF MuJoCo can read.  Such a robot is handed over as
:func:`~eombench.robots.export.to_mjspec`, the same model built through MuJoCo's model-editing API
(compiled, it is the model of the MJCF to the last bit; the tests compare every array).
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from eombench.benchmarks.engines.base import ConstraintsUnsupported, ReferenceEngine
from eombench.robots.export import MUJOCO_XML_MAX_BODY_DEPTH, body_depth, massless_bodies, to_mjcf, to_mjspec
from eombench.robots.floating import BODY, WORLD, quaternion_wxyz
from eombench.robots.model import ModelError, Robot


def compile_model(robot: Robot, **solver) -> mujoco.MjModel:
    """MuJoCo's compiled model of ``robot``: its MJCF (:func:`~eombench.robots.export.to_mjcf`), or, for a tree
    nested deeper than MuJoCo's XML parser reads, the same model built by :func:`~eombench.robots.export.to_mjspec`.
    ``solver``: ``solref`` and ``solimp`` for every equality."""
    if body_depth(robot) <= MUJOCO_XML_MAX_BODY_DEPTH:
        return mujoco.MjModel.from_xml_string(to_mjcf(robot, **solver))
    return to_mjspec(robot, **solver).compile()


def _dense_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """``M`` as a dense ``(nv, nv)`` array from the sparse ``data.qM``.

    ``mj_fullM`` changed its signature: MuJoCo 3.3 and later (including 4.x)
    take ``(m, d, dst)``; older releases take ``(m, dst, M)``.
    """
    dense = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, dense)
    except TypeError:
        mujoco.mj_fullM(model, dense, data.qM)
    return dense


STIFF_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
"""Impedance ``d = 0.9999`` everywhere (MuJoCo's largest): a regularizer 1e-4 of the constraint's inertia."""
STIFF_SOLREF = (0.0002, 1.0)
"""Time constant 0.2 ms, critically damped (with ``timestep`` 1e-4, above MuJoCo's floor of 2 steps)."""


class MujocoEngine(ReferenceEngine):
    """MuJoCo on the MJCF export of the robot (nested bodies, explicit full inertias)."""

    name = "mujoco"
    distribution = "mujoco"
    friction_terms = ("viscous",)
    """``damping`` is MuJoCo's passive force; ``frictionloss`` a constraint, not a force law (module docstring)."""
    friction_left_out = "MuJoCo's frictionloss is a constraint solved with the contacts, not a force law"

    def _load(self, robot: Robot) -> list[int]:
        self.model = compile_model(robot)
        self.model.opt.gravity[:] = np.asarray(robot.gravity, dtype=float)
        self._check_joint_dynamics(robot)
        self.model.dof_frictionloss[:] = 0.0     # a constraint, not a force law: out of the engine (docstring)
        self.model_without_gravity = copy.copy(self.model)      # a deep copy (mj_copyModel)
        self.model_without_gravity.opt.gravity[:] = 0.0
        self.data = mujoco.MjData(self.model)
        self.data_without_gravity = mujoco.MjData(self.model_without_gravity)
        self._check_nothing_added(robot)
        index = self._free_joint(robot) if robot.floating else []
        for joint in robot.joints[len(index):]:
            try:
                mj_joint = self.model.joint(joint.name)
            except KeyError:
                raise ModelError("MuJoCo's model has no joint of this name", source=robot.name,
                                 element=f"joint '{joint.name}'") from None
            index.append(int(mj_joint.dofadr[0]))
            if int(mj_joint.qposadr[0]) != index[-1] + robot.floating:
                raise ModelError("MuJoCo placed the joint's position and velocity at different addresses",
                                 source=robot.name, element=f"joint '{joint.name}'")
        return index

    free_velocity = (WORLD, BODY)
    """MuJoCo's free joint: ``qvel`` holds the linear velocity in the world's axes, then the angular velocity
    in the body's own (MuJoCo's documentation, "Floating objects": "the linear velocity is in the global frame,
    the angular velocity is in the local frame")."""

    @classmethod
    def limit_exceeded(cls, robot: Robot) -> str | None:
        """A robot whose exported MJCF would have a moving body without mass (a massless link that is not
        between two joints of one body): MuJoCo refuses it."""
        massless = massless_bodies(robot)
        if not massless:
            return None
        return (f"mujoco cannot take the exported model: link '{massless[0]}' would be a moving body without mass, "
                "which MuJoCo refuses (\"mass and inertia of moving bodies must be larger than mjMINVAL\")")

    def _free_joint(self, robot: Robot) -> list[int]:
        try:
            joint = self.model.joint(robot.base.name)
        except KeyError:
            raise ModelError("MuJoCo's model has no free joint of this name", source=robot.name,
                             element=f"free joint '{robot.base.name}'") from None
        if int(joint.type[0]) != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError("MuJoCo made it another kind of joint than a free joint", source=robot.name,
                             element=f"free joint '{robot.base.name}'")
        self._free_qpos, self._free_joint_id = int(joint.qposadr[0]), int(joint.id)
        return list(range(int(joint.dofadr[0]), int(joint.dofadr[0]) + 6))

    def _configuration(self, position, rotation, joints):
        """MuJoCo's ``qpos``: the free joint's position and quaternion ``(w, x, y, z)``, each hinge or slide
        at its ``qposadr`` (its value from its ``dofadr``)."""
        q = np.zeros(self.model.nq)
        for j in range(self.model.njnt):
            if j != self._free_joint_id:
                q[self.model.jnt_qposadr[j]] = joints[self.model.jnt_dofadr[j]]
        q[self._free_qpos:self._free_qpos + 7] = (*position, *quaternion_wxyz(rotation))
        return q

    def _check_nothing_added(self, robot: Robot) -> None:
        """MuJoCo must evaluate exactly (10.9): one coordinate per joint, no extra forces or inertia."""
        m = self.model
        problems = []
        nq = robot.dof + 1 if robot.floating else robot.dof        # a free joint: a quaternion, three rates
        if not (m.nq, m.nv) == (nq, robot.dof):
            problems.append(f"nq = {m.nq}, nv = {m.nv} instead of {nq} and {robot.dof}")
        if m.ngeom:
            problems.append(f"{m.ngeom} geoms (contacts)")
        if np.any(m.dof_frictionloss != 0):
            problems.append("friction loss (a constraint)")
        if np.any(m.jnt_stiffness != 0):
            problems.append("joint stiffness (springs)")
        if np.any(m.jnt_limited):
            problems.append("joint limits")
        if np.any(getattr(m, "body_gravcomp", 0) != 0):
            problems.append("gravity compensation")
        if problems:
            raise ModelError(f"MuJoCo's model would change the equations of motion: {', '.join(problems)}",
                             source=robot.name)

    def _check_joint_dynamics(self, robot: Robot) -> None:
        """MuJoCo's compiled armature, damping and friction loss are the robot's, joint for joint."""
        m = self.model
        for joint in robot.joints[robot.base.coordinates if robot.floating else 0:]:
            try:
                dof = int(m.joint(joint.name).dofadr[0])
            except KeyError:
                continue                      # named in _load's own check

            for label, values, value in (("armature", m.dof_armature, joint.armature),
                                         ("damping", m.dof_damping, joint.damping),
                                         ("frictionloss", m.dof_frictionloss, joint.friction)):
                if float(values[dof]) != float(value):
                    raise ModelError(f"MuJoCo compiled {label} {float(values[dof])!r}, the model has {float(value)!r}",
                                     source=robot.name, element=f"joint '{joint.name}'")

    def _forward(self, model, data, q, qd):
        data.qpos[:] = q
        data.qvel[:] = qd
        mujoco.mj_forward(model, data)
        return data

    def _mass_matrix(self, q):
        data = self._forward(self.model, self.data, q, np.zeros(self.model.nv))
        return _dense_mass_matrix(self.model, data)

    def _velocity_term(self, q, qd):
        return self._forward(self.model_without_gravity, self.data_without_gravity, q, qd).qfrc_bias.copy()

    def _gravity_term(self, q):
        return self._forward(self.model, self.data, q, np.zeros(self.model.nv)).qfrc_bias.copy()

    def _joint_friction(self, q, qd):
        """``D = −qfrc_passive``: the joints' damping, MuJoCo's passive force (no springs: checked at loading)."""
        return -self._forward(self.model, self.data, q, qd).qfrc_passive.copy()

    def _constrained_dynamics(self, q, qd, tau):
        if self.robot.has_joint_dynamics("friction"):
            raise ConstraintsUnsupported("mujoco: the robot's dry friction is MuJoCo's frictionloss, a constraint "
                                         "solved with the equalities, not the force law f_c sgn q̇ of the methods")
        if not hasattr(self, "_constrained_model"):
            self._constrained_model = compile_model(self.robot, solref=STIFF_SOLREF, solimp=STIFF_SOLIMP)
            self._constrained_model.opt.gravity[:] = np.asarray(self.robot.gravity, dtype=float)
            self._constrained_model.opt.timestep = 1e-4
            self._constrained_data = mujoco.MjData(self._constrained_model)
        data = self._constrained_data
        data.qfrc_applied[:] = tau
        self._forward(self._constrained_model, data, q, qd)
        return data.qacc.copy(), data.qfrc_constraint.copy(), (
            f"mj_forward with <equality>, solimp {STIFF_SOLIMP[0]:g}, solref {STIFF_SOLREF[0]:g} s (soft)")
