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
dynamics ``forwardDynamics(q, v, τ, J, J̇ q̇)`` (it solves ``J q̈ = −J̇ q̇``) with the harness's ``J`` — Pinocchio then contributes
``M`` and the bias, not the Jacobian.  The generalized reaction is ``J_pinᵀ λ_pin``.

The velocity term comes from a gravity-free model rather than from
``nonLinearEffects − g``, so that it is not the small difference of two large
numbers when gravity dominates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from eombench.robots.export import to_urdf
from eombench.robots.model import ModelError, Robot

from .base import ReferenceEngine


class PinocchioEngine(ReferenceEngine):
    """Pinocchio (``pin``) on the meshless URDF of the robot, fixed base."""

    name = "pinocchio"
    distribution = "pin"

    def _load(self, robot: Robot) -> list[int]:
        self.model = pin.buildModelFromXML(to_urdf(robot))
        self.model.gravity = pin.Motion(np.asarray(robot.gravity, dtype=float), np.zeros(3))
        self.model_without_gravity = self.model.copy()
        self.model_without_gravity.gravity = pin.Motion.Zero()
        self.data = self.model.createData()
        self.data_without_gravity = self.model_without_gravity.createData()
        if not self.model.nq == self.model.nv == robot.dof:
            raise ModelError(f"Pinocchio built a model with nq = {self.model.nq}, nv = {self.model.nv} from the "
                             f"exported URDF; expected {robot.dof} (one coordinate per joint)", source=robot.name)
        index = []
        for joint in robot.joints:
            if not self.model.existJointName(joint.name):
                raise ModelError("Pinocchio's model has no joint of this name", source=robot.name,
                                 element=f"joint '{joint.name}'")
            index.append(self.model.joints[self.model.getJointId(joint.name)].idx_v)
        return index

    def _mass_matrix(self, q):
        upper = pin.crba(self.model, self.data, q)
        return np.triu(upper) + np.triu(upper, 1).T

    def _velocity_term(self, q, qd):
        return pin.rnea(self.model_without_gravity, self.data_without_gravity, q, qd, np.zeros(self.dof)).copy()

    def _gravity_term(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def _coriolis_matrix(self, q, qd):
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """``τ = M q̈ + C q̇ + g`` by ``pin.rnea`` (robot order)."""
        tau = pin.rnea(self.model, self.data, self._to_engine_order(q, "q"), self._to_engine_order(qd, "qd"),
                       self._to_engine_order(qdd, "qdd"))
        return self._to_robot_order(tau)

    # -- constraints (10.40) ---------------------------------------------------
    def _joint_id(self, link: int) -> int:
        return 0 if link == 0 else self.model.getJointId(self.robot.joints[link - 1].name)

    def _constraint_models(self):
        from eombench.robots.constraints import JointCoupling, Weld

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
        from eombench.robots.constraints import numerics

        N = numerics(self.robot)
        q_r, qd_r = q[self._engine_index], qd[self._engine_index]          # robot order
        J_engine = np.zeros((N.m, self.dof))
        J_engine[:, self._engine_index] = N.J(q_r)
        drift = N.Jdot_qd(q_r, qd_r)                                      # Pinocchio solves J q̈ = −drift
        qdd = pin.forwardDynamics(self.model, self.data, q, qd, tau, J_engine, drift).copy()
        return qdd, J_engine.T @ self.data.lambda_c, "forwardDynamics (KKT with the harness's J)"
