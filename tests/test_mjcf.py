"""MJCF in and out: :func:`~eombench.robots.mjcf.load_mjcf`, the constraints of
:func:`~eombench.robots.export.to_mjcf`, URDF ``<mimic>`` couplings, and the catalogue's
closed chains ``delta`` and ``panda_fingers``.

The loader is checked against MuJoCo itself on the original file: the mass matrix and
``qfrc_bias`` of the loaded robot (through the ``mujoco`` reference engine, i.e. through
``to_mjcf``) must equal ``mj_forward``'s on the file as written, with ``q`` = ``qpos``
joint for joint; and every equality's rows must equal MuJoCo's own ``efc_pos`` (connect,
weld positions, joint couplings) or describe the same frames (weld orientations) at
random states.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
import sympy as sp
from handmade_robots import random_tree

from eombench.benchmarks.engines import get_engine
from eombench.robots import assembly as C
from eombench.robots.assembly import prepare
from eombench.robots.catalogue import DATA, example_robot_data, get_robot
from eombench.robots.constraints import JointCoupling, LoopClosure, Weld
from eombench.robots.export import to_mjcf, to_urdf
from eombench.robots.mjcf import absolute_polynomial, load_mjcf
from eombench.robots.model import PRISMATIC, REVOLUTE, Joint, Link, ModelError, Robot, rotation_rpy, validate
from eombench.robots.urdf import load_urdf

TOL = 1e-12


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def _mujoco_terms(model, q, qd, *, passive: bool = False):
    """``M`` and ``qfrc_bias`` of MuJoCo's own model at ``qpos = q``, ``qvel = qd`` (with ``passive``,
    ``qfrc_bias − qfrc_passive``: the joints' damping moved to the left, as eombench's ``h + g`` has it)."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, qd
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M, data.qfrc_bias - data.qfrc_passive if passive else data.qfrc_bias.copy()


