"""Write a :class:`~eombench.robots.model.Robot` for the reference engines.

Both writers emit exactly the model the methods see: no meshes, no collision
geometry, fixed joints already merged, inertias in the link frame, and every
number in full double precision (``repr`` of the float), so that Pinocchio,
MuJoCo and PyBullet start from the same bits.

Models of any depth.  The writers go through the joints in order and write the
XML with :func:`xml_text`, which walks the element tree with an explicit stack
(ElementTree's ``indent`` and ``tostring`` recurse once per level of nesting,
and MJCF nests one ``<body>`` per link), so a chain of thousands of bodies is
written like a short one.  MuJoCo's own XML parser reads at most
:data:`MUJOCO_XML_MAX_BODY_DEPTH` nested bodies; :func:`to_mjspec` builds the
same model as :func:`to_mjcf` through MuJoCo's model-editing API instead of
XML, for trees deeper than that (``load_mjcf`` cannot read those back).

Armature and joint friction (:class:`~eombench.robots.model.Joint`).  MJCF has all three as joint attributes:
``armature``, ``damping``, ``frictionloss``.  URDF has ``<dynamics damping friction>``, and no armature: it is
written as Drake's extension, a ``<transmission>`` of the joint whose ``<actuator>`` has
``<drake:rotor_inertia value="I_a"/>`` (gear ratio 1, so the reflected inertia is ``I_a``), which Drake's parser
reads and :func:`~eombench.robots.urdf.load_urdf` reads back (other URDF readers skip it: an engine that reads
the URDF and has an armature, Pinocchio, sets it from the model).

Constraints (:attr:`Robot.constraints`).  MJCF has them all: :func:`to_mjcf`
writes each as an ``<equality>`` on sites placed at the constraint points
(``load_mjcf(to_mjcf(robot))`` gives the robot back).  URDF has none but
``<mimic>``, and even that is read by few engines, so :func:`to_urdf` writes the
spanning tree only; an engine that reads the URDF gets the constraints
separately, from :attr:`Robot.constraints`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from eombench.robots.constraints import JointCoupling, LoopClosure, Weld
from eombench.robots.model import (
    PRISMATIC,
    REVOLUTE,
    Link,
    ModelError,
    Robot,
    quaternion_from_rotation,
    rpy_from_rotation,
)


def _f(x) -> str:
    return repr(float(x))


def _zero_or_f(x) -> str:
    """A joint's armature, damping or friction as written: ``0`` for none (as before there were any), else
    :func:`_f`."""
    return "0" if x == 0 else _f(x)


DRAKE_NAMESPACE = "http://drake.mit.edu"
"""The namespace of Drake's URDF extensions (``xmlns:drake``), where a joint's rotor inertia is written."""


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


_ATTRIBUTE_ESCAPES = (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;"), ("\r", "&#13;"),
                      ("\n", "&#10;"), ("\t", "&#09;"))


def _escape_attribute(value: str) -> str:
    for character, entity in _ATTRIBUTE_ESCAPES:
        value = value.replace(character, entity)
    return value


def xml_text(root: ET.Element, space: str = "  ") -> str:
    """The XML text of ``root``, indented by ``space`` per level, without recursion.

    The same text as ``ET.indent(root, space); ET.tostring(root, encoding="unicode")``, which
    both recurse once per level of nesting and so stop near Python's recursion limit (about a
    thousand levels), as an MJCF chain of a thousand bodies needs; here an explicit stack walks
    the tree.  For the exporters' trees: elements with attributes and child elements, no text
    (a text or tail that is not blank raises :class:`ValueError`); ``root`` is not modified.
    """
    parts: list[str] = []
    stack: list[str | tuple[ET.Element, int]] = [(root, 0)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            parts.append(item)
            continue
        element, level = item
        if (element.text or "").strip() or (element.tail or "").strip():
            raise ValueError(f"<{element.tag}> has text; xml_text writes elements and attributes only")
        start = "<" + element.tag + "".join(f' {key}="{_escape_attribute(value)}"' for key, value in element.items())
        if not len(element):
            parts.append(start + " />")
            continue
        parts.append(start + ">")
        stack.append("\n" + space * level + f"</{element.tag}>")
        indentation = "\n" + space * (level + 1)
        for child in reversed(element):       # popped first to last, each after its indentation
            stack.append((child, level + 1))
            stack.append(indentation)
    return "".join(parts)


MUJOCO_XML_MAX_BODY_DEPTH = 496
"""The deepest nesting of ``<body>`` elements (inside ``<mujoco><worldbody>``) that MuJoCo reads from XML.

