"""Pinocchio as a reference engine: CRBA, RNEA and the Christoffel-consistent Coriolis matrix.

=====================  =====================================================
``M(q)``               ``pin.crba`` (fills the upper triangle; mirrored here)
``C(q, q̇) q̇``          ``pin.rnea(q, q̇, 0)`` on a copy of the model without gravity
``g(q)``               ``pin.computeGeneralizedGravity``
``C(q, q̇)``            ``pin.computeCoriolisMatrix`` (``Ṁ − 2C`` skew-symmetric)
=====================  =====================================================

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