def _assert_same_dynamics(robot: Robot, model, states: int = 3, seed: int = 0) -> None:
    """The loaded robot's engine terms equal MuJoCo's on the original model, joints mapped by name."""
    order = [model.joint(j.name).qposadr[0] for j in robot.joints]
    assert sorted(order) == list(range(model.nq)) and model.nq == model.nv == robot.dof
    rng = np.random.default_rng(seed)
    with get_engine("mujoco")(robot) as engine:
        for _ in range(states):
            q, qd = rng.uniform(-1.2, 1.2, robot.dof), rng.uniform(-2, 2, robot.dof)
            mj_q, mj_qd = np.empty(robot.dof), np.empty(robot.dof)
            mj_q[order], mj_qd[order] = q, qd
            M, bias = _mujoco_terms(model, mj_q, mj_qd)
            ours = engine.evaluate(q, qd)
            scale = max(1.0, np.abs(M).max())
            np.testing.assert_allclose(ours.M, M[np.ix_(order, order)], rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(ours.h + ours.g, bias[order], rtol=0, atol=1e-11 * max(1.0, np.abs(bias).max()))


def _placements(robot: Robot):
    """World rotation and origin of every link frame at ``q``, as float arrays (URDF semantics, in numpy)."""
    def rotation(axis, angle):
        k = np.asarray(axis, dtype=float)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K

    def frames(q):
        out = [(np.eye(3), np.zeros(3))] + [None] * robot.dof
        for k, j in enumerate(robot.joints):
            R, p = out[j.parent]
            R0, p0 = np.asarray(j.origin_rotation, dtype=float), np.asarray(j.origin_xyz, dtype=float)
            if j.is_revolute:
                out[j.child] = (R @ R0 @ rotation(j.axis, q[k]), p + R @ p0)
            else:
                out[j.child] = (R @ R0, p + R @ (p0 + R0 @ np.asarray(j.axis, dtype=float) * q[k]))
        return out

    return frames


def _equality_rows(model, q) -> dict[int, np.ndarray]:
    """MuJoCo's ``efc_pos`` of each equality at ``qpos = q``."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    rows: dict[int, list] = {}
    for i in range(data.nefc):
        if data.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY:
            rows.setdefault(int(data.efc_id[i]), []).append(data.efc_pos[i])
    return {k: np.array(v) for k, v in rows.items()}


def _orientation_error(F1, F2) -> np.ndarray:
    """MuJoCo's weld orientation rows for world frames ``F1`` (obj 1) and ``F2`` (obj 2): the vector part of
    ``q2⁻¹ q1`` (up to sign)."""
    q1, q2, inverse, error = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
    mujoco.mju_mat2Quat(q1, np.ascontiguousarray(F1).ravel())
    mujoco.mju_mat2Quat(q2, np.ascontiguousarray(F2).ravel())
    mujoco.mju_negQuat(inverse, q2)
    mujoco.mju_mulQuat(error, inverse, q1)
    return error[1:]


def _assert_constraints_match_mujoco(robot: Robot, model, states: int = 3, seed: int = 1) -> None:
    """Every constraint of ``robot`` is MuJoCo's active equality of the same rank, row for row, at random states
    (weld orientation rows up to their common sign: MuJoCo's error quaternion is not sign-normalized)."""
    active = [i for i in range(model.neq) if model.eq_active0[i]]
    assert len(active) == len(robot.constraints)
    placements = _placements(robot)
    rng = np.random.default_rng(seed)
    order = [model.joint(j.name).qposadr[0] for j in robot.joints]
    for _ in range(states):
        q = rng.uniform(-1.0, 1.0, robot.dof)
        mj_q = np.empty(robot.dof)
        mj_q[order] = q
        mj_rows, frames = _equality_rows(model, mj_q), placements(q)
        for eq, c in zip(active, robot.constraints):
            rows = mj_rows[eq]
            if isinstance(c, JointCoupling):
                ours = q[c.joint] - sum(a * q[c.leader] ** k for k, a in enumerate(c.coefficients))
                assert abs(ours - rows[0]) < TOL, c.name
                continue
            (R1, p1), (R2, p2) = frames[c.body1], frames[c.body2]
            np.testing.assert_allclose((p1 + R1 @ c.point1) - (p2 + R2 @ c.point2), rows[:3], rtol=0, atol=TOL,
                                       err_msg=c.name)
            if isinstance(c, Weld):
                error = _orientation_error(R1 @ np.array(c.rotation1), R2 @ np.array(c.rotation2))
                sign = 1.0 if np.abs(error - rows[3:]).max() <= np.abs(error + rows[3:]).max() else -1.0
                np.testing.assert_allclose(sign * error, rows[3:], rtol=0, atol=TOL, err_msg=c.name)


def _assert_same_robot(a: Robot, b: Robot, tol: float = TOL) -> None:
    """Same moving links, joints (limits aside: to_mjcf writes none) and constraints within ``tol``."""
    num = lambda v: np.asarray(v, dtype=float)  # noqa: E731
    assert len(a.links) == len(b.links) and a.dof == b.dof
    for x, y in zip(a.links[1:], b.links[1:]):
        assert x.name == y.name
        for u, v in ((x.mass, y.mass), (x.com, y.com), (x.inertia, y.inertia)):
            np.testing.assert_allclose(num(u), num(v), rtol=0, atol=tol)
    for x, y in zip(a.joints, b.joints):
        assert (x.name, x.type, x.parent, x.child) == (y.name, y.type, y.parent, y.child)
        for u, v in ((x.axis, y.axis), (x.origin_xyz, y.origin_xyz), (x.origin_rotation, y.origin_rotation)):
            np.testing.assert_allclose(num(u), num(v), rtol=0, atol=tol)
    np.testing.assert_allclose(num(a.gravity), num(b.gravity), rtol=0, atol=tol)
    assert len(a.constraints) == len(b.constraints)
    for x, y in zip(a.constraints, b.constraints):
        assert (type(x), x.name, x.rows) == (type(y), y.name, y.rows)
        if isinstance(x, JointCoupling):
            assert (x.joint, x.leader) == (y.joint, y.leader)
            n = max(len(x.coefficients), len(y.coefficients))
            pad = lambda c: list(c) + [0.0] * (n - len(c))  # noqa: E731
            np.testing.assert_allclose(num(pad(x.coefficients)), num(pad(y.coefficients)), rtol=0, atol=tol)
        else:
            assert (x.body1, x.body2) == (y.body1, y.body2)
            np.testing.assert_allclose(num(x.point1), num(y.point1), rtol=0, atol=tol)
            np.testing.assert_allclose(num(x.point2), num(y.point2), rtol=0, atol=tol)
            if isinstance(x, Weld):
                np.testing.assert_allclose(num(x.rotation1), num(y.rotation1), rtol=0, atol=tol)
                np.testing.assert_allclose(num(x.rotation2), num(y.rotation2), rtol=0, atol=tol)


def _assembled(robot: Robot) -> None:
    assert robot.assembly is not None
    assert np.abs(C.numerics(robot).f(robot.assembly)).max(initial=0.0) <= TOL
    every = C.ConstraintNumerics(robot, all_rows=True)
    assert np.abs(every.f(robot.assembly)).max(initial=0.0) <= TOL


# ---------------------------------------------------------------------------
# Frames: jnt_pos, ref, bodies without a joint — against MuJoCo on the original file
# ---------------------------------------------------------------------------

FRAMES = """
<mujoco model="frames">
  <compiler angle="degree"/>
  <option gravity="0.3 -0.2 -9.81"/>
  <default>
    <joint damping="0.5" armature="0"/>
    <default class="heavy"><geom density="2500"/></default>
  </default>
  <worldbody>
    <body name="pedestal" pos="0.1 0.2 0.3" euler="10 20 30">
      <inertial pos="0 0 0" mass="3" diaginertia="1 1 1"/>
      <body name="a" pos="0.1 -0.2 0.05" euler="5 -40 60">
        <joint name="ja" type="hinge" axis="0.3 1 0.2" pos="0.07 -0.03 0.11" ref="25"/>
        <inertial pos="0.2 0.1 -0.05" quat="0.9 0.1 0.3 -0.2" mass="1.3" diaginertia="0.05 0.04 0.03"/>
        <body name="bracket" pos="0.3 0 0.1" euler="30 0 10">
          <inertial pos="0.05 0 0" quat="1 0.2 0 0.5" mass="0.4" diaginertia="0.01 0.012 0.015"/>
          <body name="b" pos="0.2 0.1 0" euler="0 90 0">
            <joint name="jb" type="slide" axis="1 0.5 -0.2" pos="0.3 0.3 0.3" ref="0.12"/>
            <inertial pos="0.1 0.02 0.03" mass="0.8" fullinertia="0.02 0.03 0.025 0.001 -0.002 0.003"/>
            <body name="c" pos="0 0 0.3" axisangle="1 1 0 35">
              <joint name="jc" type="hinge" axis="1 0 0" pos="0.01 0.02 -0.1" ref="-70"/>
              <geom class="heavy" type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
            </body>
          </body>
          <body name="d" pos="-0.1 0.05 0.2">
            <joint name="jd" type="hinge" axis="0 0 1" pos="0.2 0 0"/>
            <geom type="box" size="0.1 0.05 0.02" pos="0.1 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


def test_frames_jnt_pos_ref_and_welded_bodies_give_mujocos_own_dynamics():
    robot = load_mjcf(FRAMES)
    assert robot.name == "frames" and robot.source == "<string>"
    assert [j.name for j in robot.joints] == ["ja", "jb", "jc", "jd"]
    assert [link.name for link in robot.links] == ["world", "a", "b", "c", "d"]   # pedestal and bracket are merged
    assert robot.joint_types == (REVOLUTE, PRISMATIC, REVOLUTE, REVOLUTE)
    assert robot.gravity == (0.3, -0.2, -9.81) and not robot.constraints
    assert robot.joints[3].parent == 1                                        # d hangs on a through the bracket
    _assert_same_dynamics(robot, mujoco.MjModel.from_xml_string(FRAMES), states=4)


def test_hinge_link_frame_is_the_body_frame_moved_to_the_joint_and_q_is_qpos():
    robot = load_mjcf("""
    <mujoco><compiler angle="radian"/><worldbody>
      <body name="arm" pos="1 0 0"><joint name="j" axis="0 0 1" pos="0 0.5 0" ref="0.25"/>
        <inertial pos="0 0 -0.3" mass="2" diaginertia="0.1 0.1 0.01"/></body>
    </worldbody></mujoco>""")
    joint, arm = robot.joints[0], robot.links[1]
    assert joint.origin_xyz == (1.0, 0.5, 0.0) and arm.com == (0.0, -0.5, -0.3)
    c, s = math.cos(-0.25), math.sin(-0.25)
    np.testing.assert_allclose(joint.origin_rotation, [[c, -s, 0], [s, c, 0], [0, 0, 1]], rtol=0, atol=1e-15)


def test_file_path_names_the_source_and_includes_resolve(tmp_path):
    (tmp_path / "arm.xml").write_text("""<mujoco><body name="arm"><joint name="j" axis="0 1 0"/>
      <inertial pos="0 0 -0.3" mass="2" diaginertia="0.1 0.1 0.01"/></body></mujoco>""")
    main = tmp_path / "robot.xml"
    main.write_text('<mujoco model="m"><worldbody><include file="arm.xml"/></worldbody></mujoco>')
    robot = load_mjcf(main, name="renamed")
    assert robot.name == "renamed" and robot.source == str(main) and robot.dof == 1
    assert get_robot(str(main)).dof == 1


# ---------------------------------------------------------------------------
# Each equality kind, against MuJoCo's efc_pos
# ---------------------------------------------------------------------------

# a spatial 4R chain with offsets, refs and a welded body, and a 3-joint branch (one slide) beside it
TREE = """
<mujoco model="{name}">
  <compiler angle="degree"/>
  <worldbody>
    {world_sites}
    <body name="a1" pos="0 0 0.1" euler="0 0 15">
      <joint name="a1" axis="0 0 1" pos="0.02 0 0" ref="10"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.012 0.015"/>
      <body name="a2" pos="0.2 0 0" euler="80 10 0">
        <joint name="a2" axis="0 1 0.2" ref="-20"/>
        <inertial pos="0.15 0 0" mass="0.8" diaginertia="0.01 0.011 0.012"/>
        <body name="a3" pos="0.3 0 0" euler="-30 20 40">
          <joint name="a3" axis="0.2 1 0" pos="0 0.03 0" ref="35"/>
          <inertial pos="0.12 0 0" mass="0.6" diaginertia="0.008 0.009 0.01"/>
          <body name="a3_plate" pos="0.25 0 0" euler="0 0 90">
            <inertial pos="0.02 0 0" mass="0.2" diaginertia="0.001 0.001 0.0015"/>
            <body name="a4" pos="0.05 0 0.02" euler="10 -20 5">
              <joint name="a4" axis="1 0 0" pos="0 0 0.04" ref="-15"/>
              <inertial pos="0.1 0.02 0" mass="0.5" diaginertia="0.005 0.006 0.007"/>
              {a4_sites}
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="b1" pos="0.4 0.3 0">
      <joint name="b1" type="slide" axis="0 0 1" ref="0.05"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="b2" pos="0 0 0.2" euler="0 30 0">
        <joint name="b2" axis="0 1 0" pos="0 0 0.02" ref="5"/>
        <inertial pos="0.1 0 0" mass="0.7" diaginertia="0.004 0.005 0.006"/>
        <body name="b3" pos="0.25 0 0">
          <joint name="b3" axis="1 0 0.3" ref="-25"/>
          <inertial pos="0.1 0 0" mass="0.4" diaginertia="0.003 0.004 0.005"/>
          {b3_sites}
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    {equalities}
  </equality>
</mujoco>"""


def _tree(name="tree", equalities="", world_sites="", a4_sites="", b3_sites="") -> str:
    return TREE.format(name=name, equalities=equalities, world_sites=world_sites, a4_sites=a4_sites,
                       b3_sites=b3_sites)


def _site_frame(xml: str, site: str, body: str) -> tuple[str, str]:
    """``pos`` and ``quat`` (MJCF text) of a site in ``body`` that coincides with ``site`` at qpos0."""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    s, b = model.site(site).id, model.body(body).id
    R_b = data.xmat[b].reshape(3, 3)
    pos = R_b.T @ (data.site_xpos[s] - data.xpos[b])
    R = R_b.T @ data.site_xmat[s].reshape(3, 3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, R.ravel())
    return " ".join(map(repr, pos.tolist())), " ".join(map(repr, quat.tolist()))


def test_connect_between_sites_is_a_loop_closure():
    probe = _tree(a4_sites='<site name="tip" pos="0.2 0.05 -0.03"/>', world_sites='<site name="o"/>')
    pos, _ = _site_frame(probe, "tip", "world")
    xml = _tree("connect_sites", '<connect name="ball" site1="tip" site2="anchor"/>',
                world_sites=f'<site name="anchor" pos="{pos}"/>', a4_sites='<site name="tip" pos="0.2 0.05 -0.03"/>')
    robot = load_mjcf(xml)
    (c,) = robot.constraints
    assert isinstance(c, LoopClosure) and c.name == "ball" and c.body2 == 0 and c.rows == (0, 1, 2)
    assert robot.dof == 7 and robot.mobility == 4
    _assembled(robot)
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))
    _assert_same_dynamics(robot, mujoco.MjModel.from_xml_string(xml), states=2)


def test_connect_between_bodies_uses_the_anchor_mujoco_computes_at_qpos0():
    # body 1 is a3_plate, a body without joint: merged into a3, the anchor goes along
    xml = _tree("connect_bodies", '<connect body1="a3_plate" body2="b3" anchor="0.1 -0.05 0.2"/>')
    robot = load_mjcf(xml)
    (c,) = robot.constraints
    assert isinstance(c, LoopClosure) and c.name == "connect0" and (c.body1, c.body2) == (3, 7)
    _assembled(robot)
    assert max(abs(x) for x in C.numerics(robot).f(mujoco.MjModel.from_xml_string(xml).qpos0)) < TOL
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))


# A weld on a loop of four coordinates (a1, a2, a3 and the slide b1) is rigid there: prepare keeps the rows of
# rank four, and the six rows vanish where the file draws the bodies (qpos0) — the mapping of all six rows is
# checked against MuJoCo at random states.  (A weld that leaves the loop mobile needs seven coordinates in it,
# whose exact constraint algebra costs a minute: see welded_tree below for one that keeps it short.)


def test_weld_between_sites_is_a_weld_of_the_site_frames():
    a3_site = '<site name="grip" pos="0.15 0.02 0.01" euler="20 -10 35"/>'
    probe = _tree(a4_sites="").replace('<body name="a3_plate"', a3_site + '<body name="a3_plate"')
    b1_site = '<site name="probe"/>'
    probe = probe.replace('<body name="b2"', b1_site + '<body name="b2"')
    pos, quat = _site_frame(probe, "grip", "b1")
    xml = (_tree("weld_sites", '<weld name="glue" site1="grip" site2="socket"/>')
           .replace('<body name="a3_plate"', a3_site + '<body name="a3_plate"')
           .replace('<body name="b2"', f'<site name="socket" pos="{pos}" quat="{quat}"/><body name="b2"'))
    robot = load_mjcf(xml)
    (c,) = robot.constraints
    assert isinstance(c, Weld) and (c.body1, c.body2) == (3, 5) and len(c.rows) == 4 and robot.mobility == 3
    _assembled(robot)
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))


@pytest.mark.parametrize("attributes", [
    'body1="a3" body2="b1"',                                              # relpose computed at qpos0
    'body1="a3" body2="b1" anchor="0.05 0.1 -0.02"',                      # anchor in body 2
])
def test_weld_between_bodies_maps_anchor_and_relpose(attributes):
    xml = _tree("weld_bodies", f'<weld name="w" {attributes}/>')
    robot = load_mjcf(xml)
    (c,) = robot.constraints
    assert isinstance(c, Weld) and (c.body1, c.body2) == (3, 5)
    _assembled(robot)
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))


def test_weld_with_an_explicit_relpose_and_anchor():
    """relpose given: body 1's weld frame is (relpose pos, relpose quat), body 2's (anchor, identity); here the
    relpose that closes at qpos0 (MuJoCo's own, for this anchor), written out in the file."""
    model = mujoco.MjModel.from_xml_string(_tree("probe", '<weld body1="a3" body2="b1" anchor="0.05 0.1 -0.02"/>'))
    relpose = model.eq_data[0][3:10]
    xml = _tree("weld_relpose", f'<weld body1="a3" body2="b1" anchor="0.05 0.1 -0.02" '
                                f'relpose="{" ".join(map(repr, relpose.tolist()))}"/>')
    robot = load_mjcf(xml)
    (c,) = robot.constraints
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, relpose[3:] / np.linalg.norm(relpose[3:]))
    assert (c.body1, c.body2) == (3, 5)              # a3's link frame: its body frame moved to the joint, same axes
    np.testing.assert_allclose(c.point1, relpose[:3] - np.asarray(model.jnt_pos[model.joint("a3").id]),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(c.rotation1, R.reshape(3, 3), rtol=0, atol=1e-15)
    np.testing.assert_allclose(c.point2, [0.05, 0.1, -0.02], rtol=0, atol=1e-15)
    np.testing.assert_allclose(c.rotation2, np.eye(3), rtol=0, atol=0)
    _assembled(robot)
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))


def test_weld_with_an_explicit_relpose_closes_elsewhere_and_matches_mujoco():
    """A weld across all seven coordinates (a1..a4, b1..b3) leaves the loop mobility 1: a relpose that is not the
    qpos0 pose still closes, near qpos0, and prepare finds where."""
    model = mujoco.MjModel.from_xml_string(_tree("probe", '<weld body1="a4" body2="b3" anchor="0.05 0.1 -0.02"/>'))
    relpose = model.eq_data[0][3:10] + np.array([0.01, -0.005, 0.004, 0.0, 0.01, -0.01, 0.005])
    xml = _tree("weld_elsewhere", f'<weld body1="a4" body2="b3" anchor="0.05 0.1 -0.02" '
                                  f'relpose="{" ".join(map(repr, relpose.tolist()))}"/>')
    robot = load_mjcf(xml)
    assert robot.constraints[0].rows == (0, 1, 2, 3, 4, 5) and robot.mobility == 1
    _assembled(robot)
    assert np.abs(np.asarray(robot.assembly) - model.qpos0).max() > 1e-3       # not the drawn pose
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))


