"""Pinocchio as a reference engine: CRBA, RNEA and the Christoffel-consistent Coriolis matrix.

=====================  =====================================================
``M(q)``               ``pin.crba`` (fills the upper triangle; mirrored here)
``C(q, q̇) q̇``          ``pin.rnea(q, q̇, 0)`` on a copy of the model without gravity
``g(q)``               ``pin.computeGeneralizedGravity``
``C(q, q̇)``            ``pin.computeCoriolisMatrix`` (``Ṁ − 2C`` skew-symmetric)
=====================  =====================================================

Constrained dynamics (10.40): loop closures and welds become Pinocchio's own rigid constraint models
(``RigidConstraintModel`` of type ``CONTACT_3D`` / ``CONTACT_6D`` between the two joints, at the two
points or frames, ``LOCAL``), solved by ``constraintDynamics`` (proximal, ``mu`` = 1e-12): Pinocchio forms
its own constraint Jacobian and drift.  Joint couplings have no rigid constraint model there (its mimic
joints remove the coordinate instead), so a robot with couplings is solved by Pinocchio's KKT forward
dynamics ``forwardDynamics(q, v, τ, J, J̇ q̇)`` (it solves ``J q̈ = −J̇ q̇``) with the harness's ``J`` —
Pinocchio then contributes
``M`` and the bias, not the Jacobian.  The generalized reaction is ``J_pinᵀ λ_pin``.

Armature and friction.  Pinocchio's URDF parser reads ``<dynamics damping friction>`` into ``model.damping`` and
``model.friction`` (checked against the robot's when the model is built) and no rotor inertia; the engine sets
``model.armature`` from the robot's joints, which ``crba`` puts on the diagonal of ``M`` and ``rnea`` multiplies
by ``q̈`` (Pinocchio's reflected inertia).  Pinocchio's algorithms apply no friction: the engine's
:meth:`~.base.ReferenceEngine.joint_friction` is the joint torques ``model.damping · v + model.friction ·
sgn v`` of its fields (viscous and dry: :attr:`friction_terms`), :meth:`PinocchioEngine.inverse_dynamics` adds them
to ``rnea``, and the constrained dynamics are driven by ``τ − D(q̇)``.

The velocity term comes from a gravity-free model rather than from
``nonLinearEffects − g``, so that it is not the small difference of two large
numbers when gravity dominates.  Both models share one ``pin.Data`` (a workspace
that every algorithm used here fills afresh).

Size.  A ``pin.Data`` holds, whatever is computed, tensors of second-order
derivatives of ``nv × nv × nv`` entries: measured with Pinocchio 4.1 for nv = 200
to 400, one takes 33 · nv³ bytes once built (four such tensors of doubles) and
twice that, 65 · nv³, at the peak while it is built — 1 GB at nv = 250, 65 GB at
nv = 1000 (:data:`DATA_PEAK_BYTES_PER_NV3`).  A robot whose ``Data`` would not fit in
the memory available is refused in one line (:meth:`PinocchioEngine.limit_exceeded`)
before Pinocchio tries (the operating system would kill the process instead).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from eombench.benchmarks.engines.base import ConstraintsUnsupported, ReferenceEngine, available_memory
from eombench.robots.assembly import numerics
from eombench.robots.constraints import JointCoupling, Weld
from eombench.robots.export import to_urdf
from eombench.robots.floating import quaternion_wxyz
from eombench.robots.model import ModelError, Robot

DATA_PEAK_BYTES_PER_NV3 = 66
"""Peak bytes per ``nv³`` while a ``pin.Data`` is built (measured 65.4 to 67.2 for nv = 200 to 400)."""


class PinocchioEngine(ReferenceEngine):
    """Pinocchio (``pin``) on the meshless URDF of the robot, fixed base."""

    name = "pinocchio"
    distribution = "pin"
    friction_terms = ("viscous", "dry")
    """``model.damping`` and ``model.friction`` as joint torques (module docstring)."""

    @classmethod
    def limit_exceeded(cls, robot: Robot) -> str | None:
        """A robot whose ``pin.Data`` would need more memory than is available (the operating system would
        kill the process while Pinocchio builds it)."""
        nv = robot.dof                      # one coordinate per revolute or prismatic joint (checked in _load)
        needed, available = DATA_PEAK_BYTES_PER_NV3 * nv ** 3, available_memory()
        if available is None or needed <= available:
            return None
        return (f"pinocchio cannot take a model of {nv} coordinates: Pinocchio's Data holds nv x nv x nv tensors of "
                f"second-order derivatives, about {needed / 1e9:.3g} GB to build for nv = {nv}, and "
                f"{available / 1e9:.3g} GB of memory are available")

    def _load(self, robot: Robot) -> list[int]:
        self.model = pin.buildModelFromXML(to_urdf(robot))
        self._joint_dynamics(robot)
        self.model.gravity = pin.Motion(np.asarray(robot.gravity, dtype=float), np.zeros(3))
        self.model_without_gravity = self.model.copy()
        self.model_without_gravity.gravity = pin.Motion.Zero()
        self.data = self.data_without_gravity = self.model.createData()
        nq = robot.dof + 1 if robot.floating else robot.dof        # the free flyer: a quaternion, three rates
        if not (self.model.nq, self.model.nv) == (nq, robot.dof):
            raise ModelError(f"Pinocchio built a model with nq = {self.model.nq}, nv = {self.model.nv} from the "
                             f"exported URDF; expected {nq} and {robot.dof}", source=robot.name)
        index = []
        if robot.floating:
            index = self._free_flyer(robot)
        for joint in robot.joints[len(index):]:
            if not self.model.existJointName(joint.name):
                raise ModelError("Pinocchio's model has no joint of this name", source=robot.name,
                                 element=f"joint '{joint.name}'")
            index.append(self.model.joints[self.model.getJointId(joint.name)].idx_v)
        return index

    def _joint_dynamics(self, robot: Robot) -> None:
        """``model.armature`` from the robot's joints; ``model.damping`` and ``model.friction`` as Pinocchio read them
        from the URDF, checked to be the robot's."""
        m = self.model
        for joint in robot.joints[robot.base.coordinates if robot.floating else 0:]:
            if not m.existJointName(joint.name):
                continue                      # named in _load's own check
            v = m.joints[m.getJointId(joint.name)].idx_v
            m.armature[v] = float(joint.armature)
            for label, read, value in (("damping", m.damping[v], joint.damping), ("friction", m.friction[v],
                                                                                  joint.friction)):
                if float(read) != float(value):
                    raise ModelError(f"Pinocchio read {label} {float(read)!r} from the URDF, the model has "
                                     f"{float(value)!r}", source=robot.name, element=f"joint '{joint.name}'")

    def _free_flyer(self, robot: Robot) -> list[int]:
        """The velocity indices of the free flyer (the exported URDF's ``floating`` joint): the trunk's linear,
        then angular velocity, both in the trunk's axes (``LOCAL``)."""
        name = robot.base.name
        joint = self.model.joints[self.model.getJointId(name)] if self.model.existJointName(name) else None
        if joint is None or joint.shortname() != "JointModelFreeFlyer":
            raise ModelError("Pinocchio's model has no free flyer of this name", source=robot.name,
                             element=f"free joint '{name}'")
        self._free_q = joint.idx_q
        return list(range(joint.idx_v, joint.idx_v + 6))

    def _configuration(self, position, rotation, joints):
        """Pinocchio's ``q``: the free flyer's position and quaternion ``(x, y, z, w)``, then each joint's value
        at its ``idx_q``."""
        q = np.zeros(self.model.nq)
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            if joint.idx_q != self._free_q:
                q[joint.idx_q] = joints[joint.idx_v]
        w, x, y, z = quaternion_wxyz(rotation)
        q[self._free_q:self._free_q + 7] = (*position, x, y, z, w)
        return q

    def _mass_matrix(self, q):
        upper = pin.crba(self.model, self.data, q)
        return np.triu(upper) + np.triu(upper, 1).T

    def _velocity_term(self, q, qd):
        return pin.rnea(self.model_without_gravity, self.data_without_gravity, q, qd, np.zeros(self.dof)).copy()

    def _gravity_term(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def _coriolis_matrix(self, q, qd):
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def _joint_friction(self, q, qd):
        """``model.damping · v + model.friction · sgn v``: the joint torques of Pinocchio's friction fields."""
        return np.asarray(self.model.damping) * qd + np.asarray(self.model.friction) * np.sign(qd)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """``τ = M q̈ + C q̇ + g + D(q̇)`` by ``pin.rnea`` and the joints' friction (robot order); for a floating
        robot ``Tᵀ (rnea(q_e, T q̇, T q̈ + Ṫ q̇) + D_e)``."""
        if self.robot.floating:
            q_e, v, T, dT = self.floating_state(q, qd)
            a = T @ self._checked(qdd, "qdd") + dT @ self._checked(qd, "qd")
            return T.T @ (pin.rnea(self.model, self.data, q_e, v, a) + self._joint_friction(q_e, v))
        q_e, v = self._to_engine_order(q, "q"), self._to_engine_order(qd, "qd")
        tau = pin.rnea(self.model, self.data, q_e, v, self._to_engine_order(qdd, "qdd"))
        return self._to_robot_order(tau + self._joint_friction(q_e, v))

    # -- the regressor of the standard parameters --------------------------------
    def regressor(self, q, qd, qdd, parameters) -> np.ndarray:
        """``Y`` of ``τ = Y π`` by ``pin.computeJointTorqueRegressor`` (robot order of rows), its columns those of
        ``parameters`` (:func:`~eombench.robots.inertial.inertial_parameters`): one block of ten columns per body
        with mass, Pinocchio's block of that body's joint
        (``model.inertias[1:]``: a floating robot's trunk is the free flyer's); each of Pinocchio's other blocks must
        be a massless joint's.  A floating robot's rows are ``Tᵀ Y_e(q_e, T q̇, T q̈ + Ṫ q̇)``, as
        :meth:`inverse_dynamics`.  Pinocchio's regressor is the rigid bodies'; the joints' columns (armature,
        viscous and dry friction, which :meth:`inverse_dynamics` adds) are ``q̈^γ``, ``q̇^γ``, ``sgn q̇^γ`` of the
        state (:meth:`~eombench.robots.inertial.InertialParameters.joint_columns`), appended."""
        if self.robot.floating:
            q_e, v, T, dT = self.floating_state(q, qd)
            a = T @ self._checked(qdd, "qdd") + dT @ self._checked(qd, "qd")
            rows = T.T @ pin.computeJointTorqueRegressor(self.model, self.data, q_e, v, a)
        else:
            rows = pin.computeJointTorqueRegressor(self.model, self.data, self._to_engine_order(q, "q"),
                                                   self._to_engine_order(qd, "qd"),
                                                   self._to_engine_order(qdd, "qdd"))[self._engine_index]
        blocks = self.parameter_blocks(parameters.bodies)
        return np.concatenate([rows[:, 10 * (jid - 1):10 * jid] for jid in blocks]
                              + [parameters.joint_columns(q, qd, qdd)], axis=1)

    def parameter_blocks(self, bodies) -> list[int]:
        """Pinocchio's joint id of each 0-based body of ``bodies`` (the free flyer's for a floating robot's trunk),
        after checking that every other joint of Pinocchio's model carries no mass."""
        names = [self.robot.base.name if self.robot.floating and i == self.robot.base.trunk - 1
                 else self.robot.joints[i].name for i in bodies]
        ids = [self.model.getJointId(name) for name in names]
        for jid in set(range(1, self.model.njoints)) - set(ids):
            inertia = self.model.inertias[jid]
            if inertia.mass != 0 or np.any(inertia.inertia != 0):
                raise ModelError(f"Pinocchio's joint '{self.model.names[jid]}' carries mass ({inertia.mass:g} kg) "
                                 "that no body of eombench's model has", source=self.robot.name)
        return ids

    # -- constraints (10.40) ---------------------------------------------------
    def _joint_id(self, link: int) -> int:
        return 0 if link == 0 else self.model.getJointId(self.robot.joints[link - 1].name)

    def _constraint_models(self):
        models = pin.StdVec_RigidConstraintModel()
        for c in self.robot.constraints:
            if isinstance(c, JointCoupling):
                return None
            kind = pin.ContactType.CONTACT_6D if isinstance(c, Weld) else pin.ContactType.CONTACT_3D
            R1 = np.asarray(c.rotation1, dtype=float) if isinstance(c, Weld) else np.eye(3)
            R2 = np.asarray(c.rotation2, dtype=float) if isinstance(c, Weld) else np.eye(3)
            models.append(pin.RigidConstraintModel(
                kind, self.model, self._joint_id(c.body1), pin.SE3(R1, np.asarray(c.point1, dtype=float)),
                self._joint_id(c.body2), pin.SE3(R2, np.asarray(c.point2, dtype=float)), pin.ReferenceFrame.LOCAL))
        return models

    def _constrained_dynamics(self, q, qd, tau):
        tau = tau - self._joint_friction(q, qd)          # Pinocchio applies no friction: the drives net of it
        if self.robot.floating and any(isinstance(c, JointCoupling) for c in self.robot.constraints):
            raise ConstraintsUnsupported("pinocchio: a floating robot's joint couplings have no rigid constraint "
                                         "model here (its KKT path takes the harness's J in its own coordinates)")
        if not hasattr(self, "_constraints"):
            self._constraints = self._constraint_models()
            if self._constraints is not None:
                self._constraint_datas = pin.StdVec_RigidConstraintData()
                for cm in self._constraints:
                    self._constraint_datas.append(cm.createData())
                pin.initConstraintDynamics(self.model, self.data, self._constraints, self._constraint_datas)
        if self._constraints is not None:
            settings = pin.ProximalSettings(1e-14, 1e-12, 200)
            qdd = pin.constraintDynamics(self.model, self.data, q, qd, tau, self._constraints,
                                         self._constraint_datas, settings).copy()
            J = pin.getConstraintsJacobian(self.model, self.data, self._constraints, self._constraint_datas)
            return qdd, J.T @ self.data.lambda_c, "constraintDynamics (Pinocchio's rigid constraint models)"

        N = numerics(self.robot)
        q_r, qd_r = q[self._engine_index], qd[self._engine_index]          # robot order
        J_engine = np.zeros((N.m, self.dof))
        J_engine[:, self._engine_index] = N.J(q_r)
        drift = N.Jdot_qd(q_r, qd_r)                                      # Pinocchio solves J q̈ = −drift
        qdd = pin.forwardDynamics(self.model, self.data, q, qd, tau, J_engine, drift).copy()
        return qdd, J_engine.T @ self.data.lambda_c, "forwardDynamics (KKT with the harness's J)"
