"""Floating bases: the free joint as six one-coordinate joints, read from every format, checked against the
engines' own free joints through ``v = S(q) q̇``."""

import math
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from eombench.benchmarks.engines import get_engine
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.states import random_states
from eombench.benchmarks.harness.verify import failures, verify
from eombench.benchmarks.peers.casadi_peers import Urdf2casadi
from eombench.robots.catalogue import get_robot
from eombench.robots.dh import from_dh
from eombench.robots.export import to_mjcf, to_urdf
from eombench.robots.floating import PITCH_LIMIT, describe_base, make_floating, trunk_pose, velocity_map
from eombench.robots.mjcf import load_mjcf
from eombench.robots.model import FREE_JOINT_PARTS, ModelError
from eombench.robots.urdf import load_urdf

# A floating robot of no catalogue: a trunk with an offset centre of mass and a full inertia, a two-joint leg
# and a one-joint arm on it (a tree), joined to the world by URDF's floating joint.
WALKER = """
<robot name="walker">
  <link name="world"/>
  <joint name="float" type="floating"><parent link="world"/><child link="torso"/></joint>
  <link name="torso"><inertial><origin xyz="0.02 -0.01 0.05" rpy="0.1 0.2 0.3"/><mass value="4.0"/>
    <inertia ixx="0.12" ixy="0.01" ixz="-0.02" iyy="0.15" iyz="0.005" izz="0.09"/></inertial></link>
  <joint name="hip" type="revolute"><parent link="torso"/><child link="thigh"/>
    <origin xyz="0.0 0.1 -0.2" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <link name="thigh"><inertial><origin xyz="0 0 -0.15"/><mass value="1.2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.003"/></inertial></link>
  <joint name="knee" type="prismatic"><parent link="thigh"/><child link="shank"/>
    <origin xyz="0 0 -0.3"/><axis xyz="0 0.6 0.8"/><limit lower="-0.1" upper="0.1" effort="1" velocity="1"/></joint>
  <link name="shank"><inertial><origin xyz="0 0 -0.1"/><mass value="0.7"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/></inertial></link>
  <joint name="shoulder" type="continuous"><parent link="torso"/><child link="arm"/>
    <origin xyz="0.1 -0.1 0.2" rpy="0 0.4 0"/><axis xyz="1 0 0"/></joint>
  <link name="arm"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/></inertial></link>
</robot>
"""


@pytest.fixture(scope="module")
def walker():
    return load_urdf(WALKER)


def test_a_urdf_floating_joint_is_the_free_joint(walker):
    assert walker.floating and walker.base.name == "float"
    assert walker.dof == 6 + 3
    assert [(j.name, j.type, tuple(j.axis)) for j in walker.joints[:6]] == [
        (f"float_{part}", kind, axis) for part, kind, axis in FREE_JOINT_PARTS]
    assert walker.links[walker.base.trunk].name == "torso"
    assert all(walker.links[k].mass == 0 for k in range(1, 6))
    assert walker.joints[4].lower == -PITCH_LIMIT and walker.joints[4].upper == PITCH_LIMIT


def test_the_methods_on_a_floating_file_of_no_catalogue_agree_with_pinocchio_and_mujoco(walker):
    report = verify(walker, ["newton_euler", "crba", "kane"], states=4, exact_states=2, timeout=600)
    assert failures(report) == [], "\n".join(failures(report))
    assert report["ok"] is True
    assert {(e["method"], e["engine"]) for e in report["engines"]} == {
        (m, e) for m in ("newton_euler", "crba", "kane") for e in ("pinocchio", "mujoco")}
    assert all(e["max_rel"][key] <= 1e-9 for e in report["engines"] for key in ("M", "h", "g"))
    assert report["base"].startswith("floating base: free joint 'float'")