MuJoCo parses XML with tinyxml2, which refuses a document nested 500 deep (``TINYXML2_MAX_ELEMENT_DEPTH``,
error ``XML_ELEMENT_DEPTH_EXCEEDED``); counting the document, ``<mujoco>`` and ``<worldbody>``, that leaves
496 nested bodies (measured with MuJoCo 4.1: 496 compile, 497 do not).  :func:`to_mjspec` builds
deeper trees without XML."""


def body_depth(robot: Robot) -> int:
    """How deep the moving bodies nest: the largest number of joints from the base to a link (1 for a
    robot whose joints all hang from the base, ``n`` for a serial chain of ``n`` joints)."""
    depth = [0] * len(robot.links)
    for joint in robot.joints:                # parents come first (Robot's topological order)
        depth[joint.child] = depth[joint.parent] + 1
    return max(depth)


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


def free_joint_links(robot: Robot) -> range:
    """The links an exporter leaves out of a floating robot: the massless links between its free joint's six
    joints (and, with ``world``, the world itself); the free joint is written as the format's own."""
    return range(1, robot.base.trunk) if robot.floating else range(0)


def to_urdf(robot: Robot, *, world: bool = True) -> str:
    """URDF text of ``robot`` without meshes (revolute joints stay ``revolute``,
    never ``continuous``, since Pinocchio gives continuous joints two coordinates).

    The kinematic tree only: the constraints (couplings, loop closures, welds) are
    not written, not even a coupling as ``<mimic>`` (see the module docstring).

    A floating robot's free joint is URDF's own: a ``floating`` joint from the massless link ``world`` to the
    trunk (Pinocchio reads it as its ``JointModelFreeFlyer``; ``load_urdf`` reads it back as the free joint).
    ``world=False`` writes the trunk as the root link instead, for the engines that set a root free
    themselves and read a ``floating`` joint as fixed (PyBullet) or refuse it (Drake's strict parser)."""
    _require_numeric(robot)
    root = ET.Element("robot", name=robot.name.replace(":", "_"))
    if robot.has_joint_dynamics("armature"):
        root.set("xmlns:drake", DRAKE_NAMESPACE)
    skipped = set(free_joint_links(robot)) | ({0} if robot.floating and not world else set())
    for k, link in enumerate(robot.links):
        if k in skipped:
            continue
        el = ET.SubElement(root, "link", name=link.name)
        if robot.floating and k == 0:
            continue                      # the world: no <inertial>
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(link.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_f(link.mass))
        J = link.inertia
        ET.SubElement(inertial, "inertia", ixx=_f(J[0][0]), ixy=_f(J[0][1]), ixz=_f(J[0][2]), iyy=_f(J[1][1]),
                      iyz=_f(J[1][2]), izz=_f(J[2][2]))
    if robot.floating and world:
        el = ET.SubElement(root, "joint", name=robot.base.name, type="floating")
        ET.SubElement(el, "parent", link=robot.links[0].name)
        ET.SubElement(el, "child", link=robot.links[robot.base.trunk].name)
    for joint in robot.joints[robot.base.coordinates if robot.floating else 0:]:
        el = ET.SubElement(root, "joint", name=joint.name, type=joint.type)
        ET.SubElement(el, "parent", link=robot.links[joint.parent].name)
        ET.SubElement(el, "child", link=robot.links[joint.child].name)
        ET.SubElement(el, "origin", xyz=_vec(joint.origin_xyz), rpy=_vec(rpy_from_rotation(joint.origin_rotation)))
        ET.SubElement(el, "axis", xyz=_vec(joint.axis))
        lower, upper = _limits(joint)
        ET.SubElement(el, "limit", lower=_f(lower), upper=_f(upper), effort="1000", velocity="100")
        ET.SubElement(el, "dynamics", damping=_zero_or_f(joint.damping), friction=_zero_or_f(joint.friction))
    for joint in robot.joints:
        if joint.armature != 0:           # Drake's reflected inertia: rotor inertia I_a, gear ratio 1
            transmission = ET.SubElement(root, "transmission", name=f"{joint.name}_transmission",
                                         type="SimpleTransmission")
            ET.SubElement(transmission, "joint", name=joint.name)
            actuator = ET.SubElement(transmission, "actuator", name=f"{joint.name}_motor")
            ET.SubElement(actuator, "drake:rotor_inertia", value=_f(joint.armature))
    return xml_text(root)


