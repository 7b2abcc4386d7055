"""PyBullet as a reference engine: Bullet's multibody mass matrix and inverse dynamics.

=====================  ==============================================================
``M(q)``               ``calculateMassMatrix``
``C(q, q̇) q̇``          ``calculateInverseDynamics(q, q̇, 0)`` with the world's gravity set to zero
``g(q)``               ``calculateInverseDynamics(q, 0, 0)`` with the robot's gravity
=====================  ==============================================================

Each engine owns one ``DIRECT`` physics client (no GUI, no shared state) and
passes its id to every call; :meth:`PyBulletEngine.close` disconnects it.  The
model is the URDF of :func:`~eombench.robots.export.to_urdf`, loaded with a
fixed base and ``URDF_USE_INERTIA_FROM_FILE`` (otherwise Bullet recomputes
inertias from collision shapes, which this model does not have).

What Bullet is given (:func:`urdf_for_bullet`).  Bullet stores each link's inertia as principal
moments in a principal frame.  Given a full tensor, its URDF importer
diagonalizes it by Jacobi rotations that stop once the largest off-diagonal
entry is below 1e-6 of the trace, and keeps only the diagonal.  For a link
whose principal moments are close (a rod, a cylinder) in a rotated frame, that
changes ``M`` and ``C q̇`` by up to ~1e-5 relative (measured: 6e-6).  The URDF is
therefore handed over with every moving link's inertia already written in its
principal axes (``numpy.linalg.eigh``, exact to rounding): the same rigid
bodies, and nothing left for Bullet to diagonalize.  The fixed base, whose mass
properties do not enter (10.9), is handed over massless: with a rotated
inertial frame on the base, Bullet rotates gravity by it.

Size.  PyBullet's commands carry at most :data:`MAX_DEGREE_OF_FREEDOM` joint positions (128, the size of
the arrays in its command structures, ``MAX_DEGREE_OF_FREEDOM`` of ``SharedMemoryPublic.h``), and it does not
say so: measured with PyBullet 3.2.7 on random chains of 129 to 300 joints, ``calculateInverseDynamics`` takes
every position past the 128th as zero (``g`` equals Pinocchio's at ``q`` with those zeroed, to 1e-14) and
``calculateMassMatrix`` takes the 129th as zero.  A robot of more coordinates is refused in one line
(:meth:`PyBulletEngine.limit_exceeded`) rather than evaluated wrongly.

Floating bases.  PyBullet's dynamics commands take the joints only: for a body loaded with
``useFixedBase=False`` they still return the joints' mass matrix and torques (a 1 × 1 mass matrix for a
free trunk with one hinge), so a floating robot is refused in one line
(:meth:`PyBulletEngine.limit_exceeded`) and the other engines check it.

Armature and friction.  Bullet's multibody has no rotor inertia: a robot with armature is refused in one line
(:meth:`PyBulletEngine.limit_exceeded`), since its ``M`` would lack ``I_a``.  Its URDF importer reads
``<dynamics damping friction>`` into each joint's ``jointDamping`` and ``jointFriction`` (``getJointInfo``), which
``calculateInverseDynamics`` and ``calculateMassMatrix`` do not apply; the engine's
:meth:`~.base.ReferenceEngine.joint_friction` is those as joint torques, ``jointDamping · q̇ + jointFriction ·
sgn q̇`` (viscous and dry: what Bullet read from the file, to the last bit).

Bullet's native code prints to the process's file descriptors (a build-time
banner on import, warnings while loading and when it builds its dynamics tree);
that output is collected and shown only when loading fails, so that ``--json``
output on stdout stays clean.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from eombench.benchmarks.engines.base import ReferenceEngine
from eombench.robots.export import to_urdf
from eombench.robots.model import PRISMATIC, REVOLUTE, ModelError, Robot, rotation_rpy, rpy_from_rotation


@contextlib.contextmanager
def _native_output_collected():
    """Redirect file descriptors 1 and 2 to a temporary file; yield a list that
    receives the collected text when the block ends.

    Process-wide while it lasts (other threads' output is collected too); used
    only around PyBullet's import and model loading.
    """
    collected: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no such descriptors: nothing to protect
        yield collected
        return
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield collected
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            collected.append(sink.read().decode(errors="replace"))


with _native_output_collected():
    import pybullet

_BULLET_JOINT_TYPES = {REVOLUTE: pybullet.JOINT_REVOLUTE, PRISMATIC: pybullet.JOINT_PRISMATIC}

_INERTIA_ENTRIES = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

MAX_DEGREE_OF_FREEDOM = 128
"""The most joint positions PyBullet's ``calculateInverseDynamics`` and ``calculateMassMatrix`` read."""


def urdf_for_bullet(urdf: str) -> str:
    """``urdf`` rewritten so that Bullet reads the same dynamics as the other engines.

    * Every moving link's ``<inertial>`` is re-expressed in the principal axes
      of its inertia tensor: a tensor ``J`` given in the inertial frame
      ``(xyz, R0)`` becomes the diagonal of ``Λ`` in the frame ``(xyz, R0 V)``,
      where ``J = V Λ Vᵀ`` and ``V`` is a rotation.  Diagonal tensors stay as they are.
    * The fixed base (the root link) becomes massless, with its inertial frame
      at its link frame.  Its mass properties enter none of ``M``, ``C q̇``,
      ``g``; but with an ``rpy`` on the base's inertial origin, Bullet's inverse
      dynamics applies gravity rotated by that rotation (``g`` wrong by tens of
      percent for the example-robot-data Panda and double pendulum).
    """
    root = ET.fromstring(urdf)
    children = {joint.find("child").get("link") for joint in root.iter("joint")}
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if link.get("name") not in children:
            if inertial is not None:
                link.remove(inertial)
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(inertial, "mass", value="0")
            ET.SubElement(inertial, "inertia", {entry: "0" for entry in _INERTIA_ENTRIES})
        elif inertial is not None:
            _to_principal_axes(inertial)
    return ET.tostring(root, encoding="unicode")


def _to_principal_axes(inertial: ET.Element) -> None:
    inertia, origin = inertial.find("inertia"), inertial.find("origin")
    xx, xy, xz, yy, yz, zz = (float(inertia.get(entry, 0.0)) for entry in _INERTIA_ENTRIES)
    if xy == xz == yz == 0.0:
        return
    moments, axes = np.linalg.eigh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    frame = np.eye(3)
    if origin is None:
        origin = ET.SubElement(inertial, "origin", xyz="0 0 0")
    elif origin.get("rpy"):
        frame = np.array(rotation_rpy(*(float(x) for x in origin.get("rpy").split())), dtype=float)
    origin.set("rpy", " ".join(repr(float(x)) for x in rpy_from_rotation(frame @ axes)))
    for entry, value in zip(_INERTIA_ENTRIES, (moments[0], 0.0, 0.0, moments[1], 0.0, moments[2])):
        inertia.set(entry, repr(float(value)))


class PyBulletEngine(ReferenceEngine):
    """PyBullet on the meshless URDF of the robot, in its own ``DIRECT`` client."""

    name = "pybullet"
    distribution = "pybullet"
    friction_terms = ("viscous", "dry")
    """``jointDamping`` and ``jointFriction`` as joint torques (module docstring)."""

    _client: int | None = None

    @classmethod
    def limit_exceeded(cls, robot: Robot) -> str | None:
        """A robot of more coordinates than PyBullet's commands carry, a floating robot, or one with armature (see
        the module docstring)."""
        if robot.has_joint_dynamics("armature"):
            return ("pybullet cannot take a joint's armature (the reflected inertia of its rotor): Bullet's multibody "
                    "has no rotor inertia, so its calculateMassMatrix would lack I_a on the diagonal")
        if robot.floating:
            return ("pybullet does not take a floating base here: loaded with useFixedBase=False, its "
                    "calculateMassMatrix and calculateInverseDynamics still give the joints' terms only (measured "
                    "with PyBullet 3.2.7: a 1 x 1 mass matrix for a free trunk with one hinge, whatever base state "
                    "is passed), so it has no free-base terms to compare")
        if robot.dof <= MAX_DEGREE_OF_FREEDOM:
            return None
        return (f"pybullet cannot take a model of {robot.dof} coordinates: its calculateInverseDynamics and "
                f"calculateMassMatrix read at most {MAX_DEGREE_OF_FREEDOM} joint positions and silently take the "
                "others as zero")

    def _load(self, robot: Robot) -> list[int]:
        with _native_output_collected() as output:
            self._client = pybullet.connect(pybullet.DIRECT)
        if self._client < 0:
            raise RuntimeError(f"pybullet: could not open a DIRECT physics client{_tail(output)}")
        try:
            self.body = self._load_urdf(robot)
            self._gravity = [float(x) for x in robot.gravity]
            return self._coordinate_indices(robot)
        except BaseException:
            self.close()
            raise

    def _load_urdf(self, robot: Robot) -> int:
        """Load the robot into this client; return Bullet's body id."""
        fd, path = tempfile.mkstemp(prefix="eombench-", suffix=".urdf")
        try:
            with os.fdopen(fd, "w") as file:
                file.write(urdf_for_bullet(to_urdf(robot)))
            with _native_output_collected() as output:
                try:
                    body = pybullet.loadURDF(path, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                             physicsClientId=self._client)
                    # Bullet builds (and caches) its inverse-dynamics tree on the first call, with
                    # warnings on stdout (e.g. when it renormalizes an axis that is unit to rounding).
                    zeros = [0.0] * robot.dof
                    pybullet.calculateInverseDynamics(body, zeros, zeros, zeros, physicsClientId=self._client)
                    return body
                except pybullet.error as error:
                    failure = str(error)
        finally:
            os.unlink(path)
        raise ModelError(f"PyBullet could not load the exported URDF: {failure}{_tail(output)}", source=robot.name)

    def _coordinate_indices(self, robot: Robot) -> list[int]:
        """Bullet numbers the degrees of freedom of the moving joints in joint-index order."""
        joints = {}
        for index in range(pybullet.getNumJoints(self.body, physicsClientId=self._client)):
            info = pybullet.getJointInfo(self.body, index, physicsClientId=self._client)
            joints[info[1].decode()] = (index, info[2])
        moving = sorted(index for index, kind in joints.values() if kind != pybullet.JOINT_FIXED)
        self._damping, self._friction = np.zeros(robot.dof), np.zeros(robot.dof)
        dof_of_joint = {index: dof for dof, index in enumerate(moving)}
        if len(moving) != robot.dof:
            raise ModelError(f"PyBullet loaded {len(moving)} moving joints; expected {robot.dof}", source=robot.name)
        coordinate = []
        for joint in robot.joints:
            if joint.name not in joints or joints[joint.name][1] != _BULLET_JOINT_TYPES[joint.type]:
                raise ModelError(f"PyBullet's model has no {joint.type} joint of this name", source=robot.name,
                                 element=f"joint '{joint.name}'")
            coordinate.append(dof_of_joint[joints[joint.name][0]])
            info = pybullet.getJointInfo(self.body, joints[joint.name][0], physicsClientId=self._client)
            self._damping[coordinate[-1]], self._friction[coordinate[-1]] = info[6], info[7]
        return coordinate

    def _inverse_dynamics(self, q, qd, gravity) -> np.ndarray:
        """``τ(q, q̇, q̈ = 0)`` in a world with the given gravity."""
        pybullet.setGravity(*gravity, physicsClientId=self._client)
        zeros = [0.0] * self.dof
        return np.array(pybullet.calculateInverseDynamics(self.body, q.tolist(), qd.tolist(), zeros,
                                                          physicsClientId=self._client))

    def _mass_matrix(self, q):
        return np.array(pybullet.calculateMassMatrix(self.body, q.tolist(), physicsClientId=self._client))

    def _velocity_term(self, q, qd):
        return self._inverse_dynamics(q, qd, (0.0, 0.0, 0.0))

    def _gravity_term(self, q):
        return self._inverse_dynamics(q, np.zeros(self.dof), self._gravity)

    def _joint_friction(self, q, qd):
        """``jointDamping · q̇ + jointFriction · sgn q̇`` of what Bullet read from the URDF (module docstring)."""
        return self._damping * qd + self._friction * np.sign(qd)

    def close(self) -> None:
        """Disconnect the physics client (safe to call twice)."""
        client, self._client = self._client, None
        if client is not None and client >= 0 and pybullet is not None and pybullet.isConnected(client):
            pybullet.disconnect(client)

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - at interpreter shutdown the module may already be gone
            pass


def _tail(output: list[str]) -> str:
    """The last line PyBullet printed, as a clause for an error message."""
    lines = [line.strip() for text in output for line in text.splitlines() if line.strip()]
    return f" ({lines[-1]})" if lines else ""
