"""Drake's ``MultibodyPlant`` of a robot, as the Drake engine and the Drake peer both build it.

:func:`plant_from_urdf` reads the robot's exported URDF
(:func:`eombench.robots.export.to_urdf`, the model every engine and method sees) with
``pydrake.multibody.parsing.Parser(plant).AddModelsFromString(text, "urdf")`` into a continuous
``MultibodyPlant(time_step=0.0)``, welds the URDF's root link to the world
(``plant.WeldFrames(plant.world_frame(), root.body_frame())``; a root link named ``world`` is
Drake's world body already and is not welded), sets the gravity vector
(``plant.mutable_gravity_field().set_gravity_vector(gravity)``) and ``Finalize()``\\s it.  The
plant is ``MultibodyPlant<double>``; the peer converts it with ``ToSymbolic()``.

Coordinates.  For revolute and prismatic joints Drake's ``q`` is eombench's joint coordinate (the
rotation about, or translation along, the URDF axis in the joint frame) and ``v = q̇``.  Drake
orders its coordinates by its own tree; coordinate ``i`` of eombench is
``GetJointByName(robot.joints[i].name).position_start()`` (and ``velocity_start()``) of Drake
(:func:`coordinate_indices`).  A robot whose joints do not each give Drake one position and one
velocity is refused.

What Drake is given (:func:`urdf_for_drake`, for the engine and the peer): the URDF with the root link's
``<inertial>`` taken out.  The fixed base's mass properties enter none of ``M``, ``C q̇``, ``g``;
but Drake's parser warns about them when the root link is ``world`` (Drake's world body takes no
mass, and a massless ``<inertial>`` fails its re-expression as a central inertia), and a warning is
an error for the engine (it parses strictly, so that nothing it reads differently goes unsaid).

Armature and friction.  A joint's armature is in the URDF as Drake's rotor inertia (gear ratio 1, a
``<transmission>``: :func:`~eombench.robots.export.to_urdf`), which Drake's ``CalcMassMatrix`` puts on the
diagonal (its reflected inertia); ``<dynamics damping>`` is the joint's damping.  Drake's parser refuses
``<dynamics friction>`` ("MultibodyPlant does not currently support non-zero joint friction"), so the URDF it is
given has none (:func:`urdf_for_drake`): Drake has no dry friction.

Nothing here recurses once per body, and nothing is larger than the URDF text: the engine takes
chains of a thousand joints.  ``pydrake`` is imported where a plant is built, not with this module.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from eombench.robots.export import DRAKE_NAMESPACE, to_urdf
from eombench.robots.model import ModelError, Robot


def root_link(robot: Robot) -> str:
    """The URDF's root link: the one link no joint moves (the base), or a floating robot's trunk (the root of
    :func:`drake_urdf`'s tree, which Drake sets free)."""
    if robot.floating:
        return robot.links[robot.base.trunk].name
    moved = {j.child for j in robot.joints}
    roots = [link.name for k, link in enumerate(robot.links) if k not in moved]
    if len(roots) != 1:
        raise ModelError(f"expected one root link, found {roots}", source=robot.name)
    return roots[0]


def urdf_for_drake(urdf: str, root: str | None) -> str:
    """``urdf`` with the ``<inertial>`` of the link ``root`` removed and no joint's ``<dynamics friction>`` (see the
    module docstring)."""
    ET.register_namespace("drake", DRAKE_NAMESPACE)
    tree = ET.fromstring(urdf)
    for link in tree.iter("link"):
        if link.get("name") == root:
            for inertial in link.findall("inertial"):
                link.remove(inertial)
    for dynamics in tree.iter("dynamics"):
        dynamics.set("friction", "0")
    return ET.tostring(tree, encoding="unicode")


def drake_urdf(robot: Robot) -> str:
    """The URDF Drake is given (:func:`urdf_for_drake` of :func:`~eombench.robots.export.to_urdf`).  A floating
    robot's is rooted at its trunk, without the ``world`` link and ``floating`` joint (Drake's strict parser
    refuses a ``floating`` joint: "not supported by MultibodyPlant"); Drake's own free body is the trunk left
    unwelded, which :func:`plant_from_urdf` does for it."""
    urdf = to_urdf(robot, world=False) if robot.floating else to_urdf(robot)
    return urdf_for_drake(urdf, None if robot.floating else root_link(robot))


def plant_from_urdf(urdf: str, root: str, gravity, *, strict: bool = False, weld: bool = True,
                    rpy_joint: str | None = None):
    """A finalized continuous ``MultibodyPlant<double>`` of the URDF text ``urdf``, its link ``root``
    welded to the world (unless it is Drake's ``world``), with the gravity vector ``gravity``.

    ``strict``: Drake's parser raises on what it would only warn about (``Parser.SetStrictParsing``).
    ``weld=False``: the root is left free (a floating robot): ``Finalize`` gives it Drake's quaternion floating
    joint, ``q = (q_w, q_x, q_y, q_z, x, y, z)``, ``v = (ω_WB, v_WB)``, both in the world's axes; or, with
    ``rpy_joint`` (its name), the root is joined to the world by Drake's ``RpyFloatingJoint``:
    ``q = (roll, pitch, yaw, x, y, z)`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``, ``v`` as above.
    """
    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.multibody.parsing import Parser

    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    if strict:
        parser.SetStrictParsing()
    parser.AddModelsFromString(urdf, "urdf")
    body = plant.GetBodyByName(root)
    if weld and body.index() != plant.world_body().index():          # a root link "world" is Drake's world
        plant.WeldFrames(plant.world_frame(), body.body_frame())
    elif rpy_joint is not None:
        # Drake is optional (the peers extra): its absence makes its rows unavailable
        from pydrake.multibody.tree import RpyFloatingJoint

        plant.AddJoint(RpyFloatingJoint(rpy_joint, plant.world_frame(), body.body_frame()))
    plant.mutable_gravity_field().set_gravity_vector(np.array([float(c) for c in gravity]))
    plant.Finalize()
    return plant


def coordinate_indices(robot: Robot, plant) -> tuple[list[int], list[int]]:
    """Drake's position and velocity index of each of eombench's coordinates (robot joint order); of a floating
    robot, of the coordinates after its free joint's six (:func:`free_body_indices` gives where the free body is).

    Raises
    ------
    ModelError
        If the plant's coordinates are not one position and one velocity per joint of the robot.
    """
    n = robot.dof
    free = free_body_indices(robot, plant) if robot.floating else None
    if plant.num_positions() != n + (free is not None and free[2] == 7) or plant.num_velocities() != n:
        raise ModelError(f"Drake's plant has {plant.num_positions()} positions and {plant.num_velocities()} "
                         f"velocities for {n} coordinates (is the base {'free' if robot.floating else 'welded'}?)",
                         source=robot.name)
    q_index, v_index = [], []
    for joint in robot.joints[robot.base.coordinates if robot.floating else 0:]:
        if not plant.HasJointNamed(joint.name):
            raise ModelError("Drake's plant has no joint of this name", source=robot.name,
                             element=f"joint '{joint.name}'")
        drake_joint = plant.GetJointByName(joint.name)
        if drake_joint.num_positions() != 1 or drake_joint.num_velocities() != 1:
            raise ModelError(f"Drake made it a {drake_joint.type_name()} joint of {drake_joint.num_positions()} "
                             f"positions and {drake_joint.num_velocities()} velocities, not one of each",
                             source=robot.name, element=f"joint '{joint.name}'")
        q_index.append(drake_joint.position_start())
        v_index.append(drake_joint.velocity_start())
    if free is not None:
        q_index += range(free[0], free[0] + free[2])
        v_index += range(free[1], free[1] + 6)
    if sorted(q_index) != list(range(plant.num_positions())) or sorted(v_index) != list(range(n)):
        raise ModelError("Drake's joints do not cover its coordinates once each", source=robot.name)
    if free is not None:
        del q_index[-free[2]:], v_index[-6:]
    return q_index, v_index


def free_body_indices(robot: Robot, plant) -> tuple[int, int, int]:
    """Where Drake holds a floating robot's free trunk: the start of its positions in ``q``, of its six
    velocities in ``v``, and how many positions it has (7 for Drake's own quaternion floating body, 6 for an
    ``RpyFloatingJoint`` named as the robot's free joint)."""
    if plant.HasJointNamed(robot.base.name):
        joint = plant.GetJointByName(robot.base.name)
        return joint.position_start(), joint.velocity_start(), joint.num_positions()
    body = plant.GetBodyByName(root_link(robot))
    if not body.is_floating_base_body():
        raise ModelError("Drake did not make the trunk a free body", source=robot.name,
                         element=f"link '{body.name()}'")
    return body.floating_positions_start(), body.floating_velocities_start_in_v(), 7