def test_weld_without_torque_is_a_loop_closure():
    robot = load_mjcf(_tree("weld0", '<weld body1="a3" body2="b1" torquescale="0"/>'))
    assert isinstance(robot.constraints[0], LoopClosure)


def test_joint_equality_is_a_coupling_with_the_polynomial_made_absolute():
    xml = _tree("coupled", '<joint name="gear" joint1="b2" joint2="a2" polycoef="0 -0.7 0.3 0.1 -0.02"/>')
    robot = load_mjcf(xml)
    (c,) = robot.constraints
    names = [j.name for j in robot.joints]
    assert isinstance(c, JointCoupling) and (names[c.joint], names[c.leader]) == ("b2", "a2")
    # y − y0 = Σ c_k (x − x0)^k with y0 = 5°, x0 = −20°: expanded exactly
    y0, x0 = math.radians(5), math.radians(-20)
    x = sp.Symbol("x")
    expected = sp.Poly(sp.Rational(y0) + sum(sp.Rational(ck) * (x - sp.Rational(x0)) ** k
                                             for k, ck in enumerate((0, -0.7, 0.3, 0.1, -0.02))), x)
    assert c.coefficients == tuple(float(a) for a in reversed(expected.all_coeffs()))
    _assembled(robot)
    _assert_constraints_match_mujoco(robot, mujoco.MjModel.from_xml_string(xml))