@dataclass
class MujocoBody:
    """One MuJoCo body of the exported model: the links ``links`` (massless links between the joints of one
    body, then the one with the mass), moved by ``joints`` — each ``(joint, axis, anchor)`` in the body's
    frame, applied in order as MuJoCo applies several joints of one body (``mj_kinematics``) — placed by
    ``pos``/``rotation`` in the parent body's frame.  ``offset`` ``X`` places the body frame in the last link's
    frame (``B = F X``; the identity but after a second joint), so that the last link's centre of mass, inertia
    and points are written as ``Xᐨ¹`` of them."""

    parent: int | None            # the parent body's index in the plan, None for the world
    pos: tuple
    rotation: tuple
    joints: list
    links: list
    free: bool = False
    offset: tuple | None = None   # (R, t) of X, None for the identity


def _is_between_joints(robot: Robot, link: int, children: dict, anchored: set) -> bool:
    """A massless link with one joint below it and no constraint point on it: it and its child are one body."""
    body = robot.links[link]
    return (link > 0 and link not in free_joint_links(robot) and body.mass == 0 and len(children.get(link, ())) == 1
            and all(x == 0 for row in body.inertia for x in row) and link not in anchored)


def mujoco_bodies(robot: Robot) -> tuple[list[MujocoBody], dict[int, int]]:
    """The MuJoCo bodies of the exported model (parents first) and the body of each link.

    One body per moving link, but for a chain of massless links between joints (an MJCF body's several joints,
    as :func:`~eombench.robots.mjcf.load_mjcf` reads them), which is one body with its joints in order: joint
    ``i``'s origin ``O_i`` in the body frame is ``G_i = X_{i−1}⁻¹ O_i``, its anchor the translation of ``G_i``
    and its axis ``R(G_i) u_i``, and then ``X_i = G_i⁻¹`` (``X_1 = I``).  A floating robot's trunk carries
    MuJoCo's free joint.
    """
    children: dict[int, list] = {}
    for joint in robot.joints:
        children.setdefault(joint.parent, []).append(joint)
    anchored = {getattr(c, name) for c in robot.constraints for name in ("body1", "body2") if hasattr(c, name)}
    plan: list[MujocoBody] = []
    body_of: dict[int, int] = {}
    open_bodies: set[int] = set()            # links whose body takes the next joint
    for joint in robot.joints:
        if joint.child in free_joint_links(robot):
            continue
        free = robot.floating and joint.child == robot.base.trunk
        parent = 0 if free else joint.parent
        if parent in open_bodies:
            body = plan[body_of[parent]]
            R_x, t_x = (np.eye(3), np.zeros(3)) if body.offset is None else map(np.asarray, body.offset)
            R_o, t_o = np.asarray(joint.origin_rotation, dtype=float), np.asarray(joint.origin_xyz, dtype=float)
            R_g, t_g = R_x.T @ R_o, R_x.T @ (t_o - t_x)                          # G = X⁻¹ O
            body.joints.append((joint, tuple(R_g @ np.asarray(joint.axis, dtype=float)), tuple(t_g)))
            body.offset = (R_g.T, -R_g.T @ t_g)                                   # X = G⁻¹
            body.links.append(joint.child)
            open_bodies.discard(parent)
            index = body_of[parent]
        else:
            pos, rotation = joint.origin_xyz, joint.origin_rotation
            above = plan[body_of[parent]] if parent in body_of else None
            if above is not None and above.offset is not None:                 # X_P⁻¹ O in the parent's frame
                R_x, t_x = map(np.asarray, above.offset)
                rotation = tuple(map(tuple, R_x.T @ np.asarray(rotation, dtype=float)))
                pos = tuple(R_x.T @ (np.asarray(pos, dtype=float) - t_x))
            plan.append(MujocoBody(body_of.get(parent), pos, rotation,
                                   [] if free else [(joint, joint.axis, (0, 0, 0))], [joint.child], free=free))
            index = len(plan) - 1
        body_of[joint.child] = index
        if _is_between_joints(robot, joint.child, children, anchored):
            open_bodies.add(joint.child)
    return plan, body_of


