"""Read a URDF robot description into a :class:`~eombench.robots.model.Robot`.

Only what the equations of motion need is read: the kinematic tree (``<link>``,
``<joint>`` with ``<origin>``, ``<axis>``, ``<limit>``, ``<dynamics>``), the mass properties
(``<inertial>``) and the joints' rotor inertias where Drake's extension gives them.  Visual and collision
geometry, other transmissions, Gazebo and other extension elements are ignored, so meshes are never opened.

Semantics follow the URDF specification (http://wiki.ros.org/urdf/XML):

* a joint frame is placed in its parent link frame by ``<origin xyz rpy>``
  (fixed-axis roll-pitch-yaw, :func:`~eombench.robots.model.rotation_rpy`),
  then moves about / along ``<axis xyz>`` (default ``1 0 0``, normalized);
* ``continuous`` is a revolute joint without limits; ``revolute`` and
  ``prismatic`` read ``<limit lower upper>`` where present; an empty range
  (``lower >= upper``: the specification's default ``0 0``, PyBullet's way of
  writing "unlimited") means no limit;
* ``<inertial><origin xyz rpy>`` gives the centre of mass ``C_i`` and the frame
  in which ``<inertia>`` is written; the inertia is turned into the link frame
  as ``R J Rᵀ``;
* ``<dynamics damping friction>`` of a moving joint are its viscous friction ``f_v`` and dry friction
  ``f_c`` (:attr:`~eombench.robots.model.Joint.damping`, :attr:`~eombench.robots.model.Joint.friction`;
  default 0, not negative); URDF has no armature, so the reflected inertia of a joint's rotor is read where
  Drake's extension gives it: a ``<transmission>`` naming the joint, whose ``<actuator>`` holds
  ``<drake:rotor_inertia value>`` (``I_m``) and ``<drake:gear_ratio value>`` (``G``, default 1), makes
  ``armature = G² I_m`` (:attr:`~eombench.robots.model.Joint.armature`); ROS's ``<mechanicalReduction>``
  alone, without a rotor inertia, adds nothing;
* ``<mimic joint multiplier offset>`` on a revolute or prismatic joint couples
  it to the joint it names, ``q = multiplier · q_joint + offset`` (defaults 1
  and 0): a :class:`~eombench.robots.constraints.JointCoupling`, with the robot
  then prepared by :func:`~eombench.robots.assembly.prepare`.  The mimicking
  joint keeps its coordinate; the coupling is a constraint of form (10.40).

Fixed joints (and the joints named in ``fixed``) are folded into their parent
link by :func:`~eombench.robots.model.merge_fixed_joints`, so the robot has one
coordinate ``q^alpha`` per moving joint, numbered by a depth-first walk from the
root, as the handout's chain ``V_1 ... V_n`` (chapter 10).

Everything that cannot be such a model is refused with a
:class:`~eombench.robots.model.ModelError` whose one-line message names the file,
the element and the problem.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from xml.parsers import expat

import numpy as np

from eombench.robots.assembly import prepare
from eombench.robots.constraints import JointCoupling
from eombench.robots.floating import DEFAULT_NAME, make_floating
from eombench.robots.model import (
    FIXED,
    PRISMATIC,
    REVOLUTE,
    STANDARD_GRAVITY,
    Joint,
    Link,
    ModelError,
    Robot,
    check_inertial,
    check_joint_dynamics,
    merge_fixed_joints,
    normalized_axis,
    rotation_rpy,
    validate,
)

__all__ = ["load_urdf"]

#: URDF joint types eombench reads, and what each becomes.
_MOVING_TYPES = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC}
#: URDF joint types that exist but have more than one coordinate.
_MULTI_DOF_TYPES = ("floating", "planar")
_FLOATING = "floating"
"""A ``floating`` joint from the root link (``world``, massless) to the trunk is the robot's free joint
(:func:`~eombench.robots.floating.make_floating`); anywhere else it is refused."""
_URDF_JOINT_TYPES = (*_MOVING_TYPES, FIXED, *_MULTI_DOF_TYPES)

_XACRO_NAMESPACES = ("{http://www.ros.org/wiki/xacro}", "{http://ros.org/wiki/xacro}")
_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_STRING_SOURCE = "<string>"
_NAMED_FIXED_LINKS = 5
"""A message about a merged body names this many of its fixed links, then says how many more."""
_XML_ERROR_HINTS = {
    expat.errors.codes[expat.errors.XML_ERROR_MISPLACED_XML_PI]:
        "; the <?xml ...?> declaration must be the very first text of the file (remove what is before it)",
}


def load_urdf(source: str | os.PathLike, *, name: str | None = None, fixed: Iterable[str] = (),
              gravity=STANDARD_GRAVITY, floating: bool = False) -> Robot:
    """Load a robot from URDF: on a fixed base, or floating where the file says so (a ``floating`` joint from a
    massless root link ``world``) or ``floating`` asks (the root link set free).

    Parameters
    ----------
    source
        Path of a ``.urdf`` file, or the URDF XML text itself (a string whose
        first non-blank character is ``<``).
    name
        Name of the robot; defaults to the ``name`` attribute of ``<robot>``.
    fixed
        Names of joints to lock at their zero position, i.e. to treat as
        ``fixed`` joints (for example the fingers of the Franka Panda).  A
        single string is taken as one name.
    gravity
        Gravitational acceleration in the base frame.
    floating
        Set the root link free (:func:`~eombench.robots.floating.make_floating`, free joint ``root_joint``), as
        most floating robots' files leave it (a root link not attached to ``world``).  A file with its own
        ``floating`` joint floats without it.

    Returns
    -------
    Robot
        A validated robot with fixed joints merged into their parent links and
        one coordinate per remaining revolute or prismatic joint, numbered by a
        depth-first walk from the root link; :attr:`Robot.source` is the file
        path (or ``"<string>"``).  Mimic joints are coupled to their leaders by
        :attr:`Robot.constraints` (a mimic joint locked with ``fixed=`` is just fixed).

    Raises
    ------
    ModelError
        For anything that is not a fixed-base tree of rigid bodies with valid
        mass properties: malformed XML, missing or non-numeric values, unknown,
        multi-DoF joints, a mimic of a missing or fixed joint (or of itself),
        mimic cycles, links missing or used twice, kinematic loops,
        several root links, moving links without mass, non-physical inertias.

    Examples
    --------
    >>> robot = load_urdf('''
    ... <robot name="pendulum">
    ...   <link name="base"/>
    ...   <link name="arm">
    ...     <inertial><origin xyz="0 0 -0.5"/><mass value="2"/>
    ...       <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/></inertial>
    ...   </link>
    ...   <joint name="swing" type="continuous">
    ...     <parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    ...   </joint>
    ... </robot>''')
    >>> robot.dof, robot.joint_types, robot.links[1].com
    (1, ('revolute',), (0.0, 0.0, -0.5))
    """
    text, where = _read(source)
    reader = _URDFReader(where)
    root = reader.parse_xml(text)
    robot_name = name if name is not None else reader.robot_name(root)
    fixed_names = {fixed} if isinstance(fixed, str) else set(fixed)

    links, inertial_given = reader.links(root)
    specs = reader.joints(root, {link.name for link in links}, fixed_names)
    rotors = reader.rotor_inertias(root)
    missing = sorted(set(rotors) - {spec.joint.name for spec in specs})
    if missing:
        raise reader.error(f"joint '{missing[0]}'", "has a rotor inertia in a <transmission> but no <joint> of this "
                                                    "name; name a joint of the robot")
    specs = [replace(spec, joint=replace(spec.joint, armature=rotors[spec.joint.name] or 0))
             if rotors.get(spec.joint.name) and spec.joint.type in _MOVING_TYPES.values() else spec for spec in specs]
    unknown = sorted(fixed_names - {spec.joint.name for spec in specs})
    if unknown:
        raise reader.error("fixed=", f"no joint named {', '.join(map(repr, unknown))} to treat as fixed; the "
                                     f"joints are {', '.join(repr(spec.joint.name) for spec in specs) or 'none'}")
    root_link = reader.root_link([link.name for link in links], specs)
    free = reader.free_joint(root_link, links, specs)
    if free is not None:        # the world and its floating joint go; the trunk is the root of the rest
        links = [link for link in links if link.name != root_link]
        specs = [spec for spec in specs if spec is not free]
        world, root_link = root_link, free.child

    # links[0] must be the root; the rest keep file order, and so do the joints,
    # so that merge_fixed_joints' depth-first walk visits children in file order.
    ordered = sorted(links, key=lambda link: link.name != root_link)
    index = {link.name: i for i, link in enumerate(ordered)}
    joints = [replace(spec.joint, parent=index[spec.parent], child=index[spec.child]) for spec in specs]
    merged_links, merged_joints = merge_fixed_joints(ordered, joints)

    members = _merged_members(root_link, specs)
    carriers = {joint.parent for joint in merged_joints}
    for k, link in enumerate(merged_links):
        reader.check_body(link, members[link.name], inertial_given, moving=k > 0, carrier=k in carriers)
    for joint in merged_joints:
        if not _finite(*joint.origin_xyz):
            raise reader.error(f"joint '{joint.name}'", "placement overflows double precision after merging "
                                                        "fixed joints; check the <origin> values")

    robot = Robot(robot_name, merged_links, merged_joints, gravity=tuple(gravity), source=where)
    couplings = reader.couplings(specs, merged_joints)
    if free is not None or floating:
        free_name = free.joint.name if free is not None else DEFAULT_NAME
        robot = make_floating(replace(robot, constraints=couplings), free_name,
                              world=world if free is not None else "world")
        couplings = robot.constraints
    if not couplings:
        return validate(robot)

    return prepare(validate(replace(robot, constraints=couplings)))


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------


def _read(source: str | os.PathLike) -> tuple[str | bytes, str]:
    """The XML (bytes from a file, so that its declared encoding is honoured) and
    the name to use for it in messages."""
    if isinstance(source, str) and source.lstrip("\ufeff \t\r\n").startswith("<"):
        return source, _STRING_SOURCE
    if isinstance(source, str) and not source.strip():
        raise ModelError("is empty; pass the path of a URDF file or its XML text", source=_STRING_SOURCE)
    path = os.fspath(source)
    try:
        return Path(path).read_bytes(), str(path)
    except OSError as exc:
        raise ModelError(f"cannot read the URDF file: {exc.strerror or exc}", source=str(path)) from None


def _local(tag) -> str:
    """An element's name without its namespace (``{http://drake.mit.edu}rotor_inertia``, ``drake:rotor_inertia``:
    ``rotor_inertia``)."""
    return tag.rsplit("}", 1)[-1].rsplit(":", 1)[-1] if isinstance(tag, str) else ""


def _finite(*values: float) -> bool:
    return all(math.isfinite(x) for x in values)


@dataclass(frozen=True)
class _JointSpec:
    """A joint as read, with its links still named (indices come once the root is known)."""

    joint: Joint
    parent: str
    child: str
    mimic: tuple[str, float, float] | None = None
    """``(leader, multiplier, offset)`` of a moving joint's ``<mimic>``."""