def test_pinocchio_mujoco_and_drake_agree_through_their_own_free_joints(walker):
    engines = [get_engine(name)(walker) for name in ("pinocchio", "mujoco", "drake")]
    for q, qd, _ in random_states(walker, 5, seed=3):
        results = [engine.evaluate(q, qd) for engine in engines]
        for other in results[1:]:
            for quantity in ("M", "h", "g"):
                assert relative_difference(getattr(results[0], quantity), getattr(other, quantity)) <= 1e-12


def test_pinocchio_inverse_dynamics_is_m_qdd_plus_h_plus_g_in_the_euler_coordinates(walker):
    pinocchio = get_engine("pinocchio")(walker)
    for q, qd, qdd in random_states(walker, 3, seed=1):
        r = pinocchio.evaluate(q, qd)
        assert relative_difference(pinocchio.inverse_dynamics(q, qd, qdd), r.M @ qdd + r.h + r.g) <= 1e-12


def test_the_velocity_map_is_the_derivative_of_the_trunk_pose():
    """ω from finite differences of R(q(t)) along q̇, v from those of p; S q̇ must match both frames' forms,
    and Ṡ q̇ the difference of S q̇ along the path."""
    rng = np.random.default_rng(5)
    q, qd = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    h = 1e-6
    (p0, R0), (p1, R1) = trunk_pose(q - h * qd), trunk_pose(q + h * qd)
    _, R = trunk_pose(q)
    Rdot = (R1 - R0) / (2 * h)
    skew_world, skew_body = Rdot @ R.T, R.T @ Rdot
    omega_world = np.array([skew_world[2, 1], skew_world[0, 2], skew_world[1, 0]])
    omega_body = np.array([skew_body[2, 1], skew_body[0, 2], skew_body[1, 0]])
    pdot = (p1 - p0) / (2 * h)
    for linear, angular, expected in (("world", "world", np.r_[pdot, omega_world]),
                                      ("body", "body", np.r_[R.T @ pdot, omega_body]),
                                      ("world", "body", np.r_[pdot, omega_body])):
        S, dS = velocity_map(q, qd, linear=linear, angular=angular)
        assert np.allclose(S @ qd, expected, atol=1e-8)
        S0, _ = velocity_map(q - h * qd, qd, linear=linear, angular=angular)
        S1, _ = velocity_map(q + h * qd, qd, linear=linear, angular=angular)
        assert np.allclose(dS @ qd, (S1 - S0) @ qd / (2 * h), atol=1e-7)


def test_states_keep_the_pitch_away_from_its_singularity(walker):
    pitches = [q[4] for q, _, _ in random_states(walker, 200, seed=0)]
    assert max(abs(p) for p in pitches) <= PITCH_LIMIT < math.pi / 2


def test_the_exporters_write_the_format_s_own_free_joint_and_read_it_back(walker):
    urdf = to_urdf(walker)
    assert '<joint name="float" type="floating">' in urdf
    back = load_urdf(urdf)
    assert back.floating and back.base == walker.base
    assert [(j.name, j.type, j.parent) for j in back.joints] == [(j.name, j.type, j.parent) for j in walker.joints]
    for a, b in zip(back.joints, walker.joints):              # the placements, through rpy and back
        assert np.allclose(np.array(a.origin_rotation, dtype=float), np.array(b.origin_rotation, dtype=float),
                           atol=1e-15)
    mjcf = to_mjcf(walker)
    assert '<freejoint name="float" />' in mjcf and "float_x" not in mjcf
    assert "world" not in to_urdf(walker, world=False)


def test_any_robot_is_set_free_by_the_spec_suffix():
    fixed, free = get_robot("panda"), get_robot("panda+floating")
    assert not fixed.floating and free.floating
    assert free.dof == fixed.dof + 6 and free.links[6].name == fixed.links[0].name
    assert [j.name for j in free.joints[6:]] == [j.name for j in fixed.joints]