def _in_body(body: MujocoBody, link: Link):
    """The last link's centre of mass and inertia in the body's frame (``X⁻¹`` of them)."""
    if body.offset is None:
        return link.com, link.inertia
    R_x, t_x = map(np.asarray, body.offset)
    com = R_x.T @ (np.asarray(link.com, dtype=float) - t_x)
    J = R_x.T @ np.asarray(link.inertia, dtype=float) @ R_x
    return tuple(com), tuple(map(tuple, 0.5 * J + 0.5 * J.T))


def _point_in_body(body: MujocoBody | None, point, rotation=None):
    """A point (and frame rotation) of the body's last link, in the body's frame."""
    if body is None or body.offset is None:
        return point, rotation
    R_x, t_x = map(np.asarray, body.offset)
    moved = tuple(R_x.T @ (np.asarray(point, dtype=float) - t_x))
    return moved, None if rotation is None else tuple(map(tuple, R_x.T @ np.asarray(rotation, dtype=float)))


def massless_bodies(robot: Robot) -> list[str]:
    """The links the exported MJCF makes massless moving bodies of (MuJoCo refuses them): a massless link that is
    not between two joints of one body (it carries a constraint point, or several joints hang from it)."""
    plan, _ = mujoco_bodies(robot)
    return [robot.links[body.links[-1]].name for body in plan if robot.links[body.links[-1]].mass == 0]


MJCF_MAX_COEFFICIENTS = 5
"""MuJoCo's ``<joint polycoef>`` holds five coefficients: couplings up to degree 4."""


def to_mjcf(robot: Robot, *, solref=None, solimp=None) -> str:
    """MJCF text of ``robot``: one nested ``<body>`` per moving link, explicit
    ``<inertial>`` (``fullinertia``), no geoms or limits; each joint's ``armature``, ``damping`` and
    ``frictionloss`` as the model has them (zero for none).

    Constraints become ``<equality>`` elements (each whole: a ``<connect>`` has its
    three rows, whichever :func:`~eombench.robots.assembly.prepare` kept):

    * :class:`~eombench.robots.constraints.LoopClosure` — ``<connect site1 site2>``
      on two sites at the points;
    * :class:`~eombench.robots.constraints.Weld` — ``<weld site1 site2>`` on two
      sites carrying the weld frames (``quat``);
    * :class:`~eombench.robots.constraints.JointCoupling` — ``<joint joint1 joint2
      polycoef>``; the joints have ``ref = 0`` (``qpos0 = 0``), so MuJoCo's relative
      polynomial is the coupling's own; at most five coefficients.

    A point on the base (link 0) is a site in ``<worldbody>``.  ``solref`` (2 numbers)
    and ``solimp`` (3 to 5 numbers), when given, are written on every equality, so
    that an engine can make the constraints as stiff as it needs; otherwise
    MuJoCo's defaults apply.
    """
    _require_numeric(robot)
    _check_solver(robot, solref, solimp)
    mj = ET.Element("mujoco", model=robot.name.replace(":", "_"))
    ET.SubElement(mj, "compiler", angle="radian", inertiafromgeom="false", autolimits="false")
    ET.SubElement(mj, "option", gravity=_vec(robot.gravity), integrator="RK4")
    world = ET.SubElement(mj, "worldbody")
    plan, body_of = mujoco_bodies(robot)
    elements = []
    for body in plan:
        link = robot.links[body.links[-1]]
        element = ET.SubElement(world if body.parent is None else elements[body.parent], "body", name=link.name,
                                pos=_vec(body.pos), quat=_vec(quaternion_from_rotation(body.rotation)))
        com, J = _in_body(body, link)
        ET.SubElement(element, "inertial", pos=_vec(com), mass=_f(link.mass),
                      fullinertia=_vec((J[0][0], J[1][1], J[2][2], J[0][1], J[0][2], J[1][2])))
        if body.free:                     # MuJoCo's free joint: position and quaternion of the trunk's frame
            ET.SubElement(element, "freejoint", name=robot.base.name)
        for joint, axis, anchor in body.joints:
            assert joint.type in (REVOLUTE, PRISMATIC)
            ET.SubElement(element, "joint", name=joint.name, type="hinge" if joint.type == REVOLUTE else "slide",
                          axis=_vec(axis), pos=_vec(anchor) if any(anchor) else "0 0 0",
                          damping=_zero_or_f(joint.damping), armature=_zero_or_f(joint.armature),
                          frictionloss=_zero_or_f(joint.friction), limited="false")
        elements.append(element)
    bodies = {0: world, **{link: elements[index] for link, index in body_of.items()}}
    if robot.constraints:
        _write_equalities(robot, mj, bodies, solref, solimp,
                          {link: plan[index] for link, index in body_of.items()})
    return xml_text(mj)