class _URDFReader:
    """Turns URDF elements into model objects; every refusal names ``source``."""

    def __init__(self, source: str):
        self.source = source

    def error(self, element: str | None, what: str) -> ModelError:
        return ModelError(what, source=self.source, element=element)

    # -- document ----------------------------------------------------------
    def parse_xml(self, text: str | bytes) -> ET.Element:
        try:
            root = ET.fromstring(text)
        except ET.ParseError as exc:
            line, column = exc.position
            hint = _XML_ERROR_HINTS.get(exc.code, "")
            raise self.error(f"line {line}", f"malformed XML: {expat.ErrorString(exc.code)} at column "
                                             f"{column + 1}{hint}") from None
        except (LookupError, ValueError) as exc:  # unknown or unsupported declared encoding
            raise self.error("line 1", f"cannot decode the XML: {exc}") from None
        if root.tag != "robot":
            raise self.error("root element", f"the root element is <{root.tag}>, not <robot>; "
                                              "is this a URDF file?")
        if any(isinstance(el.tag, str) and el.tag.startswith(_XACRO_NAMESPACES) for el in root.iter()):
            raise self.error("<robot>", "contains xacro macros; expand them first "
                                        "(xacro model.urdf.xacro > model.urdf)")
        return root

    def robot_name(self, root: ET.Element) -> str:
        robot_name = root.get("name")
        if robot_name is None or not robot_name.strip():
            raise self.error("<robot>", "has no name attribute; add name=\"...\" or pass name= to load_urdf")
        return robot_name

    def _name(self, node: ET.Element, position: int) -> str:
        name = node.get("name")
        if name is None or not name.strip():
            raise self.error(f"{node.tag} #{position + 1}", f"<{node.tag}> has no name attribute")
        return name

    def _single(self, node: ET.Element, tag: str, element: str, *, required: bool = False) -> ET.Element | None:
        found = node.findall(tag)
        if len(found) > 1:
            raise self.error(element, f"has {len(found)} <{tag}> elements; URDF allows one")
        if not found and required:
            raise self.error(element, f"<{node.tag}> has no <{tag}> element")
        return found[0] if found else None

    # -- numbers -----------------------------------------------------------
    def numbers(self, node: ET.Element, attribute: str, count: int, element: str,
                default: tuple[float, ...] | None = None) -> tuple[float, ...]:
        """The ``count`` finite numbers written in ``attribute`` of ``node``."""
        text = node.get(attribute)
        if text is None:
            if default is None:
                raise self.error(element, f"<{node.tag}> has no {attribute} attribute")
            return default
        shown = text if text.isprintable() else text.encode("unicode_escape").decode("ascii")   # one line
        quoted = f'<{node.tag} {attribute}="{shown}">'
        tokens = text.split()
        if len(tokens) != count:
            raise self.error(element, f"{quoted} has {len(tokens)} number{'s' * (len(tokens) != 1)}, "
                                      f"needs {count}")
        values = []
        for token in tokens:
            try:
                value = float(token)
            except ValueError:
                value = None
            if value is not None and not math.isfinite(value):
                raise self.error(element, f"{quoted}: {token!r} is not a finite number")
            if value is None or not _DECIMAL.fullmatch(token):
                raise self.error(element, f"{quoted}: {token!r} is not a number")
            values.append(value)
        return tuple(values)

    def number(self, node: ET.Element, attribute: str, element: str, default: float | None = None) -> float:
        return self.numbers(node, attribute, 1, element, None if default is None else (default,))[0]

    def origin(self, node: ET.Element | None, element: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``xyz`` and ``rpy`` of an optional ``<origin>`` (both zero by default)."""
        if node is None:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return (self.numbers(node, "xyz", 3, element, (0.0, 0.0, 0.0)),
                self.numbers(node, "rpy", 3, element, (0.0, 0.0, 0.0)))

    # -- links -------------------------------------------------------------
    def links(self, root: ET.Element) -> tuple[list[Link], set[str]]:
        """All links in file order, and the names of those that have an ``<inertial>``."""
        links: dict[str, Link] = {}
        inertial_given: set[str] = set()
        for position, node in enumerate(root.findall("link")):
            link_name = self._name(node, position)
            if link_name in links:
                raise self.error(f"link '{link_name}'", "is defined twice; link names must be unique")
            link = self.link(node, link_name)
            if link is None:
                link = Link(link_name)
            else:
                inertial_given.add(link_name)
            links[link_name] = link
        if not links:
            raise self.error("<robot>", "has no <link>")
        return list(links.values()), inertial_given

    def link(self, node: ET.Element, link_name: str) -> Link | None:
        """The link's mass properties in its own frame, ``None`` without ``<inertial>``."""
        element = f"link '{link_name}'"
        inertial = self._single(node, "inertial", element)
        if inertial is None:
            return None
        com, rpy = self.origin(self._single(inertial, "origin", element), element)
        mass = self.number(self._single(inertial, "mass", element, required=True), "value", element)
        if mass < 0:
            raise self.error(element, f"mass {mass:g} is negative")
        tensor = self._single(inertial, "inertia", element, required=True)
        ixx, ixy, ixz, iyy, iyz, izz = (self.number(tensor, key, element)
                                        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
        # Inertia about C_i in the <inertial> frame, turned into the link frame: R J R^T.
        J = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        R = np.array(rotation_rpy(*rpy), dtype=float)
        with np.errstate(over="ignore", invalid="ignore"):
            J_link = R @ J @ R.T
            J_link = 0.5 * J_link + 0.5 * J_link.T      # exactly symmetric: R J Rᵀ in floats is not, by rounding
        if not np.all(np.isfinite(J_link)):
            raise self.error(element, "inertia overflows double precision")
        inertia = tuple(tuple(float(x) for x in row) for row in J_link)
        return Link(link_name, mass, com, inertia)

    # -- joints ------------------------------------------------------------
    def joints(self, root: ET.Element, link_names: set[str], fixed: set[str]) -> list[_JointSpec]:
        """All joints in file order; those named in ``fixed`` become fixed."""
        specs: dict[str, _JointSpec] = {}
        for position, node in enumerate(root.findall("joint")):
            joint_name = self._name(node, position)
            if joint_name in specs:
                raise self.error(f"joint '{joint_name}'", "is defined twice; joint names must be unique")
            specs[joint_name] = self.joint(node, joint_name, link_names, locked=joint_name in fixed)
        return list(specs.values())

    def joint(self, node: ET.Element, joint_name: str, link_names: set[str], *, locked: bool) -> _JointSpec:
        element = f"joint '{joint_name}'"
        urdf_type = node.get("type")
        if urdf_type is None:
            raise self.error(element, "has no type attribute")
        if urdf_type not in _URDF_JOINT_TYPES:
            raise self.error(element, f"unknown joint type '{urdf_type}'; URDF joint types are "
                                      f"{', '.join(_URDF_JOINT_TYPES)}")
        if not locked and urdf_type == "planar":
            raise self.error(element, "is a planar joint; eombench reads one-coordinate joints and a floating "
                                      "base: write it as two prismatic and one revolute joint with massless links "
                                      "between them, or pass it in fixed= to lock it")

        parent, child = (self._link_reference(node, tag, element, link_names) for tag in ("parent", "child"))
        xyz, rpy = self.origin(self._single(node, "origin", element), element)
        joint = Joint(joint_name, FIXED, -1, -1, origin_rotation=rotation_rpy(*rpy), origin_xyz=xyz)
        if locked or urdf_type == FIXED:
            return _JointSpec(joint, parent, child)
        if urdf_type == _FLOATING:
            return _JointSpec(replace(joint, type=_FLOATING), parent, child)

        axis_node = self._single(node, "axis", element)
        axis = (1.0, 0.0, 0.0) if axis_node is None else self.numbers(axis_node, "xyz", 3, element, (1.0, 0.0, 0.0))
        lower = upper = None
        limit = self._single(node, "limit", element)
        if limit is not None and urdf_type != "continuous":
            lower, upper = self.number(limit, "lower", element, 0.0), self.number(limit, "upper", element, 0.0)
            if not lower < upper:  # no usable range: the specification's default 0 0, or PyBullet's "unlimited"
                lower = upper = None
        damping = friction = 0
        dynamics = self._single(node, "dynamics", element)
        if dynamics is not None:                     # f_v, f_c: 0 unless given (a given 0.0 stays the integer 0)
            damping, friction = (self.number(dynamics, key, element, 0.0) or 0 for key in ("damping", "friction"))
        joint = replace(joint, type=_MOVING_TYPES[urdf_type], lower=lower, upper=upper,
                        axis=normalized_axis(axis, source=self.source, element=element), damping=damping,
                        friction=friction)
        check_joint_dynamics(joint, source=self.source, element=element)
        return _JointSpec(joint, parent, child, self.mimic(node, joint_name, element))

    def rotor_inertias(self, root: ET.Element) -> dict[str, float]:
        """``{joint name: G² I_m}`` of the transmissions with Drake's ``<drake:rotor_inertia>`` (module docstring);
        a joint named by two such transmissions is refused."""
        out: dict[str, float] = {}
        for position, node in enumerate(root.findall("transmission")):
            element = f"transmission '{self._name(node, position)}'"
            actuators = node.findall("actuator")
            rotor = [(a, e) for a in actuators for e in a if _local(e.tag) == "rotor_inertia"]
            if not rotor:
                continue
            joints = [j.get("name") for j in node.findall("joint")]
            if len(joints) != 1 or len(actuators) != 1 or not joints[0]:
                raise self.error(element, "gives a rotor inertia but does not name one joint and one actuator; "
                                          "eombench reads Drake's simple transmission: one <joint name>, one "
                                          "<actuator> with <drake:rotor_inertia value>")
            actuator, inertia = rotor[0]
            ratio = [e for e in actuator if _local(e.tag) == "gear_ratio"]
            I_m = self.number(inertia, "value", element)
            G = self.number(ratio[0], "value", element) if ratio else 1.0
            if not I_m >= 0:
                raise self.error(element, f"rotor inertia {I_m:g} is negative; give the rotor's inertia (kg m²)")
            if joints[0] in out:
                raise self.error(element, f"gives joint '{joints[0]}' a second rotor inertia; give one")
            out[joints[0]] = G * G * I_m                 # the reflected inertia I_a = G² I_m
        return out

    def mimic(self, node: ET.Element, joint_name: str, element: str) -> tuple[str, float, float] | None:
        """``(leader, multiplier, offset)`` of the joint's ``<mimic>``, ``None`` without one."""
        mimic = self._single(node, "mimic", element)
        if mimic is None:
            return None
        leader = mimic.get("joint")
        if leader is None or not leader.strip():
            raise self.error(element, "<mimic> has no joint attribute; name the joint it follows")
        if leader == joint_name:
            raise self.error(element, f"mimics itself (<mimic joint=\"{leader}\">); name another joint, or "
                                      "remove the <mimic>")
        return (leader, self.number(mimic, "multiplier", element, 1.0), self.number(mimic, "offset", element, 0.0))

    def couplings(self, specs: list[_JointSpec], joints: tuple[Joint, ...]) -> tuple:
        """The :class:`~eombench.robots.constraints.JointCoupling` of each moving mimic joint."""

        index = {joint.name: k for k, joint in enumerate(joints)}
        declared = {spec.joint.name for spec in specs}
        out = []
        for spec in specs:
            if spec.mimic is None or spec.joint.name not in index:
                continue
            leader, multiplier, offset = spec.mimic
            element = f"joint '{spec.joint.name}'"
            if leader not in declared:
                raise self.error(element, f"mimics joint '{leader}', which does not exist; the <mimic joint=...> "
                                          "must name a joint of the robot")
            if leader not in index:
                raise self.error(element, f"mimics joint '{leader}', which is fixed (locked with fixed= or of type "
                                          "fixed); a mimic joint must follow a moving joint: lock both, or neither")
            out.append(JointCoupling(f"{spec.joint.name}_mimic", index[spec.joint.name], index[leader],
                                     (offset, multiplier)))
        return tuple(out)

    def _link_reference(self, node: ET.Element, tag: str, element: str, link_names: set[str]) -> str:
        reference = self._single(node, tag, element, required=True)
        link_name = reference.get("link")
        if link_name is None:
            raise self.error(element, f"<{tag}> has no link attribute")
        if link_name not in link_names:
            raise self.error(element, f"{tag} link '{link_name}' does not exist")
        return link_name

    # -- topology ----------------------------------------------------------
    def free_joint(self, root_link: str, links: list[Link], specs: list[_JointSpec]) -> _JointSpec | None:
        """The ``floating`` joint that sets the robot free, if there is one: from the massless root link (the
        world) to the trunk, and the root's only joint.  Any other ``floating`` joint is refused."""
        floating = [spec for spec in specs if spec.joint.type == _FLOATING]
        if not floating:
            return None
        spec = floating[0]
        element = f"joint '{spec.joint.name}'"
        root_mass = next(link.mass for link in links if link.name == root_link)
        from_root = [other for other in specs if other.parent == root_link]
        if len(floating) > 1 or spec.parent != root_link or root_mass != 0 or len(from_root) != 1:
            raise self.error(element, "is a floating joint that does not set the robot's base free; eombench "
                                      "reads one floating joint, from a massless root link (the world) that has "
                                      "no other joint: remove it, or pass it in fixed= to lock it")
        return spec

    def root_link(self, link_names: list[str], specs: list[_JointSpec]) -> str:
        """The one link that is no joint's child, once the joints are known to form a tree on it."""
        parent_joint: dict[str, _JointSpec] = {}
        for spec in specs:
            if spec.child in parent_joint:
                first = parent_joint[spec.child].joint.name
                raise self.error(f"link '{spec.child}'", f"is the child of two joints ('{first}' and "
                                                         f"'{spec.joint.name}'); in a tree every link has one "
                                                         "parent joint (closed chains are not supported)")
            parent_joint[spec.child] = spec

        children: dict[str, list[str]] = {}
        for spec in specs:
            children.setdefault(spec.parent, []).append(spec.child)

        def subtree(top: str) -> set[str]:
            reached, stack = {top}, [top]
            while stack:
                for child in children.get(stack.pop(), []):
                    if child not in reached:
                        reached.add(child)
                        stack.append(child)
            return reached

        roots = sorted((name for name in link_names if name not in parent_joint),
                       key=lambda name: -len(subtree(name)))
        reached = set().union(*(subtree(name) for name in roots))
        unreached = [name for name in link_names if name not in reached]
        if unreached:  # every unreached link hangs below a cycle of parent joints
            self._raise_loop(unreached[0], parent_joint, link_names)
        if len(roots) > 1:
            raise self.error(f"link '{roots[1]}'", f"is not connected to the tree of link '{roots[0]}' (root links: "
                                                   f"{', '.join(map(repr, roots))}); a URDF robot has one root link: "
                                                   "attach the others with joints")
        return roots[0]

    def _raise_loop(self, start: str, parent_joint: dict[str, _JointSpec], link_names: list[str]) -> None:
        path = [start]  # up the parent joints until a link repeats
        while parent_joint[path[-1]].parent not in path:
            path.append(parent_joint[path[-1]].parent)
        loop = path[path.index(parent_joint[path[-1]].parent):][::-1]  # parent to child
        first = min(range(len(loop)), key=lambda i: link_names.index(loop[i]))  # start at the first in the file
        loop = loop[first:] + loop[:first]
        links = " -> ".join(f"'{name}'" for name in [*loop, loop[0]])
        joints = ", ".join(f"'{parent_joint[name].joint.name}'" for name in loop[1:] + loop[:1])
        raise self.error(f"joint '{parent_joint[loop[0]].joint.name}'",
                         f"closes a kinematic loop {links} (joints {joints}); eombench models fixed-base chains "
                         "and trees: remove one joint of the loop")

    # -- merged bodies -----------------------------------------------------
    def check_body(self, link: Link, members: list[str], inertial_given: set[str], *, moving: bool,
                   carrier: bool = False) -> None:
        """A body (a link and the links fixed to it) needs finite mass properties,
        and physical ones if it moves (the base's are never used) — but for a massless link between two joints
        (no mass, no inertia, a moving joint below it: a ball or universal joint written as revolute joints,
        as the human model of example-robot-data writes its hips and shoulders)."""
        if moving and carrier and link.mass == 0 and all(x == 0 for row in link.inertia for x in row):
            return
        element = f"link '{link.name}'"
        fixed = members[1:]
        if fixed:
            named = ", ".join(map(repr, fixed[:_NAMED_FIXED_LINKS]))
            more = f" and {len(fixed) - _NAMED_FIXED_LINKS} more" if len(fixed) > _NAMED_FIXED_LINKS else ""
            element += f" (with fixed link{'s' * (len(fixed) > 1)} {named}{more})"
        if moving and not inertial_given.intersection(members):
            raise self.error(element, "is moved by a joint but has no <inertial>; add <inertial> with <mass> "
                                      "and <inertia>, or lock its joint with fixed=")
        if not _finite(link.mass, *link.com, *(x for row in link.inertia for x in row)):
            raise self.error(element, "combined mass properties of the merged links are out of the range of "
                                      "double precision; check their <mass> and <inertia> values")
        if moving:
            check_inertial(link, source=self.source, element=element)


def _merged_members(root_link: str, specs: list[_JointSpec]) -> dict[str, list[str]]:
    """For every link that stays after merging: itself, then the links fixed to it.

    Each link's carrier (the first link up its parent joints that a moving joint moves, or the root)
    is found once: a walk up stops at the first link whose carrier is known and gives the links it
    passed the same one, so a stack of thousands of fixed frames costs linear time, not quadratic.
    """
    parent_joint = {spec.child: spec for spec in specs}
    carriers: dict[str, str] = {root_link: root_link}

    def carrier(name: str) -> str:
        path = []
        while name not in carriers:
            if parent_joint[name].joint.type != FIXED:
                carriers[name] = name
                break
            path.append(name)
            name = parent_joint[name].parent
        for passed in path:
            carriers[passed] = carriers[name]
        return carriers[name]

    members: dict[str, list[str]] = {}
    for name in [root_link, *parent_joint]:
        members.setdefault(carrier(name), []).append(name)
    for name, group in members.items():  # the carrier first
        group.sort(key=lambda member: member != name)
    return members