def test_a_dh_table_floats_with_base_floating():
    rows = [{"type": "R", "a": 1, "alpha": 0, "d": 0, "theta": 0, "mass": 2, "com": [-0.5, 0, 0],
             "inertia": [0.01, 0.2, 0.2, 0, 0, 0]}]
    robot = from_dh(rows, name="free_bar", base="floating",
                    trunk={"mass": 10, "com": [0, 0, 0], "inertia": [1, 1, 1, 0, 0, 0]})
    assert robot.floating and robot.dof == 7 and robot.links[6].mass == 10
    assert robot.dh is None
    with pytest.raises(ModelError, match="trunk: {mass, com, inertia}"):
        from_dh(rows, name="free_bar", base="floating")
    with pytest.raises(ModelError, match="is not one of fixed, floating"):
        from_dh(rows, name="free_bar", base="hovering")


@pytest.mark.parametrize("spec", ["space_manipulator", "iris"])
def test_the_catalogue_s_free_flyers_agree_with_the_engines(spec):
    robot = get_robot(spec)
    assert robot.floating
    pinocchio, mujoco = get_engine("pinocchio")(robot), get_engine("mujoco")(robot)
    for q, qd, _ in random_states(robot, 3, seed=2):
        a, b = pinocchio.evaluate(q, qd), mujoco.evaluate(q, qd)
        assert max(relative_difference(a.M, b.M), relative_difference(a.h, b.h)) <= 1e-12
    if spec == "space_manipulator":                       # no gravity in orbit
        assert np.all(pinocchio.gravity_term(q) == 0)


def test_refusals_are_one_line_and_say_what_to_do():
    elsewhere = WALKER.replace('<joint name="shoulder" type="continuous">', '<joint name="shoulder" type="floating">')
    with pytest.raises(ModelError, match="does not set the robot's base free.*remove it, or pass it in fixed="):
        load_urdf(elsewhere)
    with pytest.raises(ModelError, match="would be the floating trunk.*mass 0"):
        get_robot("iiwa+floating")                     # the iiwa's base link has no mass in its file
    with pytest.raises(ModelError, match="already floating"):
        make_floating(load_urdf(WALKER))
    assert "\n" not in str(pytest.raises(ModelError, load_urdf, elsewhere).value)


def test_a_peer_that_forms_fixed_bases_only_is_not_applicable(walker):
    assert "base floats" in Urdf2casadi().applicable(walker, "tau")


HUMANOID = Path(pybullet_data.getDataPath()) / "mjcf" / "humanoid.xml"
"""MuJoCo's classic humanoid: two or three hinges in a body, anchors off the body origin."""


@pytest.mark.parametrize("free", [False, True])
def test_a_body_of_several_joints_is_exported_as_one_mujoco_body_and_mujoco_agrees(free):
    xml = HUMANOID.read_text()
    if free:
        xml = xml.replace("<body name='torso' pos='0 0 1.4'>", "<body name='torso' pos='0 0 1.4'><freejoint/>")
    robot = load_mjcf(xml)
    assert any(link.mass == 0 for link in robot.links[7 if free else 1:])      # massless links between joints
    exported = to_mjcf(robot)
    assert exported.count("<body ") == sum(1 for link in robot.links[1:] if link.mass != 0)
    back = load_mjcf(exported)
    assert [j.name for j in back.joints] == [j.name for j in robot.joints]
    pinocchio, mujoco = get_engine("pinocchio")(robot), get_engine("mujoco")(robot)
    again = get_engine("pinocchio")(back)
    for q, qd, _ in random_states(robot, 3, seed=4):
        a, b, c = pinocchio.evaluate(q, qd), mujoco.evaluate(q, qd), again.evaluate(q, qd)
        for other in (b, c):
            assert max(relative_difference(a.M, other.M), relative_difference(a.h, other.h),
                       relative_difference(a.g, other.g)) <= 1e-12


