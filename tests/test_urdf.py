"""The URDF loader: real robots, URDF semantics, every refusal, and fuzzed input.

Expected values come from an independent reader (Pinocchio's urdfdom parser)
or from the URDF text itself, never from the loader under test.
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_merge import PANDA_FINGERS, ROBOTS, example_robot_data, kuka_iiwa

from eombench.robots.model import FIXED, PRISMATIC, REVOLUTE, ModelError, Robot, rotation_rpy, validate
from eombench.robots.urdf import load_urdf

# ---------------------------------------------------------------------------
# Real robots
# ---------------------------------------------------------------------------

DOF = {"kuka_iiwa": 7, "ur5": 6, "panda": 7, "double_pendulum": 2}
REAL_ROBOTS = {case: (*ROBOTS[case], dof) for case, dof in DOF.items()}  # (path, joints to lock, DoF)


@pytest.mark.parametrize("case", REAL_ROBOTS)
def test_real_robot_loads_with_urdfdom_joints_and_limits(case):
    locate, locked, dof = REAL_ROBOTS[case]
    path = locate()
    robot = load_urdf(path, fixed=locked)
    reference = pin.buildModelFromUrdf(str(path))
    assert isinstance(robot, Robot) and validate(robot) is robot
    assert robot.dof == dof
    assert robot.source == str(path)
    assert robot.name == reference.name == ET.parse(path).getroot().get("name")
    # The moving joints in depth-first order (these are chains, so Pinocchio's order is the same).
    moving = [name for name in reference.names[1:] if name not in locked]
    assert [joint.name for joint in robot.joints] == moving
    assert robot.is_serial
    for joint in robot.joints:
        idx = reference.joints[reference.getJointId(joint.name)].idx_q
        lower, upper = reference.lowerPositionLimit[idx], reference.upperPositionLimit[idx]
        if lower < upper:
            assert (joint.lower, joint.upper) == (lower, upper)
        else:  # lower == upper (double pendulum): no usable range
            assert joint.lower is joint.upper is None
        assert math.isclose(math.fsum(a * a for a in joint.axis), 1.0, rel_tol=1e-15)


@pytest.mark.parametrize("case", ["kuka_iiwa", "double_pendulum"])
def test_inertia_and_com_match_urdfdom(case):
    """Links without fixed children: our link-frame com and central inertia are Pinocchio's."""
    locate, _, _ = REAL_ROBOTS[case]
    robot = load_urdf(locate())
    reference = pin.buildModelFromUrdf(str(locate()))
    for joint in robot.joints:
        body = reference.inertias[reference.getJointId(joint.name)]
        link = robot.links[joint.child]
        assert link.mass == body.mass
        np.testing.assert_allclose(link.com, body.lever, rtol=0, atol=1e-15)
        np.testing.assert_allclose(link.inertia, body.inertia, rtol=0, atol=1e-15)


def test_string_path_and_pathlike_give_the_same_robot():
    path = kuka_iiwa()
    from_path = load_urdf(path)
    from_str_path = load_urdf(str(path))
    from_text = load_urdf(path.read_text())
    assert from_text.source == "<string>"
    assert from_path == from_str_path == replace(from_text, source=str(path))


def test_name_gravity_and_a_single_fixed_name():
    path = example_robot_data() / "panda_description/urdf/panda.urdf"
    both = load_urdf(path, fixed=PANDA_FINGERS)
    robot = load_urdf(path, name="franka", fixed=PANDA_FINGERS, gravity=(0, 0, -1.62))
    assert robot.name == "franka" and robot.gravity == (0, 0, -1.62)
    # a string is one joint name, not a sequence of one-letter names
    with pytest.raises(ModelError, match="mimics joint 'panda_finger_joint1'"):
        load_urdf(path, fixed="panda_finger_joint1")
    assert load_urdf(path, fixed=iter(PANDA_FINGERS)) == both


# ---------------------------------------------------------------------------
# URDF semantics on a small hand-made robot
# ---------------------------------------------------------------------------