def to_mjspec(robot: Robot, *, solref=None, solimp=None):
    """The model of :func:`to_mjcf` as a ``mujoco.MjSpec``, built by MuJoCo's model-editing API.

    Element for element what :func:`to_mjcf` writes (compiler and option settings, one body per
    moving link with its explicit inertial and its joint, the sites and equalities of the
    constraints, ``solref``/``solimp`` on every equality), with the same floats, so that
    ``to_mjspec(robot).compile()`` and ``MjModel.from_xml_string(to_mjcf(robot))`` are the same
    compiled model.  No XML is parsed, so the tree may nest deeper than
    :data:`MUJOCO_XML_MAX_BODY_DEPTH`.  Needs the ``mujoco`` package, with its ``MjSpec`` API.
    """
    import mujoco  # 0.1 s, only for MJCF

    _require_numeric(robot)
    _check_solver(robot, solref, solimp)
    spec = mujoco.MjSpec()
    spec.modelname = robot.name.replace(":", "_")
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = False
    spec.option.gravity = [float(x) for x in robot.gravity]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    kinds = {REVOLUTE: mujoco.mjtJoint.mjJNT_HINGE, PRISMATIC: mujoco.mjtJoint.mjJNT_SLIDE}
    plan, body_of = mujoco_bodies(robot)
    elements = []
    for body in plan:
        link = robot.links[body.links[-1]]
        com, inertia = _in_body(body, link)
        J = [[float(x) for x in row] for row in inertia]
        element = (spec.worldbody if body.parent is None else elements[body.parent]).add_body(
            name=link.name, pos=[float(x) for x in body.pos],
            quat=list(quaternion_from_rotation(body.rotation)), explicitinertial=True,
            mass=float(link.mass), ipos=[float(x) for x in com],
            fullinertia=[J[0][0], J[1][1], J[2][2], J[0][1], J[0][2], J[1][2]])
        if body.free:
            element.add_freejoint(name=robot.base.name)
        for joint, axis, anchor in body.joints:
            element.add_joint(name=joint.name, type=kinds[joint.type], axis=[float(x) for x in axis],
                              pos=[float(x) for x in anchor], damping=float(joint.damping),
                              armature=float(joint.armature), frictionloss=float(joint.friction),
                              limited=mujoco.mjtLimited.mjLIMITED_FALSE)
        elements.append(element)
    bodies = {0: spec.worldbody, **{link: elements[index] for link, index in body_of.items()}}

    solver = {}
    if solref is not None:
        solver["solref"] = [float(x) for x in solref]
    if solimp is not None:    # MuJoCo's five numbers: the defaults for those not given, as its XML reader does
        default = list(mujoco.MjSpec().add_equality().solimp)
        solver["solimp"] = [float(x) for x in solimp] + default[len(tuple(solimp)):]

    def site(name: str, link: int, point, rotation=None) -> str:
        point, rotation = _point_in_body(plan[body_of[link]] if link in body_of else None, point, rotation)
        attributes = {"name": name, "pos": [float(x) for x in point]}
        if rotation is not None:
            attributes["quat"] = list(quaternion_from_rotation(rotation))
        bodies[link].add_site(**attributes)
        return name

    for c in robot.constraints:
        if isinstance(c, JointCoupling):
            equality = spec.add_equality(name=c.name, type=mujoco.mjtEq.mjEQ_JOINT,
                                         name1=robot.joints[c.joint].name, name2=robot.joints[c.leader].name,
                                         **solver)
            coefficients = _coupling_coefficients(robot, c)
            equality.data = coefficients + list(equality.data)[len(coefficients):]   # polycoef, then the defaults
        elif isinstance(c, (Weld, LoopClosure)):
            weld = isinstance(c, Weld)
            s1 = site(f"{c.name}_site1", c.body1, c.point1, c.rotation1 if weld else None)
            s2 = site(f"{c.name}_site2", c.body2, c.point2, c.rotation2 if weld else None)
            spec.add_equality(name=c.name, type=mujoco.mjtEq.mjEQ_WELD if weld else mujoco.mjtEq.mjEQ_CONNECT,
                              objtype=mujoco.mjtObj.mjOBJ_SITE, name1=s1, name2=s2, **solver)
        else:
            raise ModelError(f"constraint kind '{getattr(c, 'kind', type(c).__name__)}' has no MJCF form",
                             source=robot.name, element=f"constraint '{c.name}'")
    return spec


