"""Read a MuJoCo MJCF model into a :class:`~eombench.robots.model.Robot`, with its equality constraints.

MuJoCo's own compiler reads the file (``mujoco.MjModel.from_xml_path`` /
``from_xml_string``): defaults and classes, ``<include>``, angle units and Euler
sequences, ``inertiafromgeom`` and inertias computed from geoms all come out as
MuJoCo itself would simulate them.  The compiled arrays are then mapped to the
model:

* every ``hinge`` or ``slide`` joint becomes a revolute or prismatic joint; a body
  with several joints (MuJoCo's humanoid has two or three hinges in one body)
  becomes a chain of links, one per joint in the body's order, the links before
  the last massless (named ``<body>__<joint>``) and the last one carrying the
  body's mass, sites and anchors; a body without a joint is welded to its
  parent (a fixed joint, folded into the parent by
  :func:`~eombench.robots.model.merge_fixed_joints_with_placements`);
* frames.  MuJoCo places a body by ``body_pos``/``body_quat`` in its parent's
  body frame; then each of its joints in turn moves the (already moved) body
  frame: a hinge turns it about the axis ``jnt_axis`` through the point
  ``jnt_pos`` (both in the body frame) by ``qpos − qpos0``, where ``qpos0`` is
  the joint's ``ref`` (the value at which the body is drawn); a slide moves it
  along the axis by ``qpos − qpos0``.  eombench's joint turns the link frame
  about an axis through its origin by ``q`` (URDF semantics).  So the link frame
  ``F_k`` after the body's ``k``-th joint is the body frame moved by joints
  ``1..k``, translated by ``o_k`` (same orientation; ``o_k = jnt_pos`` of a hinge,
  ``0`` of a slide), and joint ``k``'s origin in ``F_{k−1}`` is

  ``origin = P · Tr(−o_{k−1}) · Tr(o_k) · Rot(axis_k, −ref_k)``   (hinge)
  ``origin = P · Tr(−o_{k−1}) · Tr(−ref_k · axis_k)``            (slide)

  with ``P = Tr(−o_parent) · (body_pos, body_quat)`` for the first joint
  (``o_0 = 0``, ``o_parent`` the offset of the parent's last link) and the
  identity for the others; a body without a joint has the origin ``P`` and the
  offset ``0``.  Then ``q`` *is* MuJoCo's ``qpos``, joint for joint (same order:
  depth-first, as MuJoCo numbers its bodies, and a body's joints in their
  order), and every point of a body (``body_ipos``, sites, anchors) is
  ``x − o`` in its last link's frame, ``o`` that link's offset;
* a ``<freejoint>`` (or ``<joint type="free">``) on the one body below
  ``<worldbody>`` makes a floating robot
  (:func:`~eombench.robots.floating.make_floating`, named as the joint, else
  :data:`~eombench.robots.floating.DEFAULT_NAME`): that body is the trunk, its
  link frame is its body frame, its ``pos``/``quat`` only MuJoCo's initial pose
  (``qpos0``).  MuJoCo's seven ``qpos`` of the free joint (the body frame's
  position and quaternion in the world) are six coordinates here, the position
  and the Z–Y–X Euler angles of :mod:`~eombench.robots.floating`; the other
  joints follow as MuJoCo's ``qpos[7:]``.  The world body's sites stay on the
  world;
* mass, centre of mass and inertia are ``body_mass``, ``body_ipos`` and
  ``R(body_iquat) diag(body_inertia) R(body_iquat)ᵀ`` (as compiled);
* each hinge's and slide's ``armature``, ``damping`` and ``frictionloss`` (attributes or ``<default>`` classes,
  compiled: ``dof_armature``, ``dof_damping``, ``dof_frictionloss``) are the joint's
  :attr:`~eombench.robots.model.Joint.armature` ``I_a``, viscous friction ``f_v`` and dry friction ``f_c``
  (MuJoCo solves ``frictionloss`` as a constraint; eombench's model of it is the force law ``f_c sgn q̇``,
  :func:`~eombench.methods.kinematics.joint_friction`); a free joint with any of them is refused (its
  velocities are not the trunk's coordinates here);
* gravity is ``opt.gravity``;
* active equality constraints (``eq_active0``; inactive ones are skipped)
  become :mod:`~eombench.robots.constraints`:

  ========================================  ============================================================
  ``<connect site1 site2>``                 :class:`LoopClosure` of the two site positions
  ``<connect body1 body2 anchor>``          :class:`LoopClosure` of ``eq_data[0:3]`` (body 1) and
                                            ``eq_data[3:6]`` (body 2, computed by MuJoCo at ``qpos0``)
  ``<weld site1 site2>``                    :class:`Weld` of the two site frames
  ``<weld body1 body2 anchor relpose>``     :class:`Weld` of frame ``(eq_data[3:6], eq_data[6:10])`` in
                                            body 1 and frame ``(eq_data[0:3], identity)`` in body 2:
                                            MuJoCo's ``x₁ + R₁ p_rel = x₂ + R₂ anchor``, ``q₁ q_rel = q₂``
                                            (``torquescale = 0``: the position rows only, a
                                            :class:`LoopClosure`)
  ``<joint joint1 joint2 polycoef>``        :class:`JointCoupling`: MuJoCo's ``y − y₀ = Σ c_k (x − x₀)^k``
                                            (``y`` joint1, ``x`` joint2, ``y₀, x₀`` their ``qpos0``)
                                            expanded exactly into ``y = Σ a_k x^k``
  ========================================  ============================================================

  and the robot goes through :func:`~eombench.robots.assembly.prepare`
  (independent rows, an assembled configuration, searched from ``qpos0``).

What is not part of the rigid-body model of form (10.9)/(10.40) is ignored:
geoms (beyond the inertias MuJoCo computes from them), contacts, actuators,
sensors, tendons not used by an equality, the joints' stiffness (a spring: MuJoCo's ``qfrc_passive`` then
holds its force, which eombench does not form) and the bodies' gravity compensation.  What cannot be
such a model is refused with a one-line
:class:`~eombench.robots.model.ModelError`: ball joints, a second free joint,
any other body on the world next to a floating one, mocap bodies, flexes,
tendon and flex equalities, a joint equality without ``joint2`` (and, by
MuJoCo's own compiler, a free joint below another body or with other joints
in its body).
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import replace
from fractions import Fraction
from math import comb
from pathlib import Path

import numpy as np

from eombench.robots.assembly import prepare
from eombench.robots.constraints import JointCoupling, LoopClosure, Weld
from eombench.robots.export import MUJOCO_XML_MAX_BODY_DEPTH
from eombench.robots.floating import DEFAULT_NAME, make_floating
from eombench.robots.model import (
    FIXED,
    PRISMATIC,
    REVOLUTE,
    Joint,
    Link,
    ModelError,
    Robot,
    merge_fixed_joints_with_placements,
    rpy_from_rotation,
    validate,
)

__all__ = ["load_mjcf"]

_STRING_SOURCE = "<string>"
_ROOT_TAG = re.compile(rb"<\s*([A-Za-z_][\w.:-]*)")


def load_mjcf(source: str | os.PathLike, *, name: str | None = None) -> Robot:
    """Load a robot on a fixed or floating base, and its equality constraints, from MJCF.

    Parameters
    ----------
    source
        Path of an MJCF (``.xml``) file, or the MJCF text itself (a string whose first
        non-blank character is ``<``; ``<include>`` then resolves against the working directory).
    name
        Name of the robot; defaults to the ``model`` attribute of ``<mujoco>``.

    Returns
    -------
    Robot
        A validated robot: one coordinate per hinge or slide joint, numbered as MuJoCo numbers
        them (``q`` equals MuJoCo's ``qpos``), after the six of a free joint (the trunk's position and
        Z–Y–X Euler angles, for MuJoCo's position and quaternion), with the equality constraints prepared
        (:func:`~eombench.robots.assembly.prepare`).  :attr:`Robot.source` is the file path
        (or ``"<string>"``).

    Raises
    ------
    ModelError
        One line naming the file, the element and what to do, for a file MuJoCo cannot compile
        and for anything that is not a tree of hinge and slide joints, on the world or on one free
        joint, with connect, weld and joint equalities (see the module docstring).

    Examples
    --------
    >>> robot = load_mjcf('''
    ... <mujoco model="pendulum">
    ...   <worldbody>
    ...     <body name="arm">
    ...       <joint name="swing" type="hinge" axis="0 1 0" pos="0 0 0.1"/>
    ...       <inertial pos="0 0 -0.4" mass="2" diaginertia="0.1 0.1 0.01"/>
    ...     </body>
    ...   </worldbody>
    ... </mujoco>''')
    >>> robot.dof, robot.joint_types, robot.links[1].com, robot.joints[0].origin_xyz
    (1, ('revolute',), (0.0, 0.0, -0.5), (0.0, 0.0, 0.1))
    """
    import mujoco  # 0.1 s, only for MJCF

    text, path, where = _read(source)
    _check_root(text, where)
    try:
        model = (mujoco.MjModel.from_xml_string(text.decode("utf-8", errors="replace")) if path is None
                 else mujoco.MjModel.from_xml_path(path))
    except ValueError as exc:
        message = "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())
        if "XML_ELEMENT_DEPTH_EXCEEDED" in message:
            raise ModelError(f"MuJoCo cannot read the file: its elements nest {_nesting_depth(text)} deep, and "
                             f"MuJoCo's XML parser stops at {_TINYXML_MAX_DEPTH} ({MUJOCO_XML_MAX_BODY_DEPTH} nested "
                             "<body> elements in <mujoco><worldbody>); a tree that deep has no MJCF that MuJoCo reads "
                             "(URDF has no such limit)", source=where) from None
        if "more than 6 dofs" in message:
            message += (" (a body has at most six degrees of freedom, and a free joint takes all six: put the "
                        "body's other joints in a child body)")
        raise ModelError(f"MuJoCo cannot compile the model: {message}", source=where) from None
    return _Reader(mujoco, model, where).robot(name)


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------


def _read(source) -> tuple[bytes, str | None, str]:
    """The XML bytes, the file path (``None`` for text) and the name to use in messages."""
    if isinstance(source, str) and source.lstrip("\ufeff \t\r\n").startswith("<"):
        return source.encode("utf-8"), None, _STRING_SOURCE
    if isinstance(source, str) and not source.strip():
        raise ModelError("is empty; pass the path of an MJCF file or its XML text", source=_STRING_SOURCE)
    path = os.fspath(source)
    try:
        return Path(path).read_bytes(), str(path), str(path)
    except OSError as exc:
        raise ModelError(f"cannot read the MJCF file: {exc.strerror or exc}", source=str(path)) from None


_TINYXML_MAX_DEPTH = 500
"""tinyxml2's ``TINYXML2_MAX_ELEMENT_DEPTH``, counting the document itself (see
:data:`~eombench.robots.export.MUJOCO_XML_MAX_BODY_DEPTH`)."""


def _nesting_depth(text: bytes) -> int:
    """How deep the elements of the XML ``text`` nest (``<a><b/></a>``: 2), read by expat without recursion;
    the depth reached before a parse error, if there is one."""

    depth = deepest = 0
    parser = ET.XMLPullParser(events=("start", "end"))
    try:
        parser.feed(text)
        parser.close()
    except ET.ParseError:
        pass
    for event, _ in parser.read_events():
        depth += 1 if event == "start" else -1
        deepest = max(deepest, depth)
    return deepest


def _check_root(text: bytes, where: str) -> None:
    """MuJoCo also compiles URDF; a URDF given here is refused, pointing at load_urdf."""
    body = re.sub(rb"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>", b"", text, flags=re.S)
    found = _ROOT_TAG.search(body)
    if found and found.group(1) != b"mujoco":
        tag = found.group(1).decode("utf-8", errors="replace")
        hint = " (a URDF file: read it with load_urdf)" if tag == "robot" else ""
        raise ModelError(f"the root element is <{tag}>, not <mujoco>; is this an MJCF file?{hint}",
                         source=where, element="root element")


def _tuple(v) -> tuple[float, ...]:
    return tuple(float(x) for x in v)


def _number(x) -> float | int:
    """A compiled joint attribute: the float, or the integer 0 for none (as a joint without it has)."""
    return float(x) if x != 0 else 0


def _mat(R: np.ndarray) -> tuple:
    return tuple(_tuple(row) for row in R)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    if angle == 0:
        return np.eye(3)
    k = np.asarray(axis, dtype=float)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _unique(used: set[str], wanted: str) -> str:
    """``wanted``, or ``wanted_2``, ``wanted_3``, … if taken: the first name not in ``used``, added to it."""
    candidate, k = wanted, 1
    while candidate in used:
        k += 1
        candidate = f"{wanted}_{k}"
    used.add(candidate)
    return candidate


def absolute_polynomial(coefficients, y0: float, x0: float) -> tuple[float, ...]:
    """``a`` with ``y = Σ a_i x^i`` from MuJoCo's ``y − y0 = Σ c_k (x − x0)^k``, expanded in exact
    rational arithmetic from the float data and rounded once; trailing zeros dropped down to ``(a0, a1)``."""
    c = [Fraction(float(v)) for v in coefficients]
    X0, Y0 = Fraction(float(x0)), Fraction(float(y0))
    a = [sum((c[k] * comb(k, i) * (-X0) ** (k - i) for k in range(i, len(c))), Fraction(0)) for i in range(len(c))]
    a[0] += Y0
    out = [float(v) for v in a]
    while len(out) > 2 and out[-1] == 0:
        out.pop()
    return tuple(out)


class _Reader:
    """The compiled ``MjModel`` as a :class:`Robot`; every refusal names ``source``."""

    def __init__(self, mujoco, model, source: str):
        self.mj, self.m, self.source = mujoco, model, source

    def error(self, element: str | None, what: str) -> ModelError:
        return ModelError(what, source=self.source, element=element)

    def _name(self, kind, index: int) -> str | None:
        return self.mj.mj_id2name(self.m, kind, int(index))

    def _quat_matrix(self, quat) -> np.ndarray:
        q = np.asarray(quat, dtype=float)
        q = q / np.linalg.norm(q)
        R = np.zeros(9)
        self.mj.mju_quat2Mat(R, q)
        return R.reshape(3, 3)

    def _model_name(self) -> str:
        names = bytes(self.m.names)
        return names[:names.index(b"\0")].decode("utf-8", errors="replace") if b"\0" in names else ""

    # -- the tree ------------------------------------------------------------
    def robot(self, name: str | None) -> Robot:
        m, obj = self.m, self.mj.mjtObj
        if m.nflex:
            raise self.error("<deformable>", f"has {m.nflex} flex{'es' * (m.nflex > 1)} (deformable bodies); "
                                             "eombench models rigid bodies: remove them")
        body_names: set[str] = set()
        self.body_names = [_unique(body_names, self._name(obj.mjOBJ_BODY, b) or f"body{b}") for b in range(m.nbody)]
        joint_names: set[str] = set()
        self.joint_names = {j: _unique(joint_names, self._name(obj.mjOBJ_JOINT, j) or f"joint{j}")
                            for j in range(m.njnt)}

        free = self._free_joint()
        root = 0 if free is None else int(m.jnt_bodyid[free])      # the free body's frame is the trunk's
        self.offsets = [np.zeros(3) for _ in range(m.nbody)]       # link frame = body frame moved by the offset
        self.body_link = {root: 0}                                 # the link carrying each body (its last joint's)
        links = [Link(self.body_names[0]) if free is None else self._link(root, self.body_names[root], np.zeros(3))]
        joints: list[Joint] = []
        for b in range(root + 1, m.nbody):
            self._body(b, links, joints, body_names)

        merged_links, merged_joints, self.placements = merge_fixed_joints_with_placements(links, joints)
        robot = Robot(name if name is not None else (self._model_name() or "mjcf"), merged_links, merged_joints,
                      gravity=_tuple(m.opt.gravity), source=self.source)
        self.shift = 0                                             # model link = merged link + shift
        if free is not None:
            robot = make_floating(robot, self._name(obj.mjOBJ_JOINT, free) or DEFAULT_NAME,
                                  world=self.body_names[0])
            self.shift = robot.base.trunk
        validate(robot)
        self.joint_index = {joint.name: k for k, joint in enumerate(robot.joints)}
        constraints = self.equalities()
        if not constraints:
            return robot

        robot = replace(robot, constraints=tuple(constraints), assembly=self._coordinates(m.qpos0, free))
        validate(robot)
        return prepare(robot)

    def _free_joint(self) -> int | None:
        """The free joint, if there is one: on the only body below the world (MuJoCo's compiler keeps free
        joints on top-level bodies, alone in their body)."""
        m = self.m
        free = [j for j in range(m.njnt) if int(m.jnt_type[j]) == self.mj.mjtJoint.mjJNT_FREE]
        if not free:
            return None
        dofs = slice(int(m.jnt_dofadr[free[0]]), int(m.jnt_dofadr[free[0]]) + 6)
        for label, values in (("armature", m.dof_armature), ("damping", m.dof_damping),
                              ("frictionloss", m.dof_frictionloss)):
            if np.any(np.asarray(values[dofs]) != 0):
                raise self.error(f"joint '{self.joint_names[free[0]]}'",
                                 f"is a free joint with {label}; eombench's free-joint coordinates are the trunk's "
                                 "position and Z–Y–X angles, not MuJoCo's velocities: remove it from the free joint")
        trunk = int(m.jnt_bodyid[free[0]])
        what = f"the floating body '{self.body_names[trunk]}' (free joint '{self.joint_names[free[0]]}')"
        if len(free) > 1:
            raise self.error(f"joint '{self.joint_names[free[1]]}'",
                             f"is a second free joint, next to {what}; a floating robot has one trunk: keep one "
                             "free joint, and load each other floating body from a file of its own")
        for b in range(1, m.nbody):
            if b != trunk and int(m.body_parentid[b]) == 0:
                raise self.error(f"body '{self.body_names[b]}'",
                                 f"is a second body on the world, next to {what}; a floating robot has one trunk "
                                 "and nothing else: move a static body's geoms and sites into <worldbody>, and "
                                 "load another robot from a file of its own")
        return free[0]

    def _body(self, b: int, links: list[Link], joints: list[Joint], link_names: set[str]) -> None:
        """Append body ``b``'s joints and links: a fixed joint if it has no joint, else one link per joint, composed
        in order (the links before the last one massless and named ``<body>__<joint>``, unique among
        ``link_names``; the last one carrying the body); sets the body's offset and link."""
        m, kinds = self.m, self.mj.mjtJoint
        name = self.body_names[b]
        if m.body_mocapid[b] >= 0:
            raise self.error(f"body '{name}'", "is a mocap body (moved by the user, not by a joint); eombench "
                                               "models trees of joints: remove mocap=\"true\" and give it hinge or "
                                               "slide joints, or none")
        parent = int(m.body_parentid[b])
        parent_link = self.body_link[parent]
        # the placement before the joint, in the parent link's frame: Tr(−o_parent) · (body_pos, body_quat)
        rotation = self._quat_matrix(m.body_quat[b])
        translation = np.asarray(m.body_pos[b], dtype=float) - self.offsets[parent]
        first, count = int(m.body_jntadr[b]), int(m.body_jntnum[b])
        if count == 0:
            joints.append(Joint(f"{name}_weld", FIXED, parent_link, len(links), origin_rotation=_mat(rotation),
                                origin_xyz=_tuple(translation)))
            links.append(self._link(b, name, np.zeros(3)))
            self.body_link[b] = len(links) - 1
            return
        for j in range(first, first + count):
            joint_name = self.joint_names[j]
            if int(m.jnt_type[j]) == kinds.mjJNT_BALL:
                raise self.error(f"joint '{joint_name}'", "is a ball joint; eombench needs one coordinate per "
                                                          "joint: write it as three hinge joints")
            a = np.asarray(m.jnt_axis[j], dtype=float)
            ref = float(m.qpos0[m.jnt_qposadr[j]])
            offset = np.zeros(3)
            if int(m.jnt_type[j]) == kinds.mjJNT_HINGE:   # · Tr(o) · Rot(axis, −ref)
                kind, offset = REVOLUTE, np.asarray(m.jnt_pos[j], dtype=float)
                translation = translation + rotation @ offset
                rotation = rotation @ _axis_angle(a, -ref)
            else:                                         # · Tr(−ref · axis)
                kind = PRISMATIC
                translation = translation - ref * (rotation @ a)
            lower = upper = None
            if m.jnt_limited[j] and m.jnt_range[j][1] > m.jnt_range[j][0]:
                lower, upper = float(m.jnt_range[j][0]), float(m.jnt_range[j][1])
            dof = int(m.jnt_dofadr[j])
            joints.append(Joint(joint_name, kind, parent_link, len(links), axis=_tuple(a),
                                origin_rotation=_mat(rotation), origin_xyz=_tuple(translation), lower=lower,
                                upper=upper, armature=_number(m.dof_armature[dof]), damping=_number(m.dof_damping[dof]),
                                friction=_number(m.dof_frictionloss[dof])))
            last = j == first + count - 1
            links.append(self._link(b, name, offset) if last else Link(_unique(link_names, f"{name}__{joint_name}")))
            parent_link = len(links) - 1
            # the next joint of the body starts from this link's frame: Tr(−o_k)
            rotation, translation = np.eye(3), -offset
        self.offsets[b] = offset
        self.body_link[b] = parent_link

    def _coordinates(self, qpos, free: int | None) -> tuple[float, ...]:
        """The model's ``q`` of MuJoCo's ``qpos``: the same, with a free joint's position and quaternion as the
        trunk's position and Z–Y–X Euler angles ``(ψ, θ, φ)``."""
        qpos = [float(x) for x in qpos]
        if free is None:
            return tuple(qpos)
        a = int(self.m.jnt_qposadr[free])
        roll, pitch, yaw = rpy_from_rotation(self._quat_matrix(qpos[a + 3:a + 7]))
        return (*qpos[a:a + 3], yaw, pitch, roll, *qpos[:a], *qpos[a + 7:])

    def _link(self, b: int, link_name: str, offset: np.ndarray) -> Link:
        m = self.m
        R = self._quat_matrix(m.body_iquat[b])
        J = R @ np.diag(np.asarray(m.body_inertia[b], dtype=float)) @ R.T
        J = 0.5 * J + 0.5 * J.T
        return Link(link_name, float(m.body_mass[b]), _tuple(np.asarray(m.body_ipos[b], dtype=float) - offset), _mat(J))

    # -- points fixed in bodies ------------------------------------------------
    def _point(self, b: int, x) -> tuple[int, tuple, np.ndarray]:
        """``(link, point, R)``: the model link carrying body ``b`` and the body-frame point ``x`` in that link's
        frame, and the rotation from body-``b`` axes to the link's axes (the world, link 0, for MuJoCo's world
        body under a floating robot)."""
        if b not in self.body_link:
            return 0, _tuple(x), np.eye(3)
        carrier, R, p = self.placements[self.body_link[b]]
        R = np.asarray(R, dtype=float)
        point = np.asarray(p, dtype=float) + R @ (np.asarray(x, dtype=float) - self.offsets[b])
        return carrier + self.shift, _tuple(point), R

    def _site(self, s: int) -> tuple[int, tuple, np.ndarray]:
        """``(link, point, rotation)`` of site ``s`` in the model's link frame."""
        m = self.m
        link, point, R = self._point(int(m.site_bodyid[s]), m.site_pos[s])
        return link, point, R @ self._quat_matrix(m.site_quat[s])

    # -- equality constraints --------------------------------------------------
    def equalities(self) -> list:
        m, mj = self.m, self.mj
        eq, obj = mj.mjtEq, mj.mjtObj
        used: set[str] = set()
        out = []
        for i in range(m.neq):
            if not m.eq_active0[i]:
                continue
            etype = int(m.eq_type[i])
            kind = mj.mjtEq(etype).name.removeprefix("mjEQ_").lower()
            label = self._name(obj.mjOBJ_EQUALITY, i)
            cname = label or f"{kind}{i}"
            while cname in used:
                cname += "_"
            used.add(cname)
            element = f"<{kind}> '{label}'" if label else f"<{kind}> #{i + 1}"
            data = np.asarray(m.eq_data[i], dtype=float)
            id1, id2 = int(m.eq_obj1id[i]), int(m.eq_obj2id[i])
            sites = int(m.eq_objtype[i]) == obj.mjOBJ_SITE
            if etype in (eq.mjEQ_CONNECT, eq.mjEQ_WELD):
                if sites:
                    (b1, p1, R1), (b2, p2, R2) = self._site(id1), self._site(id2)
                elif etype == eq.mjEQ_CONNECT:
                    (b1, p1, _), (b2, p2, _) = self._point(id1, data[0:3]), self._point(id2, data[3:6])
                else:
                    b1, p1, R1 = self._point(id1, data[3:6])
                    R1 = R1 @ self._quat_matrix(data[6:10])
                    b2, p2, R2 = self._point(id2, data[0:3])
                if etype == eq.mjEQ_CONNECT or data[10] == 0:
                    out.append(LoopClosure(cname, b1, p1, b2, p2))
                else:
                    out.append(Weld(cname, b1, p1, _mat(R1), b2, p2, _mat(R2)))
            elif etype == eq.mjEQ_JOINT:
                if id2 < 0:
                    raise self.error(element, f"holds joint '{self.joint_names[id1]}' at a constant (no joint2): "
                                              "eombench couples a joint to another; remove the joint to lock it, "
                                              "or name joint2")
                y, x = self.joint_index[self.joint_names[id1]], self.joint_index[self.joint_names[id2]]
                coefficients = absolute_polynomial(data[0:5], m.qpos0[m.jnt_qposadr[id1]],
                                                   m.qpos0[m.jnt_qposadr[id2]])
                out.append(JointCoupling(cname, y, x, coefficients))
            else:
                what = {"tendon": "couples tendon lengths", "flex": "constrains a flex"}.get(kind, "is not a "
                                                                                              "joint-space constraint")
                raise self.error(element, f"{what}; eombench reads connect, weld and joint equalities only: "
                                          "remove it, or write it as one of those")
        return out