VALID = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="l1">
    <visual><geometry><mesh filename="package://nowhere/l1.stl"/></geometry></visual>
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="l2">
    <collision><geometry><mesh filename="package://nowhere/l2.stl"/></geometry></collision>
    <inertial>
      <origin xyz="0.1 0 0" rpy="0.2 0.5 -0.3"/>
      <mass value="1"/>
      <inertia ixx="0.003" ixy="0.0001" ixz="0" iyy="0.004" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <link name="l3">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <joint name="j2" type="continuous">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0 0 0.4" rpy="0.3 0 0"/>
    <axis xyz="0 2 0"/>
    <limit effort="10" velocity="1"/>
  </joint>
  <joint name="j3" type="prismatic">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0.3 0 0"/>
    <limit lower="-0.1" upper="0.25" effort="10" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="l3"/>
    <child link="tool"/>
    <origin xyz="0.2 0 0"/>
  </joint>
  <transmission name="t1"><joint name="j1"/><actuator name="m1"/></transmission>
  <gazebo reference="l1"><material>Gazebo/Grey</material></gazebo>
</robot>
"""


def mutate(old: str, new: str, text: str = VALID) -> str:
    """``text`` with its one occurrence of ``old`` replaced (fails loudly if the template changed)."""
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def test_semantics_of_the_valid_robot():
    robot = load_urdf(VALID)
    assert robot.name == "arm" and robot.source == "<string>"
    assert robot.joint_types == (REVOLUTE, REVOLUTE, PRISMATIC)  # continuous -> revolute
    j1, j2, j3 = robot.joints
    assert (j1.lower, j1.upper) == (-2.0, 2.0)
    assert j2.lower is j2.upper is None  # continuous: no limits, even with a <limit> element
    assert (j3.lower, j3.upper) == (-0.1, 0.25)
    assert j2.axis == (0.0, 1.0, 0.0)  # normalized
    assert j3.axis == (1.0, 0.0, 0.0)  # URDF default
    assert j2.origin_xyz == (0.0, 0.0, 0.4)
    np.testing.assert_array_equal(j2.origin_rotation, rotation_rpy(0.3, 0.0, 0.0))
    # <inertial><origin rpy> turns the inertia into the link frame: R J R^T, com = xyz.
    R = np.array(rotation_rpy(0.2, 0.5, -0.3))
    J = np.array([[0.003, 0.0001, 0], [0.0001, 0.004, 0], [0, 0, 0.005]])
    l2 = robot.links[2]
    np.testing.assert_allclose(l2.inertia, R @ J @ R.T, rtol=0, atol=1e-18)
    assert l2.com == (0.1, 0.0, 0.0)
    # The massless tool is merged away; l3 keeps its own mass properties.
    assert [link.name for link in robot.links] == ["base", "l1", "l2", "l3"]
    assert robot.links[3].mass == 0.5


def test_inertia_matches_urdfdom_for_rotated_inertial():
    reference = pin.buildModelFromXML(VALID.replace('type="continuous"', 'type="revolute"'))
    robot = load_urdf(VALID)
    body = reference.inertias[reference.getJointId("j2")]
    np.testing.assert_allclose(robot.links[2].inertia, body.inertia, rtol=0, atol=1e-17)


@pytest.mark.parametrize("limit", ['lower="2" upper="-2"', 'lower="0.5" upper="0.5"', ""])
def test_empty_limit_range_means_no_limit(limit):
    """lower >= upper: the URDF default (0 0), and PyBullet's way of writing "unlimited"."""
    robot = load_urdf(mutate('lower="-2" upper="2"', limit))
    assert robot.joints[0].lower is robot.joints[0].upper is None


def test_xml_declaration_after_blank_lines_gets_a_hint():
    with pytest.raises(ModelError, match=r"^<string>: line 2: malformed XML: .* must be the very first text"):
        load_urdf("\n" + VALID)


def test_fixed_locks_a_moving_joint_and_merges_its_child():
    robot = load_urdf(VALID, fixed=["j3"])
    assert [joint.name for joint in robot.joints] == ["j1", "j2"]
    assert robot.links[2].mass == 1 + 0.5


def test_massless_link_may_be_fixed_but_not_moved():
    load_urdf(mutate('<link name="tool"/>', '<link name="tool"><inertial><mass value="0"/>'
                     '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'))
    with pytest.raises(ModelError, match="link 'tool': is moved by a joint but has no <inertial>"):
        load_urdf(mutate('name="tool_joint" type="fixed"', 'name="tool_joint" type="revolute"'))


# ---------------------------------------------------------------------------
# Refusals: one small URDF per problem; the message names the element and the problem
# ---------------------------------------------------------------------------

L1_INERTIAL = """<inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>
    </inertial>"""