def test_absolute_polynomial():
    assert absolute_polynomial((0, 1, 0, 0, 0), 0.0, 0.0) == (0.0, 1.0)
    assert absolute_polynomial((0.5, 2, 0, 0, 0), 1.0, 3.0) == (1.5 - 6.0, 2.0)       # y = 1 + 0.5 + 2 (x − 3)
    assert absolute_polynomial((0, 0, 1, 0, 0), 0.0, 1.0) == (1.0, -2.0, 1.0)         # (x − 1)²


def test_inactive_equalities_are_skipped():
    robot = load_mjcf(_tree("inactive", '<connect body1="a4" body2="b3" anchor="0 0 0" active="false"/>'
                                        '<joint joint1="b2" joint2="a2"/>'))
    assert [c.kind for c in robot.constraints] == ["coupling"]


# ---------------------------------------------------------------------------
# Refusals: one line naming the file and the element
# ---------------------------------------------------------------------------

ONE_BODY = """<mujoco><worldbody><body name="arm">{joints}
  <inertial pos="0 0 -0.3" mass="2" diaginertia="0.1 0.1 0.01"/></body>{more}</worldbody>{equality}</mujoco>"""


@pytest.mark.parametrize("joints, more, equality, element, what", [
    ('<joint name="shoulder" type="ball"/>', "", "", "joint 'shoulder'", "ball joint"),
    ('<joint name="j"/>', '<body name="target" mocap="true"/>', "", "body 'target'", "mocap body"),
    ('<joint name="j"/>', '<site name="s"/>', '<equality><connect site1="s" site2="ghost"/></equality>', None,
     "ghost"),
    ('<joint name="j"/>', "", '<equality><joint name="lock" joint1="j"/></equality>', "<joint> 'lock'",
     "no joint2"),
])
def test_what_is_not_a_fixed_base_tree_of_hinges_and_slides_is_refused_in_one_line(joints, more, equality, element,
                                                                                      what):
    with pytest.raises(ModelError) as info:
        load_mjcf(ONE_BODY.format(joints=joints, more=more, equality=equality))
    message = str(info.value)
    assert "\n" not in message and message.startswith("<string>") and what in message
    if element:
        assert f": {element}: " in message