def _check_solver(robot: Robot, solref, solimp) -> None:
    for label, values, low, high in (("solref", solref, 2, 2), ("solimp", solimp, 3, 5)):
        if values is not None and not low <= len(tuple(values)) <= high:
            needs = f"{low}" if low == high else f"{low} to {high}"
            raise ModelError(f"{label} needs {needs} numbers, got {len(tuple(values))}", source=robot.name,
                             element=f"{label}=")


def _coupling_coefficients(robot: Robot, c) -> list[float]:
    """MuJoCo's five ``polycoef`` of a joint coupling; a coupling of higher degree has no MJCF form."""
    if len(c.coefficients) > MJCF_MAX_COEFFICIENTS:
        raise ModelError(f"a coupling of degree {len(c.coefficients) - 1} has no MJCF form: MuJoCo's "
                         f"polycoef takes at most {MJCF_MAX_COEFFICIENTS} coefficients (degree 4)",
                         source=robot.name, element=f"constraint '{c.name}'")
    return [float(x) for x in c.coefficients] + [0.0] * (MJCF_MAX_COEFFICIENTS - len(c.coefficients))


def _write_equalities(robot: Robot, mj: ET.Element, bodies: dict, solref, solimp, planned: dict) -> None:

    equality = ET.SubElement(mj, "equality")
    solver = {}
    if solref is not None:
        solver["solref"] = _vec(solref)
    if solimp is not None:
        solver["solimp"] = _vec(solimp)

    def site(name: str, link: int, point, rotation=None) -> str:
        point, rotation = _point_in_body(planned.get(link), point, rotation)
        attributes = {"name": name, "pos": _vec(point)}
        if rotation is not None:
            attributes["quat"] = _vec(quaternion_from_rotation(rotation))
        # sites go first in their body, before its child bodies (MJCF allows any order; this reads better)
        body = bodies[link]
        element = ET.Element("site", attributes)
        position = next((k for k, child in enumerate(body) if child.tag == "body"), len(body))
        body.insert(position, element)
        return name

    for c in robot.constraints:
        el = f"constraint '{c.name}'"
        if isinstance(c, JointCoupling):
            coefficients = _coupling_coefficients(robot, c)
            ET.SubElement(equality, "joint", name=c.name, joint1=robot.joints[c.joint].name,
                          joint2=robot.joints[c.leader].name, polycoef=_vec(coefficients), **solver)
        elif isinstance(c, Weld):
            s1 = site(f"{c.name}_site1", c.body1, c.point1, c.rotation1)
            s2 = site(f"{c.name}_site2", c.body2, c.point2, c.rotation2)
            ET.SubElement(equality, "weld", name=c.name, site1=s1, site2=s2, **solver)
        elif isinstance(c, LoopClosure):
            s1 = site(f"{c.name}_site1", c.body1, c.point1)
            s2 = site(f"{c.name}_site2", c.body2, c.point2)
            ET.SubElement(equality, "connect", name=c.name, site1=s1, site2=s2, **solver)
        else:
            raise ModelError(f"constraint kind '{getattr(c, 'kind', type(c).__name__)}' has no MJCF form",
                             source=robot.name, element=el)