J1 = '<joint name="j1" type="revolute">'
L3_MASS_LINE = VALID[:VALID.index('<mass value="0.5"/>')].count("\n") + 1
TWO_ROOTS = mutate("</robot>", '<link name="stray"/>\n</robot>')

REFUSALS = {
    # case: (urdf text, element, what is wrong)
    "malformed XML": (mutate('<mass value="0.5"/>', '<mass value="0.5 & 1"/>'), f"line {L3_MASS_LINE}",
                      "malformed XML: not well-formed (invalid token)"),
    "not a robot": ("<mujoco model='x'/>", "root element", "<mujoco>, not <robot>"),
    "xacro": ('<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:macro name="m"/></robot>',
              "<robot>", "xacro"),
    "robot without name": (mutate('<robot name="arm">', "<robot>"), "<robot>", "no name attribute"),
    "no links": ('<robot name="r"/>', "<robot>", "has no <link>"),
    "no moving joint": (VALID.replace('type="revolute"', 'type="fixed"').replace('type="continuous"', 'type="fixed"')
                        .replace('type="prismatic"', 'type="fixed"'), None, "no moving joint"),
    "moving link without inertial": (mutate("""<inertial>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0015"/>
    </inertial>""", ""), "link 'l3'", "has no <inertial>"),
    "mass missing": (mutate('<mass value="2"/>', ""), "link 'l1'", "no <mass>"),
    "mass value missing": (mutate('<mass value="2"/>', "<mass/>"), "link 'l1'", "no value attribute"),
    "mass not a number": (mutate('<mass value="2"/>', '<mass value="heavy"/>'), "link 'l1'",
                          "'heavy' is not a number"),
    "mass negative": (mutate('<mass value="2"/>', '<mass value="-2"/>'), "link 'l1'", "negative"),
    "mass zero on a moving link": (mutate('<mass value="2"/>', '<mass value="0"/>'), "link 'l1'",
                                   "not positive"),
    "mass negative on a fixed link": (mutate('<link name="tool"/>', '<link name="tool"><inertial>'
                                             '<mass value="-1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" '
                                             'iyz="0" izz="1"/></inertial></link>'), "link 'tool'", "negative"),
    "inertia missing": (mutate('<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/>', ""),
                        "link 'l1'", "no <inertia>"),
    "inertia entry missing": (mutate('ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"',
                                     'ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0"'), "link 'l1'",
                              "no izz attribute"),
    "inertia not positive definite": (mutate('iyy="0.02" iyz="0" izz="0.01"', 'iyy="-0.02" iyz="0" izz="0.01"'),
                                      "link 'l1'", "not positive definite"),
    "inertia breaks the triangle inequality": (mutate('iyy="0.02" iyz="0" izz="0.01"', 'iyy="0.02" iyz="0" izz="0.05"'),
                                               "link 'l1'", "triangle inequality"),
    "merged inertia not physical": (mutate('<link name="tool"/>', '<link name="tool"><inertial>'
                                           '<mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" '
                                           'izz="-1"/></inertial></link>'), "link 'l3' (with fixed link 'tool')",
                                    "inertia tensor"),
    "two inertials": (mutate(L1_INERTIAL, L1_INERTIAL * 2), "link 'l1'", "2 <inertial> elements"),
    "unknown joint type": (mutate(J1, '<joint name="j1" type="hinge">'), "joint 'j1'", "unknown joint type 'hinge'"),
    "joint type missing": (mutate(J1, '<joint name="j1">'), "joint 'j1'", "no type attribute"),
    "joint name missing": (mutate(J1, '<joint type="revolute">'), "joint #1", "no name attribute"),
    "link name missing": (mutate('<link name="base"/>', '<link/>'), "link #1", "no name attribute"),
    "mimic of no joint": (mutate('<axis xyz="0 2 0"/>', '<axis xyz="0 2 0"/><mimic joint="ghost"/>'), "joint 'j2'",
                          "mimics joint 'ghost'"),
    "floating joint": (mutate('<joint name="j2" type="continuous">', '<joint name="j2" type="floating">'),
                       "joint 'j2'", "is a floating joint that does not set the robot's base free"),
    "planar joint": (mutate(J1, '<joint name="j1" type="planar">'), "joint 'j1'",
                     "eombench reads one-coordinate joints and a floating base"),
    "parent link missing": (mutate('<parent link="l1"/>', '<parent link="ghost"/>'), "joint 'j2'",
                            "parent link 'ghost' does not exist"),
    "child link missing": (mutate('<child link="l2"/>', '<child link="ghost"/>'), "joint 'j2'",
                           "child link 'ghost' does not exist"),
    "parent element missing": (mutate('<parent link="l1"/>', ""), "joint 'j2'", "no <parent>"),
    "child of two joints": (mutate('<child link="l3"/>', '<child link="l2"/>'), "link 'l2'",
                            "child of two joints ('j2' and 'j3')"),
    "kinematic loop": (mutate('<parent link="base"/>', '<parent link="l2"/>'), "joint",
                       "kinematic loop 'l1' -> 'l2' -> 'l1'"),
    "joint on itself": (mutate('<parent link="base"/>', '<parent link="l1"/>'), "joint 'j1'",
                        "kinematic loop 'l1' -> 'l1'"),
    "two roots": (TWO_ROOTS, "link 'stray'", "not connected to the tree of link 'base'"),
    "duplicate link": (mutate('<link name="tool"/>', '<link name="l2"/>'), "link 'l2'", "defined twice"),
    "duplicate joint": (mutate('<joint name="j3"', '<joint name="j2"'), "joint 'j2'", "defined twice"),
    "non-numeric xyz": (mutate('<origin xyz="0 0 0.4"', '<origin xyz="0 a 1"'), "joint 'j2'",
                        "'a' is not a number"),
    "too few numbers": (mutate('<origin xyz="0 0 0.4"', '<origin xyz="0 1"'), "joint 'j2'",
                        "has 2 numbers, needs 3"),
    "too many numbers": (mutate('rpy="0.3 0 0"', 'rpy="0.3 0 0 1"'), "joint 'j2'", "has 4 numbers, needs 3"),
    "NaN": (mutate('rpy="0.3 0 0"', 'rpy="0.3 nan 0"'), "joint 'j2'", "'nan' is not a finite number"),
    "inf": (mutate('<mass value="2"/>', '<mass value="inf"/>'), "link 'l1'", "'inf' is not a finite number"),
    "overflow": (mutate('<origin xyz="0 0 0.4"', '<origin xyz="0 0 1e999"'), "joint 'j2'",
                 "'1e999' is not a finite number"),
    "zero axis": (mutate('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'), "joint 'j1'", "no direction"),
    "unknown fixed joint": (VALID, "fixed=", "no joint named 'finger'"),
    "empty text": ("", None, "is empty"),
}