def test_tendon_equality_is_refused():
    xml = """<mujoco><worldbody>
      <body name="a"><joint name="ja"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <site name="s1"/></body>
      <body name="b"><joint name="jb"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <site name="s2" pos="0 0 1"/></body></worldbody>
      <tendon><fixed name="t"><joint joint="ja" coef="1"/><joint joint="jb" coef="1"/></fixed></tendon>
      <equality><tendon name="tie" tendon1="t"/></equality></mujoco>"""
    with pytest.raises(ModelError, match=r"^<string>: <tendon> 'tie': couples tendon lengths; eombench reads "
                                         r"connect, weld and joint equalities only"):
        load_mjcf(xml)


def test_urdf_and_broken_files_are_refused(tmp_path):
    with pytest.raises(ModelError, match="root element.*<robot>, not <mujoco>.*load_urdf"):
        load_mjcf('<robot name="r"><link name="base"/></robot>')
    with pytest.raises(ModelError, match="MuJoCo cannot compile the model: .*") as info:
        load_mjcf("<mujoco><worldbody><body><joint type='spiral'/></body></worldbody></mujoco>")
    assert "\n" not in str(info.value)
    with pytest.raises(ModelError, match="cannot read the MJCF file"):
        load_mjcf(tmp_path / "absent.xml")
    # a spatial 2R arm of reach 0.8 m whose tip is tied to a point 5 m away (and a third, free joint)
    far = """<mujoco><worldbody>
      <body name="upper"><joint name="j1" axis="0 0 1"/><inertial pos="0.2 0 0" mass="1" diaginertia="1 1 1"/>
        <body name="lower" pos="0.4 0 0"><joint name="j2" axis="0 1 0"/>
          <inertial pos="0.2 0 0" mass="1" diaginertia="1 1 1"/><site name="tip" pos="0.4 0 0"/></body></body>
      <body name="other"><joint name="j3"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
      <site name="far" pos="0 5 0"/></worldbody>
      <equality><connect name="reach" site1="tip" site2="far"/></equality></mujoco>"""
    with pytest.raises(ModelError, match=r"^<string>: the loop cannot close: no configuration satisfies the "
                                         r"constraints \('reach'\)"):
        load_mjcf(far)


