"""Write a :class:`~eombench.robots.model.Robot` for the reference engines.

Both writers emit exactly the model the methods see: no meshes, no collision
geometry, fixed joints already merged, inertias in the link frame, and every
number in full double precision (``repr`` of the float), so that Pinocchio,
MuJoCo and PyBullet start from the same bits.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from .model import (PRISMATIC, REVOLUTE, ModelError, Robot, quaternion_from_rotation, rpy_from_rotation)


def _f(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _require_numeric(robot: Robot) -> None:
    if robot.is_parametric:
        names = ", ".join(sorted(str(s) for s in robot.symbols))
        raise ModelError(f"parametric robot ({names}) has no numeric model; call robot.numeric() first",
                         source=robot.name)


def _limits(joint) -> tuple[float, float]:
    """Limits to write: engines ignore them for dynamics, but URDF needs them and
    Pinocchio warns when lower == upper, so an unlimited joint gets a wide range."""
    if joint.lower is not None and joint.upper is not None and joint.upper > joint.lower:
        return float(joint.lower), float(joint.upper)
    return (-math.pi, math.pi) if joint.type == REVOLUTE else (-10.0, 10.0)


def to_urdf(robot: Robot) -> str:
    """URDF text of ``robot`` without meshes (revolute joints stay ``revolute``,
    never ``continuous``, since Pinocchio gives continuous joints two coordinates)."""
    _require_numeric(robot)
    root = ET.Element("robot", name=robot.name.replace(":", "_"))
    for link in robot.links:
        el = ET.SubElement(root, "link", name=link.name)
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(link.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(link.mass))
        J = link.inertia
        ET.SubElement(inertial, "inertia", ixx=_f(J[0][0]), ixy=_f(J[0][1]), ixz=_f(J[0][2]), iyy=_f(J[1][1]),
                      iyz=_f(J[1][2]), izz=_f(J[2][2]))
    for joint in robot.joints:
        el = ET.SubElement(root, "joint", name=joint.name, type=joint.type)
        ET.SubElement(el, "parent", link=robot.links[joint.parent].name)
        ET.SubElement(el, "child", link=robot.links[joint.child].name)
        ET.SubElement(el, "origin", xyz=_vec(joint.origin_xyz), rpy=_vec(rpy_from_rotation(joint.origin_rotation)))
        ET.SubElement(el, "axis", xyz=_vec(joint.axis))
        lower, upper = _limits(joint)
        ET.SubElement(el, "limit", lower=_f(lower), upper=_f(upper), effort="1000", velocity="100")
        ET.SubElement(el, "dynamics", damping="0", friction="0")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=False)


def to_mjcf(robot: Robot) -> str:
    """MJCF text of ``robot``: one nested ``<body>`` per moving link, explicit
    ``<inertial>`` (``fullinertia``), no geoms, no armature, damping or limits."""
    _require_numeric(robot)
    mj = ET.Element("mujoco", model=robot.name.replace(":", "_"))
    ET.SubElement(mj, "compiler", angle="radian", inertiafromgeom="false", autolimits="false")
    ET.SubElement(mj, "option", gravity=_vec(robot.gravity), integrator="RK4")
    world = ET.SubElement(mj, "worldbody")
    bodies = {0: world}
    for joint in robot.joints:
        link = robot.links[joint.child]
        w, x, y, z = quaternion_from_rotation(joint.origin_rotation)
        body = ET.SubElement(bodies[joint.parent], "body", name=link.name, pos=_vec(joint.origin_xyz),
                             quat=_vec((w, x, y, z)))
        J = link.inertia
        ET.SubElement(body, "inertial", pos=_vec(link.com), mass=_f(link.mass),
                      fullinertia=_vec((J[0][0], J[1][1], J[2][2], J[0][1], J[0][2], J[1][2])))
        kind = "hinge" if joint.type == REVOLUTE else "slide"
        assert joint.type in (REVOLUTE, PRISMATIC)
        ET.SubElement(body, "joint", name=joint.name, type=kind, axis=_vec(joint.axis), pos="0 0 0",
                      damping="0", armature="0", frictionloss="0", limited="false")
        bodies[joint.child] = body
    ET.indent(mj)
    return ET.tostring(mj, encoding="unicode")