def test_a_link_without_inertial_between_two_joints_is_a_massless_link_of_them():
    """Like the hips of example-robot-data's human model (a ball joint as three revolute joints): no mass, and the
    joint below it moves the mass; a leaf without <inertial> is refused (above)."""
    robot = load_urdf(mutate(L1_INERTIAL, ""))
    assert robot.links[1].name == "l1" and robot.links[1].mass == 0 and robot.dof == 3


@pytest.mark.parametrize("case", REFUSALS)
def test_refusal_names_the_element_and_the_problem(case):
    text, element, what = REFUSALS[case]
    with pytest.raises(ModelError) as caught:
        load_urdf(text, fixed=("finger",) if case == "unknown fixed joint" else ())
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("<string>: ")
    assert caught.value.source == "<string>"
    if element is not None:
        assert f": {element}" in message, message
    assert what in message, message


def test_refusal_names_the_file_and_the_line(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text(REFUSALS["malformed XML"][0])
    with pytest.raises(ModelError, match=rf"^{path}: line {L3_MASS_LINE}: malformed XML: .* at column \d+$"):
        load_urdf(path)
    path.write_text(TWO_ROOTS)
    with pytest.raises(ModelError, match=rf"^{path}: link 'stray': "):
        load_urdf(path)


def test_missing_file_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match=rf"^{tmp_path / 'absent.urdf'}: cannot read the URDF file"):
        load_urdf(tmp_path / "absent.urdf")


def test_inertia_message_names_the_file_and_link_of_a_real_robot(tmp_path):
    text = kuka_iiwa().read_text()
    link = text.index('<link name="lbr_iiwa_link_3">')
    start = text.index('izz="', link)
    broken = tmp_path / "model.urdf"
    broken.write_text(text[:start] + 'izz="100"' + text[text.index("/>", start):])
    with pytest.raises(ModelError, match=rf"^{broken}: link 'lbr_iiwa_link_3': .*triangle inequality"):
        load_urdf(broken)