# ---------------------------------------------------------------------------
# to_mjcf writes the constraints; the round trip
# ---------------------------------------------------------------------------


def four_bar() -> Robot:
    """A planar crank-rocker (ground 0.4, crank 0.1, coupler 0.35, rocker 0.3 m), cut at the coupler-rocker pin:
    3 coordinates, 2 independent loop rows (the out-of-plane row is identically zero), mobility 1."""
    def rod(name, mass, length):
        bending = mass * length ** 2 / 12
        return Link(name, mass=mass, com=(length / 2, 0.0, 0.0),
                    inertia=((1e-4, 0.0, 0.0), (0.0, bending, 0.0), (0.0, 0.0, bending)))
    links = (Link("ground"), rod("crank", 0.3, 0.1), rod("coupler", 0.6, 0.35), rod("rocker", 0.5, 0.3))
    joints = (Joint("crank", REVOLUTE, 0, 1), Joint("coupler", REVOLUTE, 1, 2, origin_xyz=(0.1, 0.0, 0.0)),
              Joint("rocker", REVOLUTE, 0, 3, origin_xyz=(0.4, 0.0, 0.0)))
    robot = Robot("four_bar", links, joints, gravity=(0.0, -9.81, 0.0),
                  constraints=(LoopClosure("pin", 2, (0.35, 0.0, 0.0), 3, (0.3, 0.0, 0.0)),),
                  assembly=(1.0, -1.0, 2.0))
    return prepare(validate(robot))


