"""Drake as a reference engine: a continuous ``MultibodyPlant<double>`` on the robot's URDF.

=====================  ==============================================================
``M(q)``               ``CalcMassMatrix`` (Drake's composite-body algorithm)
``C(q, q̇) q̇``          ``CalcBiasTerm`` (``C(q, v) v``, gravity excluded)
``g(q)``               ``−CalcGravityGeneralizedForces``
=====================  ==============================================================

The plant is the one the Drake peer builds (:mod:`eombench.benchmarks.engines.drake_plant`): the exported
URDF (:func:`~eombench.robots.export.to_urdf`) read by Drake's parser into
``MultibodyPlant(time_step=0.0)``, the root link welded to the world, the robot's gravity vector;
coordinate ``k`` of the robot is Drake's ``GetJointByName(robot.joints[k].name).velocity_start()``.
The parser reads strictly: what it would only warn about (an element it ignores) is a
:class:`~eombench.robots.model.ModelError` in one line, not a silently different model.

Armature and friction (:mod:`~eombench.benchmarks.engines.drake_plant`): the reflected inertia is in
``CalcMassMatrix``; the joints' damping is Drake's joint damping, which ``CalcBiasTerm`` leaves out — the engine's
:meth:`~.base.ReferenceEngine.joint_friction` is ``damping · v`` of each joint (``GetDampingVector``); Drake has
no dry friction (:attr:`DrakeEngine.friction_terms` is ``viscous`` alone).

Sign of gravity.  Drake writes its equations ``M v̇ + C(q, v) v = τ_g(q) + τ``: ``τ_g``, the
generalized force of gravity, is on the right-hand side, so eombench's ``g`` (on the left of
(10.9)) is ``−τ_g``.  Drake gives no Christoffel symbols (no Coriolis matrix here).

Constraints.  A continuous ``MultibodyPlant`` does not support constraints (Drake's coupler,
ball, distance and weld constraints need a discrete plant and its SAP solver, whose constraints
are compliant); the URDF carries the spanning tree only.  So, as for PyBullet, ``M``, ``h`` and
``g`` are those of the tree, and :meth:`constrained_dynamics` raises
:class:`~.base.ConstraintsUnsupported`.

Size.  Every array is ``n × n`` at most (``M``; 8 MB at n = 1000) and Drake's algorithms are
``O(n)`` (bias, gravity) or ``O(n²)`` (mass matrix) in time.  Measured with Drake 1.51 on
``chain:1000``: the engine is built in 0.5 s (0.25 s of it Drake's parser and ``Finalize``), ``M``,
``h``, ``g`` take 25 ms at a state, and the process grows by 0.15 GB (the plant about 100 · n² bytes:
32 MB at n = 500, 103 MB at n = 1000), nothing like one ``n × n × n`` tensor (8 GB).  Nothing on the
way recurses once per body in Python.

``pydrake`` (the ``drake`` distribution, in the ``peers`` extra) is imported when the first
engine is built, not with this module (half a second that the benchmark cells, which do not
compare with Drake, do not pay); the module only checks that it is installed.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from eombench.benchmarks.engines import EngineUnavailable
from eombench.benchmarks.engines.base import ConstraintsUnsupported, ReferenceEngine
from eombench.benchmarks.engines.drake_plant import (
    coordinate_indices,
    drake_urdf,
    free_body_indices,
    plant_from_urdf,
    root_link,
)
from eombench.robots.floating import WORLD, quaternion_wxyz
from eombench.robots.model import ModelError, Robot

if importlib.util.find_spec("pydrake") is None:      # the registry then holds a placeholder
    raise ModuleNotFoundError("No module named 'pydrake'", name="pydrake")


class DrakeEngine(ReferenceEngine):
    """Drake's ``MultibodyPlant<double>`` (continuous) on the meshless URDF of the robot, fixed base."""

    name = "drake"
    distribution = "drake"
    friction_terms = ("viscous",)
    friction_left_out = "MultibodyPlant has no joint friction (Drake's parser refuses <dynamics friction>)"

    def _load(self, robot: Robot) -> list[int]:
        try:
            import pydrake.multibody.plant  # noqa: F401 - the import that the module leaves to here
        except ImportError as error:

            raise EngineUnavailable(f"reference engine 'drake' is not available ({error}); install it with "
                                    "'pip install drake'") from None
        root = root_link(robot)
        try:
            self.plant = plant_from_urdf(drake_urdf(robot), root, robot.gravity, strict=True, weld=not robot.floating)
        except RuntimeError as error:
            what = " ".join(str(error).split())
            raise ModelError(f"Drake could not read the exported URDF: {what}", source=robot.name) from None
        self.context = self.plant.CreateDefaultContext()
        q_index, v_index = coordinate_indices(robot, self.plant)
        self._damping = np.zeros(self.plant.num_velocities())            # each joint's damping, by its velocity
        for joint in robot.joints[robot.base.coordinates if robot.floating else 0:]:
            drake_joint = self.plant.GetJointByName(joint.name)
            self._damping[drake_joint.velocity_start()] = drake_joint.GetDampingVector(self.context)[0]
        if not robot.floating:
            if q_index != v_index:
                raise ModelError("Drake placed a joint's position and velocity at different indices",
                                 source=robot.name)
            return v_index
        self._q_index, self._v_index = q_index, v_index
        self._free_q, free_v, _ = free_body_indices(robot, self.plant)
        linear, angular = range(free_v + 3, free_v + 6), range(free_v, free_v + 3)   # v = (ω_WB, v_WB)
        return [*linear, *angular, *v_index]

    free_velocity = (WORLD, WORLD)
    """Drake's quaternion floating joint: ``v = (ω_WB, v_WB)``, the trunk's angular and linear velocity in the
    world's axes (``QuaternionFloatingJoint``)."""

    def _configuration(self, position, rotation, joints):
        """Drake's ``q``: the free body's ``(q_w, q_x, q_y, q_z, x, y, z)``, each joint's value at its position
        index."""
        q = np.zeros(self.plant.num_positions())
        q[self._q_index] = joints[self._v_index]
        q[self._free_q:self._free_q + 7] = (*quaternion_wxyz(rotation), *position)
        return q

    def _at(self, q, qd=None):
        self.plant.SetPositions(self.context, q)
        self.plant.SetVelocities(self.context, np.zeros(self.plant.num_velocities()) if qd is None else qd)
        return self.context

    def _mass_matrix(self, q):
        return self.plant.CalcMassMatrix(self._at(q))     # both triangles, exactly symmetric (tested)

    def _velocity_term(self, q, qd):
        return self.plant.CalcBiasTerm(self._at(q, qd))

    def _gravity_term(self, q):
        return -self.plant.CalcGravityGeneralizedForces(self._at(q))      # g = −τ_g (module docstring)

    def _joint_friction(self, q, qd):
        """``damping · v``: Drake's joint damping (module docstring)."""
        return self._damping * qd

    def _constrained_dynamics(self, q, qd, tau):
        raise ConstraintsUnsupported("drake does not solve constrained dynamics here (a continuous MultibodyPlant "
                                     "has no constraints)")
