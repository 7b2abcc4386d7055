"""MJCF bodies with several joints, and free joints: :func:`~eombench.robots.mjcf.load_mjcf` against MuJoCo.

Each loaded robot is checked against MuJoCo itself on the original file: ``M(q)``, ``C(q, q̇) q̇`` and ``g(q)``
of the robot (through Pinocchio, which reads its exported URDF) must equal MuJoCo's ``mj_fullM`` and
``qfrc_bias`` (gravity off, and at rest) at random states, with ``q`` = MuJoCo's ``qpos`` joint for joint.
A floating robot's six free-joint coordinates are brought to MuJoCo's free joint (position and quaternion,
world linear and body angular velocity) by :func:`~eombench.robots.floating.velocity_map`:
``M = Sᵀ M_mj S``, ``C q̇ = Sᵀ (M_mj Ṡ q̇ + C_mj v)``, ``g = Sᵀ g_mj``.  The humanoid's joints carry armature,
which the loader reads and Pinocchio's model carries (``model.armature``), so ``M`` holds it on both sides; its
damping is a passive force, apart from ``C q̇`` on both sides too (``tests/test_joint_dynamics.py`` compares it).
"""

from __future__ import annotations

import copy
from pathlib import Path

import mujoco
import numpy as np
import pybullet_data
import pytest

from eombench.benchmarks.engines import get_engine
from eombench.robots.assembly import ConstraintNumerics
from eombench.robots.constraints import LoopClosure
from eombench.robots.floating import DEFAULT_NAME, FREE_RANGES, quaternion_wxyz, trunk_pose, velocity_map
from eombench.robots.mjcf import load_mjcf
from eombench.robots.model import IDENTITY3, PRISMATIC, REVOLUTE, ZERO3, ModelError, Robot

RELATIVE = 1e-9
"""Largest difference from MuJoCo, relative to the largest entry of MuJoCo's term."""