def welded_tree() -> Robot:
    """Two spatial branches (joints R P and R) whose tips are welded at a random configuration, and a pendulum
    beside them: 4 coordinates; the weld's six rows have rank 3 on its three loop coordinates (the loop is
    rigid), so 3 rows are kept, and mobility 1."""
    tree = random_tree([0, 1, 0, 0], [REVOLUTE, PRISMATIC, REVOLUTE, REVOLUTE], seed=11, name="welded_tree")
    q_star = np.random.default_rng(2).uniform(-1, 1, tree.dof)
    frames = _placements(tree)(q_star)
    (R1, p1), (R2, p2) = frames[2], frames[3]
    point1, rotation1 = np.array([0.1, -0.05, 0.2]), np.array(rotation_rpy(0.3, -0.2, 0.5), dtype=float)
    world = p1 + R1 @ point1, R1 @ rotation1
    point2, rotation2 = R2.T @ (world[0] - p2), R2.T @ world[1]
    weld = Weld("tips", 2, tuple(point1.tolist()), tuple(map(tuple, rotation1.tolist())), 3,
                tuple(point2.tolist()), tuple(map(tuple, rotation2.tolist())))
    return prepare(replace(tree, constraints=(weld,), assembly=tuple(q_star.tolist())))


def coupled_chain() -> Robot:
    """A 3-joint spatial chain with joint 3 following joint 1 by a cubic, and a point of link 3 on the base."""
    tree = random_tree([0, 1, 2], [REVOLUTE, PRISMATIC, REVOLUTE], seed=4, name="coupled_chain")
    return prepare(replace(tree, constraints=(JointCoupling("gear", 2, 0, (0.1, -0.5, 0.25, 0.05)),)))


def welded_loop() -> Robot:
    """Two spatial branches of four and three joints (one prismatic) whose tips are welded at a random
    configuration: 7 coordinates, 6 rows, mobility 1."""
    tree = random_tree([0, 1, 2, 3, 0, 5, 6], [REVOLUTE, REVOLUTE, PRISMATIC, REVOLUTE, REVOLUTE, REVOLUTE,
                                               REVOLUTE], seed=11, name="welded_loop")
    q_star = np.random.default_rng(2).uniform(-1, 1, tree.dof)
    (R1, p1), (R2, p2) = (lambda frames: (frames[4], frames[7]))(_placements(tree)(q_star))
    rotation1 = np.array(rotation_rpy(-0.4, 0.7, 0.2), dtype=float)
    point1 = np.array([-0.05, 0.15, 0.1])
    point2, rotation2 = R2.T @ (p1 + R1 @ point1 - p2), R2.T @ R1 @ rotation1
    weld = Weld("tips", 4, tuple(point1.tolist()), tuple(map(tuple, rotation1.tolist())), 7,
                tuple(point2.tolist()), tuple(map(tuple, rotation2.tolist())))
    return prepare(replace(tree, constraints=(weld,), assembly=tuple(q_star.tolist())))


@pytest.mark.parametrize("build", [four_bar, welded_tree, welded_loop, coupled_chain])
def test_round_trip_through_mjcf_keeps_links_joints_and_constraints(build):
    robot = build()
    _assembled(robot)
    text = to_mjcf(robot)
    back = load_mjcf(text)
    _assert_same_robot(robot, back)
    _assembled(back)
    _assert_constraints_match_mujoco(back, mujoco.MjModel.from_xml_string(text))


def test_four_bar_keeps_its_two_planar_rows_and_base_points_are_world_sites():
    robot = four_bar()
    assert robot.constraints[0].rows == (0, 1) and robot.mobility == 1
    pinned = replace(robot, constraints=(LoopClosure("pin", 0, (0.4, 0.0, 0.0), 3, (0.0, 0.0, 0.0)),
                                         LoopClosure("tip", 2, (0.35, 0.0, 0.0), 3, (0.3, 0.0, 0.0))))
    text = to_mjcf(pinned)
    model = mujoco.MjModel.from_xml_string(text)
    assert model.site_bodyid[model.site("pin_site1").id] == 0 and model.neq == 2


def test_to_mjcf_writes_solver_settings_on_every_equality():
    robot = welded_tree()
    model = mujoco.MjModel.from_xml_string(to_mjcf(robot, solref=(0.001, 1.0), solimp=(0.99, 0.999, 1e-4)))
    np.testing.assert_allclose(model.eq_solref[0], [0.001, 1.0])
    np.testing.assert_allclose(model.eq_solimp[0][:3], [0.99, 0.999, 1e-4])
    with pytest.raises(ModelError, match="solref needs 2 numbers, got 3"):
        to_mjcf(robot, solref=(1, 2, 3))


def test_to_mjcf_refuses_a_coupling_beyond_degree_four_and_to_urdf_writes_the_tree_only():
    robot = coupled_chain()
    quintic = replace(robot, constraints=(JointCoupling("gear", 2, 0, (0, 1, 0, 0, 0, 0.1)),))
    with pytest.raises(ModelError, match=r"^coupled_chain: constraint 'gear': a coupling of degree 5 has no MJCF "
                                         r"form: MuJoCo's polycoef takes at most 5 coefficients"):
        to_mjcf(quintic)
    assert "mimic" not in to_urdf(robot) and "equality" not in to_urdf(robot)