STANDING = """
<mujoco model="standing">
  <worldbody>
    <body name="trunk" pos="0 0 1">
      <freejoint name="float"/>
      <inertial pos="0.02 -0.01 0.05" quat="0.8 0.2 -0.1 0.4" mass="4" diaginertia="0.3 0.2 0.15"/>
      <body name="thigh" pos="0 0.1 -0.1"><joint name="hip" axis="0 1 0" pos="0 0 0.05"/>
        <inertial pos="0 0 -0.2" mass="1" diaginertia="0.02 0.02 0.005"/>
        <body name="shin" pos="0 0 -0.4"><joint name="knee" axis="0 1 0.2"/>
          <inertial pos="0 0 -0.2" mass="0.8" diaginertia="0.015 0.015 0.004"/></body></body>
      <body name="arm" pos="0 -0.1 0.2"><joint name="shoulder" axis="1 0 0"/>
        <inertial pos="0 0 -0.2" mass="0.5" diaginertia="0.01 0.01 0.002"/></body>
    </body>
  </worldbody>
  <equality><weld name="foot" body1="shin" body2="world"/></equality>
</mujoco>"""


def test_a_floating_robot_standing_on_a_welded_foot_is_form_10_40_and_agrees_with_pinocchio():
    robot = load_mjcf(STANDING)
    assert robot.floating and robot.dof == 9 and robot.mobility == 3
    report = verify(robot, ["newton_euler", "crba"], states=3, exact_states=2, timeout=600)
    assert failures(report) == [], "\n".join(failures(report))
    constrained = report["constrained"]
    pinocchio = [row for row in constrained["engines"] if row["engine"] == "pinocchio"]
    assert {row["method"] for row in pinocchio} == {"newton_euler", "crba"}
    assert all(row["status"] == "ok" and row["ok"] and row["qdd"] <= 1e-9 and row["lam"] <= 1e-9 for row in pinocchio)
    assert report["ok"] is True and constrained["ok"] is True


URDF_ROOT_ON_WORLD = """<robot name="welded"><link name="world"/>
  <link name="arm"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
  </inertial></link>
  <joint name="weld" type="fixed"><parent link="world"/><child link="arm"/></joint>
  <link name="fore"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
  </inertial></link>
  <joint name="hinge" type="continuous"><parent link="arm"/><child link="fore"/><axis xyz="0 0 1"/></joint>
</robot>"""


@pytest.mark.parametrize("spec, line", [
    ("ur5", ""),                                    # its file welds base_link to a world link
    ("scara", ""), ("planar_2r", ""), ("chain:3", ""), ("delta", ""),   # a DH table, a chain, an MJCF file
    ("iiwa", "fixed base: the file leaves its root link 'lbr_iiwa_link_0' unattached, read here as welded to the "
             "world (append '+floating' to the robot to set it free)"),
    ("solo12", "floating base: free joint 'root_joint' moves 'base_link'"),
])
def test_the_fixed_base_line_is_only_for_a_file_that_leaves_its_root_unattached(spec, line):
    """Every fixed-base arm printed "fixed base: link 'world' is welded to the world (append '+floating' …)", a line
    meant for files (most legged robots') that leave the root unattached; it is printed for those alone."""
    text = describe_base(get_robot(spec))
    assert text.startswith(line) if line else text == ""


def test_a_urdf_that_welds_its_root_to_world_gets_no_fixed_base_line(tmp_path):
    welded = tmp_path / "welded.urdf"
    welded.write_text(URDF_ROOT_ON_WORLD)
    assert describe_base(get_robot(str(welded))) == ""
    loose = tmp_path / "loose.urdf"
    loose.write_text(URDF_ROOT_ON_WORLD.replace('<link name="world"/>', "").replace(
        '<joint name="weld" type="fixed"><parent link="world"/><child link="arm"/></joint>', ""))
    assert describe_base(get_robot(str(loose))).startswith("fixed base: the file leaves its root link 'arm'")