HUMANOID = Path(pybullet_data.getDataPath()) / "mjcf" / "humanoid.xml"
"""MuJoCo's classic humanoid as pybullet_data ships it: two or three hinges in a body, anchors off the body
origin, axes such as ``2 1 1``; its torso is welded to the world (MuJoCo's own file has a free joint there)."""


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def _mujoco(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


def _qpos(robot: Robot, q) -> np.ndarray:
    """MuJoCo's ``qpos`` of the robot's ``q``: a free joint's position and quaternion ``(w, x, y, z)`` of the
    trunk's pose, then the joints as they are."""
    if not robot.floating:
        return np.asarray(q, dtype=float)
    position, rotation = trunk_pose(q)
    return np.concatenate([position, quaternion_wxyz(rotation), q[6:]])


def _mujoco_terms(robot: Robot, model: mujoco.MjModel, q, qd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M``, ``C q̇`` and ``g`` of MuJoCo's ``model`` at the robot's ``(q, q̇)``, in the robot's coordinates."""
    n = robot.dof
    T, dT = np.eye(n), np.zeros((n, n))
    if robot.floating:            # MuJoCo's free joint: linear velocity in the world's axes, angular in the body's
        T[:6, :6], dT[:6, :6] = velocity_map(q, qd, linear="world", angular="body")
    qpos = _qpos(robot, q)
    without_gravity = copy.copy(model)
    without_gravity.opt.gravity[:] = 0.0
    data, moving = mujoco.MjData(model), mujoco.MjData(without_gravity)
    data.qpos[:] = moving.qpos[:] = qpos
    moving.qvel[:] = T @ qd
    mujoco.mj_forward(model, data)
    mujoco.mj_forward(without_gravity, moving)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return T.T @ M @ T, T.T @ (M @ dT @ qd + moving.qfrc_bias), T.T @ data.qfrc_bias


def _states(robot: Robot, count: int, seed: int = 0):
    """Random ``(q, q̇)``: a free joint's six within their sampling ranges (pitch away from ±π/2)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-1.5, 1.5, robot.dof)
        if robot.floating:
            q[:6] = [rng.uniform(low, high) for low, high in FREE_RANGES]
        yield q, rng.uniform(-2.0, 2.0, robot.dof)


def _assert_same_dynamics(robot: Robot, model: mujoco.MjModel, states: int = 3) -> None:
    """``M``, ``C q̇``, ``g`` of the robot (Pinocchio on its URDF) equal MuJoCo's on the original file."""
    free = [robot.base.name] if robot.floating else []
    names = free + [joint.name for joint in robot.joints[len(free) * 6:]]
    assert [model.joint(j).name for j in range(model.njnt)] == names          # q is qpos, joint for joint
    with get_engine("pinocchio")(robot) as engine:
        for q, qd in _states(robot, states):
            ours = engine.evaluate(q, qd)
            for term, theirs, what in zip((ours.M, ours.h, ours.g), _mujoco_terms(robot, model, q, qd),
                                          ("M", "C qd", "g")):
                difference = np.abs(term - theirs).max() / np.abs(theirs).max()
                assert difference <= RELATIVE, f"{what}: relative difference {difference:.3g}"


def _assert_rows_match_mujoco(robot: Robot, model: mujoco.MjModel, states: int = 3) -> None:
    """Every loop closure's three rows ``r_P1 − r_P2`` equal MuJoCo's ``efc_pos`` of its connect, at random
    states (not on the constraint manifold: the rows as functions of ``q``)."""
    assert all(isinstance(c, LoopClosure) for c in robot.constraints) and model.neq == len(robot.constraints)
    rows = ConstraintNumerics(robot, all_rows=True)
    for q, _ in _states(robot, states, seed=1):
        data = mujoco.MjData(model)
        data.qpos[:] = _qpos(robot, q)
        mujoco.mj_forward(model, data)
        equality = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        np.testing.assert_allclose(rows.f(q), data.efc_pos[equality], rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------
# Several joints in one body
# ---------------------------------------------------------------------------

SEVERAL_JOINTS = """
<mujoco model="several">
  <option gravity="0.3 -0.2 -9.81"/>
  <worldbody>
    <body name="base" pos="0.1 0.2 0.3" quat="0.9 0.1 0.3 -0.2">
      <joint name="h1" type="hinge" axis="0 0 1" pos="0.05 0 0.1" ref="0.3"/>
      <joint name="h2" type="hinge" axis="0 1 0.4" pos="0 0.07 -0.02" ref="-0.5"/>
      <joint name="s1" type="slide" axis="1 0.2 0" ref="0.15"/>
      <joint name="h3" type="hinge" axis="1 0 0.3" pos="-0.03 0.02 0.04" ref="1.1"/>
      <inertial pos="0.02 -0.01 -0.2" quat="0.8 0.2 -0.1 0.4" mass="1.5" diaginertia="0.03 0.02 0.015"/>
      <body name="arm" pos="0 0.05 -0.4" euler="0.2 0.1 -0.3">
        <joint name="s2" type="slide" axis="0 0.3 1" ref="-0.1"/>
        <joint name="h4" type="hinge" axis="0 1 0" pos="0.1 0 0.05" ref="0.2"/>
        <inertial pos="0.1 0.03 -0.15" mass="0.7" fullinertia="0.02 0.03 0.025 0.001 -0.002 0.003"/>
      </body>
    </body>
  </worldbody>{equality}
</mujoco>"""


def test_a_body_with_several_joints_is_a_chain_of_massless_links_ending_in_the_body():
    robot = load_mjcf(SEVERAL_JOINTS.format(equality=""))
    assert [link.name for link in robot.links] == ["world", "base__h1", "base__h2", "base__s1", "base", "arm__s2",
                                                   "arm"]
    assert [joint.name for joint in robot.joints] == ["h1", "h2", "s1", "h3", "s2", "h4"]
    assert robot.joint_types == (REVOLUTE, REVOLUTE, PRISMATIC, REVOLUTE, PRISMATIC, REVOLUTE)
    assert robot.is_serial and not robot.floating
    for massless in (1, 2, 3, 5):                 # exactly zero: validate takes them as joint-frame links
        assert robot.links[massless].mass == 0 and robot.links[massless].inertia == ((0, 0, 0),) * 3
    assert (robot.links[4].mass, robot.links[6].mass) == (1.5, 0.7)
    # a joint after the first starts from the previous link's frame: Tr(−o_{k−1}) · Tr(o_k) or · Tr(−ref · axis)
    slide_axis = np.array([1.0, 0.2, 0.0]) / np.hypot(1.0, 0.2)
    np.testing.assert_allclose(robot.joints[2].origin_xyz, np.array([0.0, -0.07, 0.02]) - 0.15 * slide_axis, rtol=0,
                               atol=1e-15)                                                          # s1 after h2
    np.testing.assert_allclose(robot.joints[3].origin_xyz, (-0.03, 0.02, 0.04), rtol=0, atol=1e-15)  # h3 after s1
    assert robot.joints[2].origin_rotation == IDENTITY3
    np.testing.assert_allclose(robot.links[4].com, (0.05, -0.03, -0.24), rtol=0, atol=1e-15)         # ipos − jnt_pos


def test_several_joints_in_one_body_give_mujocos_own_dynamics():
    xml = SEVERAL_JOINTS.format(equality="")
    _assert_same_dynamics(load_mjcf(xml), _mujoco(xml), states=4)


def test_anchors_on_a_body_with_several_joints_are_in_its_last_link():
    xml = SEVERAL_JOINTS.format(equality="""
  <equality><connect name="pin" body1="base" body2="world" anchor="0.1 -0.05 -0.3"/></equality>""")
    robot = load_mjcf(xml)
    (pin,) = robot.constraints
    assert (pin.body1, pin.body2) == (4, 0) and robot.mobility == robot.dof - 3
    _assert_rows_match_mujoco(robot, _mujoco(xml))
    _assert_same_dynamics(robot, _mujoco(xml), states=2)


def test_mujocos_humanoid_with_two_or_three_hinges_per_body_loads_and_gives_mujocos_dynamics():
    xml = HUMANOID.read_text()
    robot = load_mjcf(HUMANOID)
    assert robot.name == "humanoid" and robot.dof == 21 and not robot.floating
    names = [link.name for link in robot.links]
    assert names[1:4] == ["lwaist__abdomen_z", "lwaist", "pelvis"]
    assert {"right_thigh__right_hip_x", "right_thigh__right_hip_z", "right_thigh"} <= set(names)
    _assert_same_dynamics(robot, _mujoco(xml))


def test_mujocos_humanoid_with_its_free_joint_is_a_floating_robot_with_mujocos_dynamics():
    xml = HUMANOID.read_text().replace("<body name='torso' pos='0 0 1.4'>",
                                       "<body name='torso' pos='0 0 1.4'><freejoint name='root'/>")
    robot = load_mjcf(xml)
    assert robot.floating and robot.base.name == "root" and robot.dof == 6 + 21
    assert robot.links[robot.base.trunk].name == "torso"
    _assert_same_dynamics(robot, _mujoco(xml))


# ---------------------------------------------------------------------------
# Free joints
# ---------------------------------------------------------------------------

BIPED = """
<mujoco model="biped">
  <option gravity="0.3 -0.2 -9.81"/>
  <worldbody>
    <body name="trunk" pos="0.4 -0.2 1.1" quat="0.9 0.1 0.3 -0.2">
      {free}
      <inertial pos="0.02 -0.01 0.05" quat="0.8 0.2 -0.1 0.4" mass="4" diaginertia="0.3 0.2 0.15"/>
      <body name="left" pos="0 0.1 -0.1" euler="0.1 0 0.2">
        <joint name="left_hip" type="hinge" axis="0 1 0" pos="0 0 0.05" ref="0.2"/>
        <inertial pos="0 0 -0.2" mass="1" diaginertia="0.02 0.02 0.005"/>
        <body name="left_shin" pos="0 0 -0.4">
          <joint name="left_knee" type="hinge" axis="0 1 0.2" pos="0 0.01 0.03"/>
          <inertial pos="0 0 -0.2" mass="0.8" diaginertia="0.015 0.015 0.004"/>
        </body>
      </body>
      <body name="right" pos="0 -0.1 -0.1">
        <joint name="right_hip" type="hinge" axis="0 1 0" pos="0 0 0.05"/>
        <joint name="right_leg" type="slide" axis="0 0 1" ref="0.05"/>
        <inertial pos="0 0 -0.2" mass="1" diaginertia="0.02 0.02 0.005"/>
      </body>
    </body>{more}
  </worldbody>{equality}
</mujoco>"""


def _biped(free: str = '<freejoint name="float"/>', more: str = "", equality: str = "") -> str:
    return BIPED.format(free=free, more=more, equality=equality)


def test_a_freejoint_trunk_with_two_legs_is_a_floating_robot():
    robot = load_mjcf(_biped())
    assert robot.floating and robot.base.name == "float" and robot.dof == 6 + 4
    assert [joint.name for joint in robot.joints] == ["float_x", "float_y", "float_z", "float_yaw", "float_pitch",
                                                      "float_roll", "left_hip", "left_knee", "right_hip", "right_leg"]
    assert [link.name for link in robot.links[6:]] == ["trunk", "left", "left_shin", "right__right_hip", "right"]
    trunk = robot.links[6]
    assert trunk.mass == 4.0 and trunk.com == (0.02, -0.01, 0.05)
    # the trunk's pos/quat are MuJoCo's initial pose only: the free joint is the trunk's body frame itself
    assert all((j.origin_rotation, j.origin_xyz) == (IDENTITY3, ZERO3) for j in robot.joints[:6])
    assert robot.joints[6].parent == robot.joints[8].parent == 6
    np.testing.assert_allclose(robot.joints[8].origin_xyz, (0.0, -0.1, -0.05), rtol=0, atol=1e-15)


@pytest.mark.parametrize("free, name", [("<freejoint/>", DEFAULT_NAME), ('<joint name="root" type="free"/>', "root")])
def test_an_unnamed_freejoint_and_a_joint_of_type_free(free, name):
    robot = load_mjcf(_biped(free=free))
    assert robot.floating and robot.base.name == name and robot.joints[0].name == f"{name}_x"


def test_a_floating_robot_gives_mujocos_own_dynamics_through_the_velocity_map():
    xml = _biped()
    _assert_same_dynamics(load_mjcf(xml), _mujoco(xml), states=4)


def test_constraints_on_a_floating_robot_keep_the_world_on_the_world_and_the_trunk_on_the_trunk():
    xml = _biped(equality="""
  <equality>
    <connect name="foot" body1="left_shin" body2="world" anchor="0 0 -0.4"/>
    <connect name="hip" body1="trunk" body2="world" anchor="0.05 0 -0.1"/>
  </equality>""")
    robot = load_mjcf(xml)
    foot, hip = robot.constraints
    assert (foot.body1, foot.body2) == (8, 0) and (hip.body1, hip.body2) == (6, 0)
    _assert_rows_match_mujoco(robot, _mujoco(xml))
    # MuJoCo's body anchors close at qpos0: the assembly stays there, the trunk at the file's pos and quat
    position, rotation = trunk_pose(robot.assembly)
    np.testing.assert_allclose(position, (0.4, -0.2, 1.1), rtol=0, atol=1e-9)
    np.testing.assert_allclose(quaternion_wxyz(rotation), np.array([0.9, 0.1, 0.3, -0.2]) / np.sqrt(0.95), rtol=0,
                               atol=1e-9)


# ---------------------------------------------------------------------------
# Refusals: one line naming the file and the element, and what to do
# ---------------------------------------------------------------------------

SECOND_BODY = """
    <body name="{name}" pos="1 0 0">{joint}<inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/></body>"""


@pytest.mark.parametrize("xml, element, what", [
    (_biped(more=SECOND_BODY.format(name="ball", joint='<freejoint name="spin"/>')), "joint 'spin'",
     "is a second free joint, next to the floating body 'trunk' (free joint 'float'); a floating robot has one "
     "trunk: keep one free joint"),
    (_biped(more=SECOND_BODY.format(name="pillar", joint="")), "body 'pillar'",
     "is a second body on the world, next to the floating body 'trunk' (free joint 'float'); a floating robot has "
     "one trunk and nothing else: move a static body's geoms and sites into <worldbody>"),
    (_biped(more=SECOND_BODY.format(name="arm", joint='<joint name="swing"/>')), "body 'arm'",
     "load another robot from a file of its own"),
    (_biped(free='<joint name="shoulder" type="ball"/>'), "joint 'shoulder'",
     "is a ball joint; eombench needs one coordinate per joint: write it as three hinge joints"),
    (_biped(free='<freejoint name="float"/><joint name="tilt"/>'), None,
     "a free joint takes all six: put the body's other joints in a child body"),
    (_biped(free="").replace('<joint name="left_knee" type="hinge" axis="0 1 0.2" pos="0 0.01 0.03"/>',
                             '<freejoint name="inner"/>'), None,
     "free joint can only be used on top level"),
])
def test_what_a_floating_robot_cannot_be_is_refused_in_one_line(xml, element, what):
    with pytest.raises(ModelError) as info:
        load_mjcf(xml)
    message = str(info.value)
    assert "\n" not in message and message.startswith("<string>: ") and what in message
    if element:
        assert message.startswith(f"<string>: {element}: ")