def test_the_mujoco_engine_reads_a_constrained_robot():
    robot = welded_tree()
    with get_engine("mujoco")(robot) as engine:
        assert engine.model.neq == 1 and engine.model.ngeom == 0
        assert engine.evaluate(np.asarray(robot.assembly), np.zeros(robot.dof)).M.shape == (4, 4)


# ---------------------------------------------------------------------------
# URDF <mimic>
# ---------------------------------------------------------------------------

_BOX = '<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
MIMIC = """<robot name="gripper">
  <link name="base"/>
  <link name="l1">""" + _BOX + """</link>
  <link name="l2">""" + _BOX + """</link>
  <link name="l3">""" + _BOX + """</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><axis xyz="1 0 0"/>{mimic2}
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="{type3}"><parent link="l1"/><child link="l3"/><origin xyz="0 0.1 0"/>
    <axis xyz="0 1 0"/>{mimic3}
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""


def test_urdf_mimic_is_a_joint_coupling():
    robot = load_urdf(MIMIC.format(mimic2='<mimic joint="j1" multiplier="-0.5" offset="0.02"/>',
                                   mimic3='<mimic joint="j1"/>', type3="revolute"))
    assert robot.dof == 3 and robot.mobility == 1
    assert [(c.name, c.joint, c.leader, c.coefficients) for c in robot.constraints] == [
        ("j2_mimic", 1, 0, (0.02, -0.5)), ("j3_mimic", 2, 0, (0.0, 1.0))]
    _assembled(robot)


@pytest.mark.parametrize("mimic2, mimic3, type3, fixed, what", [
    ('<mimic joint="ghost"/>', "", "revolute", (), "joint 'j2': mimics joint 'ghost', which does not exist"),
    ('<mimic joint="j3"/>', "", "fixed", (), "joint 'j2': mimics joint 'j3', which is fixed"),
    ('<mimic joint="j1"/>', "", "revolute", ("j1",), "joint 'j2': mimics joint 'j1', which is fixed"),
    ('<mimic joint="j2"/>', "", "revolute", (), "joint 'j2': mimics itself"),
    ('<mimic/>', "", "revolute", (), "joint 'j2': <mimic> has no joint attribute"),
    ('<mimic joint="j3"/>', '<mimic joint="j2"/>', "revolute", (), "the joint couplings form a cycle"),
])
def test_bad_mimics_are_refused_in_one_line(mimic2, mimic3, type3, fixed, what):
    with pytest.raises(ModelError) as info:
        load_urdf(MIMIC.format(mimic2=mimic2, mimic3=mimic3, type3=type3), fixed=fixed)
    assert str(info.value).startswith("<string>: ") and "\n" not in str(info.value) and what in str(info.value)


def test_a_locked_mimic_joint_is_just_fixed():
    robot = load_urdf(MIMIC.format(mimic2='<mimic joint="j1"/>', mimic3="", type3="revolute"), fixed=("j2",))
    assert robot.dof == 2 and not robot.constraints


# ---------------------------------------------------------------------------
# The catalogue's closed chains
# ---------------------------------------------------------------------------


def test_delta_is_a_spatial_closed_chain_of_mobility_three():
    robot = get_robot("delta")
    assert robot.dof == 12 and robot.mobility == 3 and robot.constraint_rows == 9
    assert robot.describe()["joint_types"] == "R" * 9 + "P" * 3
    assert [c.name for c in robot.constraints] == ["ball_1", "ball_2", "ball_3"]
    assert all(isinstance(c, LoopClosure) and c.rows == (0, 1, 2) for c in robot.constraints)
    assert robot.gravity == (0.0, 0.0, -9.81)
    assert all(robot.links[j.child].mass > 0 for j in robot.joints)
    _assembled(robot)
    assert np.abs(np.asarray(robot.assembly)).max() < 1e-9            # the drawn pose (qpos0 = 0) is closed
    model = mujoco.MjModel.from_xml_path(str(DATA / "delta.xml"))
    _assert_same_dynamics(robot, model, states=2)
    _assert_constraints_match_mujoco(robot, model, states=2)


def test_panda_fingers_couples_the_second_finger_to_the_first():
    robot = get_robot("panda_fingers")
    assert robot.dof == 9 and robot.mobility == 8
    names = [j.name for j in robot.joints]
    (c,) = robot.constraints
    assert isinstance(c, JointCoupling) and c.coefficients == (0.0, 1.0)
    assert (names[c.joint], names[c.leader]) == ("panda_finger_joint2", "panda_finger_joint1")
    _assembled(robot)
    text = example_robot_data("panda_description/urdf/panda.urdf").read_text()
    assert text.count("<mimic") == 1 and '<mimic joint="panda_finger_joint1"/>' in text