# ---------------------------------------------------------------------------
# Fuzzing: a mutated URDF gives a valid Robot or a ModelError, nothing else
# ---------------------------------------------------------------------------

JUNK_VALUES = ["", " ", "a", "0 a 1", "nan", "inf", "-inf", "-1", "0", "1e999", "1e-320", "1e308", "1_0",
               "0 0", "1 2 3 4", "0 0 0", "l1", "base", "ghost", "fixed", "floating", "continuous", "prismatic",
               "1,2,3", "0x10", "--1", "1e", ".", "+.5e-3"]
NUMERIC_ATTRIBUTES = {"origin": {"xyz", "rpy"}, "mass": {"value"}, "axis": {"xyz"}, "limit": {"lower", "upper"},
                      "inertia": {"ixx", "ixy", "ixz", "iyy", "iyz", "izz"}}
JOINT_TYPES = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "screw", ""]


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _mutated_urdf(data) -> tuple[str, tuple[str, ...]]:
    root = ET.fromstring(VALID)
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        parent_of = {child: parent for parent in root.iter() for child in parent}
        elements = list(parent_of)
        kind = data.draw(st.sampled_from(["delete element", "delete attribute", "set attribute", "set number",
                                          "set number", "duplicate", "joint type", "swap parent and child",
                                          "mimic"]), label="kind")
        element = data.draw(st.sampled_from(elements), label="element")
        joints = root.findall("joint")
        numeric = [el for el in elements if el.attrib.keys() & NUMERIC_ATTRIBUTES.get(el.tag, set())]
        if kind == "set number" and numeric:
            element = data.draw(st.sampled_from(numeric), label="numeric element")
            key = data.draw(st.sampled_from(sorted(element.attrib.keys() & NUMERIC_ATTRIBUTES[element.tag])))
            negated = " ".join(repr(-float(x)) for x in element.get(key).split() if _is_float(x))
            element.set(key, data.draw(st.sampled_from([*JUNK_VALUES, negated]) | st.floats().map(repr),
                                       label="number"))
        elif kind == "delete element":
            parent_of[element].remove(element)
        elif kind == "duplicate":
            parent_of[element].append(copy.deepcopy(element))
        elif kind in ("delete attribute", "set attribute") and element.attrib:
            key = data.draw(st.sampled_from(sorted(element.attrib)), label="attribute")
            if kind == "delete attribute":
                del element.attrib[key]
            else:
                element.set(key, data.draw(st.sampled_from(JUNK_VALUES) | st.floats().map(repr)
                                           | st.text(max_size=8), label="value"))
        elif kind == "joint type" and joints:
            data.draw(st.sampled_from(joints), label="joint").set("type", data.draw(st.sampled_from(JOINT_TYPES)))
        elif kind == "swap parent and child" and joints:
            joint = data.draw(st.sampled_from(joints), label="joint")
            parent, child = joint.find("parent"), joint.find("child")
            if parent is not None and child is not None:
                parent_link, child_link = parent.get("link"), child.get("link")
                if parent_link is not None and child_link is not None:
                    parent.set("link", child_link)
                    child.set("link", parent_link)
        elif kind == "mimic" and joints:
            ET.SubElement(data.draw(st.sampled_from(joints), label="joint"), "mimic", joint="j1")
    text = ET.tostring(root, encoding="unicode")
    if data.draw(st.sampled_from([False] * 9 + [True]), label="truncate"):
        text = text[:data.draw(st.integers(0, len(text)), label="length")]
    names = [joint.get("name") or "" for joint in root.findall("joint")] + ["finger"]
    fixed = tuple(data.draw(st.lists(st.sampled_from(names), max_size=2), label="fixed"))
    return text, fixed


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_urdf_loads_or_is_refused_with_a_model_error(data):
    text, fixed = _mutated_urdf(data)
    try:
        robot = load_urdf(text, fixed=fixed)
    except ModelError as error:
        assert str(error).startswith("<string>") and "\n" not in str(error)
        return
    assert validate(robot) is robot
    assert robot.dof >= 1
    assert all(math.isfinite(float(x)) for x in robot._scalars())
    assert all(joint.type in (REVOLUTE, PRISMATIC) for joint in robot.joints)
    assert FIXED not in robot.joint_types
