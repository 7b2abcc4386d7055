"""Deep and wide models: nothing on the load path recurses once per body, and the engines say what they cannot take.

The models: a URDF sensor-frame stack of 5,000 fixed joints around one hinge (inertias on some of
the frames, below and above the hinge, so that the merge changes the moving body); seeded random
chains of up to 1,000 joints; a wide tree of 2,000 fixed and 100 moving children.  Each test that
could meet a recursion runs the code under :func:`recursion_headroom` — Python's recursion limit
set a hundred frames above the caller — after the same code has run once on a small model (so
that imports and caches are done), with a model deeper or wider than a hundred: a recursion once
per body or per level ends in ``RecursionError`` there.

The references for the values are independent of eombench's merge: MuJoCo's own URDF importer,
which fuses fixed bodies itself (``fusestatic``), on the original file, and mass properties
composed here with SciPy's rotations.  Two engine limits are measured here too: PyBullet reads at
most 128 joint positions, and a Pinocchio ``Data`` takes 65 · nv³ bytes to build; so on ``chain:1000``
``eombench references`` compares MuJoCo with Drake, which both take it.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest
from constrained_robots import spatial_loop, welded_chains
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app
from eombench.benchmarks.engines import base as engine_base
from eombench.benchmarks.engines import get_engine, pinocchio_engine
from eombench.benchmarks.engines.base import EngineLimitExceeded
from eombench.benchmarks.engines.mujoco_engine import STIFF_SOLIMP, STIFF_SOLREF, _dense_mass_matrix
from eombench.benchmarks.engines.pybullet_engine import pybullet, urdf_for_bullet
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.references import cross_check
from eombench.benchmarks.harness.states import random_states
from eombench.robots.catalogue import get_robot
from eombench.robots.export import MUJOCO_XML_MAX_BODY_DEPTH, body_depth, to_mjcf, to_mjspec, to_urdf, xml_text
from eombench.robots.mjcf import load_mjcf
from eombench.robots.model import Joint, Link, ModelError, Robot
from eombench.robots.urdf import load_urdf

runner = CliRunner()

HEADROOM = 100
"""Frames of Python stack granted to the code under test: far fewer than the models have bodies."""


def _stack_depth() -> int:
    frame, depth = sys._getframe(), 0
    while frame is not None:
        frame, depth = frame.f_back, depth + 1
    return depth


@contextlib.contextmanager
def recursion_headroom(frames: int = HEADROOM):
    """Python's recursion limit at ``frames`` above the caller's stack depth, for the block."""
    saved = sys.getrecursionlimit()
    sys.setrecursionlimit(_stack_depth() + frames)
    try:
        yield
    finally:
        sys.setrecursionlimit(saved)


def test_the_headroom_catches_a_recursion_once_per_body():
    """The guard itself: a walk that recurses once per level of a 150-deep tree fails under it."""
    def depth(element):
        return 1 + max((depth(child) for child in element), default=0)

    root = top = ET.Element("body")
    for _ in range(150):
        top = ET.SubElement(top, "body")
    assert depth(root) == 151
    with recursion_headroom(), pytest.raises(RecursionError):
        depth(root)


# ---------------------------------------------------------------------------
# A URDF of 5,000 fixed joints and one hinge, and what its merge must give
# ---------------------------------------------------------------------------

@dataclass
class Frame:
    """A link of the generated URDF, placed by its joint (``xyz``, ``rpy``) in its parent link."""

    name: str
    xyz: tuple
    rpy: tuple
    inertial: tuple | None = None
    """``(mass, com, rpy, (ixx, ixy, ixz, iyy, iyz, izz))`` of its ``<inertial>``, or ``None``."""


@dataclass
class SensorStack:
    """``base`` → ``below_hinge`` fixed frames → the hinge → ``arm`` → ``above_hinge`` fixed frames."""

    lower: list[Frame] = field(default_factory=list)
    hinge: Frame = None
    arm: Frame = None
    upper: list[Frame] = field(default_factory=list)

    def urdf(self) -> str:
        def link(frame: Frame) -> str:
            if frame.inertial is None:
                return f'<link name="{frame.name}"/>'
            mass, com, rpy, (ixx, ixy, ixz, iyy, iyz, izz) = frame.inertial
            return (f'<link name="{frame.name}"><inertial><origin xyz="{_words(com)}" rpy="{_words(rpy)}"/>'
                    f'<mass value="{mass!r}"/><inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" iyy="{iyy!r}" '
                    f'iyz="{iyz!r}" izz="{izz!r}"/></inertial></link>')

        def joint(name: str, kind: str, parent: str, frame: Frame, extra: str = "") -> str:
            return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{frame.name}"/>'
                    f'<origin xyz="{_words(frame.xyz)}" rpy="{_words(frame.rpy)}"/>{extra}</joint>')

        links, joints, parent = ['<link name="base"/>'], [], "base"
        for frame in self.lower:
            links.append(link(frame))
            joints.append(joint(f"{frame.name}_joint", "fixed", parent, frame))
            parent = frame.name
        links.append(link(self.arm))
        joints.append(joint("hinge", "revolute", parent, self.arm,
                            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>'))
        parent = self.arm.name
        for frame in self.upper:
            links.append(link(frame))
            joints.append(joint(f"{frame.name}_joint", "fixed", parent, frame))
            parent = frame.name
        # one element per line, as files are written (and as MuJoCo's URDF reader reads them best)
        return '<robot name="sensor_stack">\n' + "\n".join(links + joints) + "\n</robot>\n"


def _words(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def _floats(values) -> tuple[float, ...]:
    return tuple(float(x) for x in values)


def sensor_stack(below_hinge: int = 2000, above_hinge: int = 3000, every: int = 7) -> SensorStack:
    """Every ``every``-th frame carries a small rotated inertia; the frames turn and shift a little each."""
    rng = np.random.default_rng(13)

    def frame(k: int) -> Frame:
        inertial = None
        if k % every == 0:
            moments = rng.uniform(1e-7, 4e-7, 3)
            inertial = (float(rng.uniform(1e-3, 3e-3)), _floats(rng.uniform(-2e-3, 2e-3, 3)),
                        _floats(rng.uniform(-1, 1, 3)),
                        _floats((moments[1] + moments[2], 1e-9, -2e-9, moments[0] + moments[2], 3e-9,
                                 moments[0] + moments[1])))
        return Frame(f"s{k}", _floats(rng.uniform(-3e-4, 3e-4, 3)), _floats(rng.uniform(-2e-3, 2e-3, 3)), inertial)

    stack = SensorStack()
    stack.lower = [frame(k) for k in range(below_hinge)]
    stack.arm = Frame("arm", (0.0, 0.01, 0.05), (0.2, 0.0, 0.1),
                      (1.5, (0.2, 0.0, 0.01), (0.0, 0.3, 0.0), (0.01, 0.0, 0.001, 0.02, 0.0, 0.02)))
    stack.upper = [frame(k) for k in range(below_hinge, below_hinge + above_hinge)]
    return stack


def _transform(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()   # extrinsic x-y-z: Rz(yaw) Ry(pitch) Rx(roll)
    T[:3, 3] = xyz
    return T


def merged_body(frames: list[Frame], placements: list[np.ndarray]):
    """Mass, centre of mass and central inertia of frames rigidly placed (4 × 4) in one body frame."""
    parts = []
    for frame, T in zip(frames, placements):
        if frame.inertial is None:
            continue
        mass, com, rpy, (ixx, ixy, ixz, iyy, iyz, izz) = frame.inertial
        R = T[:3, :3] @ Rotation.from_euler("xyz", rpy).as_matrix()
        J = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
        parts.append((mass, T[:3, :3] @ np.asarray(com) + T[:3, 3], J))
    mass = sum(m for m, _, _ in parts)
    centre = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(J + m * (np.dot(c - centre, c - centre) * np.eye(3) - np.outer(c - centre, c - centre))
                  for m, c, J in parts)
    return mass, centre, inertia


def expected_arm(stack: SensorStack):
    """The hinge's placement in the base frame and the arm body with the upper frames merged into it."""
    T = np.eye(4)
    for frame in stack.lower:
        T = T @ _transform(frame.xyz, frame.rpy)
    hinge = T @ _transform(stack.arm.xyz, stack.arm.rpy)
    placements, T = [np.eye(4)], np.eye(4)
    for frame in stack.upper:
        T = T @ _transform(frame.xyz, frame.rpy)
        placements.append(T)
    return hinge, merged_body([stack.arm, *stack.upper], placements)


PLACEMENT_TOL = 1e-11
"""Each of the thousands of composed placements rounds once: the two computations drift apart by about
``n ε`` (measured 5.6e-13 for 5,000 frames), far below this and far above what a wrong merge gives."""


@pytest.fixture(scope="module")
def stack_file(tmp_path_factory):
    """The 5,000-fixed-joint URDF on disk, loaded once under the headroom; the load time, measured."""
    import time

    stack = sensor_stack()
    path = tmp_path_factory.mktemp("deep") / "sensor_stack.urdf"
    path.write_text(stack.urdf())
    small = tmp_path_factory.mktemp("small") / "small_stack.urdf"
    small.write_text(sensor_stack(3, 3).urdf())
    get_robot(str(small))                                             # imports and caches, outside the headroom
    start = time.perf_counter()
    with recursion_headroom():
        robot = get_robot(str(path))
    return stack, path, robot, time.perf_counter() - start


def test_a_urdf_with_5000_fixed_joints_loads_with_its_frames_merged(stack_file):
    stack, path, robot, seconds = stack_file
    assert sum(1 for line in path.read_text().splitlines() if 'type="fixed"' in line) == 5000
    assert robot.dof == 1 and len(robot.links) == 2
    hinge, (mass, centre, inertia) = expected_arm(stack)
    joint, arm = robot.joints[0], robot.links[1]
    np.testing.assert_allclose(joint.origin_rotation, hinge[:3, :3], rtol=0, atol=PLACEMENT_TOL)
    np.testing.assert_allclose(joint.origin_xyz, hinge[:3, 3], rtol=0, atol=PLACEMENT_TOL)
    assert arm.mass == pytest.approx(mass, rel=1e-13)
    assert mass > 1.5 + 0.5                                           # the upper frames weigh in
    np.testing.assert_allclose(arm.com, centre, rtol=0, atol=PLACEMENT_TOL)
    np.testing.assert_allclose(arm.inertia, inertia, rtol=0, atol=PLACEMENT_TOL * np.abs(inertia).max())
    lower_mass = sum(f.inertial[0] for f in stack.lower if f.inertial)
    assert robot.links[0].mass == pytest.approx(lower_mass, rel=1e-13)
    assert seconds < 30, f"loading took {seconds:.1f} s"


def test_the_5000_fixed_joint_robot_exports_and_loads_back(stack_file):
    _, _, robot, _ = stack_file
    with recursion_headroom():
        from_urdf, from_mjcf = load_urdf(to_urdf(robot)), load_mjcf(to_mjcf(robot))
    for back in (from_urdf, from_mjcf):
        assert back.dof == 1 and back.joints[0].name == "hinge"
        for got, want in zip(back.links[1:], robot.links[1:]):
            assert got.mass == pytest.approx(want.mass, rel=1e-15)
            np.testing.assert_allclose(got.com, want.com, rtol=0, atol=1e-15)
            np.testing.assert_allclose(got.inertia, want.inertia, rtol=0, atol=1e-15 * np.abs(want.inertia).max())
        # 2,001 composed rotations are orthogonal to ~1e-14 only; written as rpy or a quaternion, exactly again
        np.testing.assert_allclose(back.joints[0].origin_rotation, robot.joints[0].origin_rotation, rtol=0, atol=1e-13)
        np.testing.assert_allclose(back.joints[0].origin_xyz, robot.joints[0].origin_xyz, rtol=0, atol=1e-15)
        np.testing.assert_allclose(back.joints[0].axis, robot.joints[0].axis, rtol=0, atol=1e-15)


def test_references_on_the_5000_fixed_joint_urdf_agree_and_match_mujocos_own_merge(stack_file):
    _, path, robot, _ = stack_file
    with recursion_headroom():
        result = runner.invoke(app, ["references", str(path), "--states", "4", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [engine["name"] for engine in report["engines"]] == ["pinocchio", "mujoco", "pybullet", "drake"]
    assert "skipped" not in report and report["ok"] is True
    assert all(pair[f"max_rel_{q}"] <= 1e-12 for pair in report["pairs"] for q in "Mhg")

    # MuJoCo reads the original file and fuses the 5,000 fixed bodies itself
    original = mujoco.MjModel.from_xml_path(str(path))
    assert (original.nbody, original.nv) == (2, 1)
    data = mujoco.MjData(original)
    with get_engine("pinocchio")(robot) as engine:
        for q, _, _ in random_states(robot, 4, seed=2):
            data.qpos[:], data.qvel[:] = q, 0.0
            mujoco.mj_forward(original, data)
            assert relative_difference(engine.mass_matrix(q), _dense_mass_matrix(original, data)) < PLACEMENT_TOL
            assert relative_difference(engine.gravity_term(q), data.qfrc_bias) < PLACEMENT_TOL


def test_a_bad_body_among_thousands_of_fixed_links_is_refused_in_a_short_line(tmp_path):
    """The arm's inertia breaks the triangle inequality: the message names the body and five of its
    3,000 fixed links, not all of them."""
    stack = sensor_stack(below_hinge=10, above_hinge=3000)
    stack.arm.inertial = (*stack.arm.inertial[:3], (0.01, 0.0, 0.0, 0.01, 0.0, 0.5))
    path = tmp_path / "bad_stack.urdf"
    path.write_text(stack.urdf())
    result = runner.invoke(app, ["references", str(path)])
    assert result.exit_code == 2 and result.stdout == "" and "Traceback" not in result.stderr
    [line] = result.stderr.splitlines()
    assert "link 'arm' (with fixed links 's10', 's11', 's12', 's13', 's14' and 2995 more)" in line
    assert "triangle inequality" in line and len(line) < 400


# ---------------------------------------------------------------------------
# A wide tree: 1,000 fixed children and 100 moving children of one body, 10 fixed below each
# ---------------------------------------------------------------------------

def wide_tree_urdf(pads: int = 1000, fingers: int = 100, tips: int = 10) -> str:
    rng = np.random.default_rng(3)

    def inertial(mass: float) -> str:
        a, b, c = rng.uniform(0.5, 1.0, 3) * mass * 1e-3
        return (f'<inertial><origin xyz="{_words(rng.uniform(-0.02, 0.02, 3))}" rpy="{_words(rng.uniform(-1, 1, 3))}"/>'
                f'<mass value="{mass!r}"/><inertia ixx="{float(b + c)!r}" ixy="0" ixz="0" iyy="{float(a + c)!r}" '
                f'iyz="0" izz="{float(a + b)!r}"/></inertial>')

    def joint(name: str, kind: str, parent: str, child: str, extra: str = "") -> str:
        return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="{_words(rng.uniform(-0.1, 0.1, 3))}" rpy="{_words(rng.uniform(-0.5, 0.5, 3))}"/>'
                f'{extra}</joint>')

    def axis() -> str:
        v = rng.normal(size=3)
        return f'<axis xyz="{_words(v / np.linalg.norm(v))}"/>'

    lines = ['<robot name="wide">', '<link name="base"/>', f'<link name="hub">{inertial(2.0)}</link>',
             joint("hub_joint", "continuous", "base", "hub", axis())]
    for k in range(pads):
        lines += [f'<link name="pad{k}">{inertial(0.01)}</link>', joint(f"pad{k}_joint", "fixed", "hub", f"pad{k}")]
    for k in range(fingers):
        lines += [f'<link name="finger{k}">{inertial(0.05)}</link>',
                  joint(f"finger{k}_joint", "continuous", "hub", f"finger{k}", axis())]
        for t in range(tips):
            lines += [f'<link name="tip{k}_{t}">{inertial(0.002)}</link>',
                      joint(f"tip{k}_{t}_joint", "fixed", f"finger{k}", f"tip{k}_{t}")]
    return "\n".join(lines + ["</robot>", ""])


def test_a_wide_tree_loads_exports_and_the_engines_agree_with_mujocos_own_merge(tmp_path):
    path = tmp_path / "wide.urdf"
    path.write_text(wide_tree_urdf())
    (tmp_path / "narrow.urdf").write_text(wide_tree_urdf(3, 2, 2))
    get_robot(str(tmp_path / "narrow.urdf"))
    with recursion_headroom():
        robot = get_robot(str(path))
        from_urdf, from_mjcf = load_urdf(to_urdf(robot)), load_mjcf(to_mjcf(robot))
        report = cross_check(robot, states=2, seed=4)
    assert robot.dof == 101 and body_depth(robot) == 2
    assert [j.name for j in robot.joints] == ["hub_joint", *(f"finger{k}_joint" for k in range(100))]
    for back in (from_urdf, from_mjcf):
        assert [j.name for j in back.joints] == [j.name for j in robot.joints]
        assert [link.mass for link in back.links[1:]] == pytest.approx([link.mass for link in robot.links[1:]],
                                                                       rel=1e-15)
    assert report["ok"] is True and "skipped" not in report

    original = mujoco.MjModel.from_xml_path(str(path))               # fuses the 2,000 fixed bodies itself
    assert original.nv == robot.dof and original.nbody == 102
    order = [int(original.joint(j.name).dofadr[0]) for j in robot.joints]
    data = mujoco.MjData(original)
    with get_engine("pinocchio")(robot) as engine:
        for q, _, _ in random_states(robot, 2, seed=5):
            data.qpos[order], data.qvel[:] = q, 0.0
            mujoco.mj_forward(original, data)
            M = _dense_mass_matrix(original, data)[np.ix_(order, order)]
            assert relative_difference(engine.mass_matrix(q), M) < 1e-12
            assert relative_difference(engine.gravity_term(q), data.qfrc_bias[order]) < 1e-12


# ---------------------------------------------------------------------------
# Deep moving chains: the exporters, MuJoCo's XML limit and the model built without XML
# ---------------------------------------------------------------------------

def test_xml_text_writes_what_elementtree_writes():
    """The iterative writer against ElementTree's own (recursive) indent and tostring, on every kind of export."""
    awkward = Robot("awk&ward", (Link("base"), Link('a<"b">&\tc', 1.0, (0, 0, 0), ((1, 0, 0), (0, 1, 0), (0, 0, 1)))),
                    (Joint("j\n1", "revolute", 0, 1),))
    texts = [to_urdf(awkward), to_mjcf(awkward), to_mjcf(spatial_loop()), to_mjcf(welded_chains()),
             to_mjcf(get_robot("panda_fingers"), solref=STIFF_SOLREF, solimp=STIFF_SOLIMP),
             to_urdf(get_robot("chain:40")), to_mjcf(get_robot("chain:40"))]
    for text in texts:
        parsed = ET.fromstring(text)
        ET.indent(parsed)
        assert ET.tostring(parsed, encoding="unicode") == text
    assert ET.fromstring(texts[0]).find("link[2]").get("name") == 'a<"b">&\tc'
    with pytest.raises(ValueError, match="text"):
        element = ET.Element("robot")
        ET.SubElement(element, "link").text = "words"
        xml_text(element)


def _nested_bodies(mjcf: str) -> list[ET.Element]:
    """The bodies of an MJCF chain, outermost first (ElementTree's C parser and a loop: no recursion)."""
    bodies, body = [], ET.fromstring(mjcf).find("worldbody")
    while (body := body.find("body")) is not None:
        bodies.append(body)
    return bodies


def test_a_chain_of_1000_joints_exports_to_urdf_and_mjcf_and_the_urdf_loads_back():
    get_robot("chain:5")
    load_urdf(to_urdf(get_robot("chain:5")))
    load_mjcf(to_mjcf(get_robot("chain:5")))
    robot = get_robot("chain:1000")
    assert body_depth(robot) == 1000 > sys.getrecursionlimit() - _stack_depth()
    with recursion_headroom():
        urdf, mjcf = to_urdf(robot), to_mjcf(robot)
        back = load_urdf(urdf)
        with pytest.raises(ModelError) as refused:
            load_mjcf(mjcf)
    assert back.dof == 1000
    for got, want in zip(back.joints, robot.joints):
        assert (got.name, got.type, got.parent, got.child) == (want.name, want.type, want.parent, want.child)
        np.testing.assert_allclose(got.origin_rotation, want.origin_rotation, rtol=0, atol=1e-15)
        assert got.origin_xyz == want.origin_xyz and got.axis == want.axis
    assert [link.mass for link in back.links] == [link.mass for link in robot.links]

    bodies = _nested_bodies(mjcf)
    assert [b.get("name") for b in bodies] == [f"link{k}" for k in range(1, 1001)]
    assert [tuple(map(float, b.get("pos").split())) for b in bodies] == [j.origin_xyz for j in robot.joints]
    assert [float(b.find("inertial").get("mass")) for b in bodies] == [link.mass for link in robot.links[1:]]

    message = str(refused.value)
    assert "\n" not in message and "1003 deep" in message and f"{MUJOCO_XML_MAX_BODY_DEPTH} nested <body>" in message


@pytest.mark.parametrize("depth, readable", [(MUJOCO_XML_MAX_BODY_DEPTH, True), (MUJOCO_XML_MAX_BODY_DEPTH + 1, False)])
def test_mujocos_xml_parser_reads_496_nested_bodies_and_no_more(depth, readable):
    """The limit the MuJoCo engine goes by, measured on MuJoCo itself (a chain of hinged bodies, as exported)."""
    mjcf = to_mjcf(get_robot(f"chain:{depth}"))
    if readable:
        assert mujoco.MjModel.from_xml_string(mjcf).nbody == depth + 1
        load_mjcf(to_mjcf(get_robot("chain:5")))
        with recursion_headroom():
            back = load_mjcf(mjcf)
        assert [j.name for j in back.joints] == [j.name for j in get_robot(f"chain:{depth}").joints]
    else:
        with pytest.raises(ValueError, match="XML_ELEMENT_DEPTH_EXCEEDED"):
            mujoco.MjModel.from_xml_string(mjcf)


def _dh_yaml(rows: int, *, tree: bool) -> str:
    """A modified-convention DH table: a chain of ``rows`` rows, or a tree of ``rows`` rows all hung from the first."""
    lines = ["name: deep_dh", "convention: modified", "gravity: [0, 0, -9.81]", "joints:"]
    for k in range(rows):
        lines += [f"  - name: joint{k}", f"    type: {'P' if k % 4 == 3 else 'R'}", f"    a: {0.1 + 0.001 * (k % 9)}",
                  f"    alpha: {0.3 * (k % 3) - 0.3}", f"    theta: {0.1 * (k % 5)}", "    d: 0.05", "    mass: 1.5",
                  "    com: [0.01, 0, -0.02]", "    inertia: [0.01, 0.02, 0.025, 0, 0, 0]"]
        if tree and k:
            lines.append("    parent: joint0")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("tree", [False, True], ids=["chain", "tree"])
def test_a_dh_table_of_300_rows_loads_without_recursion(tmp_path, tree):
    """Modified DH: row i's joint sits at ``Rx(alpha) Tx(a) Rz(theta) Tz(d)`` in its parent's link frame."""
    small, path = tmp_path / "small.yaml", tmp_path / "deep.yaml"
    small.write_text(_dh_yaml(3, tree=tree))
    path.write_text(_dh_yaml(300, tree=tree))
    get_robot(str(small))
    with recursion_headroom():
        robot = get_robot(str(path))
    assert robot.dof == 300
    assert [j.parent for j in robot.joints] == ([0, *range(1, 300)] if not tree else [0, *[1] * 299])
    for k, joint in enumerate(robot.joints):
        a, alpha, theta = 0.1 + 0.001 * (k % 9), 0.3 * (k % 3) - 0.3, 0.1 * (k % 5)
        F = _transform((0, 0, 0), (alpha, 0, 0)) @ _transform((a, 0, 0), (0, 0, 0)) @ \
            _transform((0, 0, 0), (0, 0, theta)) @ _transform((0, 0, 0.05), (0, 0, 0))
        np.testing.assert_allclose(np.asarray(joint.origin_rotation, dtype=float), F[:3, :3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.asarray(joint.origin_xyz, dtype=float), F[:3, 3], rtol=0, atol=1e-15)


def _mjmodel_arrays(model) -> dict[str, np.ndarray]:
    arrays = {}
    for owner, prefix in ((model, ""), (model.opt, "opt.")):
        for name in dir(owner):
            if not name.startswith("_") and isinstance(value := getattr(owner, name), np.ndarray):
                arrays[prefix + name] = value
    return arrays


@pytest.mark.parametrize("spec", ["chain:30", "panda", "fourbar", "delta", "panda_fingers", "spatial_loop",
                                  "welded_chains"])
def test_to_mjspec_compiles_to_the_model_of_the_mjcf(spec):
    """Every array of the compiled model, bit for bit: the MJCF through MuJoCo's XML reader, and the MjSpec."""
    robot = {"spatial_loop": spatial_loop, "welded_chains": welded_chains}.get(spec, lambda: get_robot(spec))()
    robot = robot.numeric() if robot.is_parametric else robot
    for solver in ({}, {"solref": STIFF_SOLREF, "solimp": STIFF_SOLIMP}, {"solimp": (0.95, 0.99, 0.002)}):
        from_xml = _mjmodel_arrays(mujoco.MjModel.from_xml_string(to_mjcf(robot, **solver)))
        from_spec = _mjmodel_arrays(to_mjspec(robot, **solver).compile())
        assert len(from_xml) > 400 and from_xml.keys() == from_spec.keys()
        differ = [name for name in from_xml if not np.array_equal(from_xml[name], from_spec[name], equal_nan=True)]
        assert differ == [], f"{spec} {solver}"


def _last_links(robot: Robot, count: int) -> Robot:
    """The last ``count`` joints of a chain and the links they move, hung from a base where link n − count was."""
    first = robot.dof - count
    joints = tuple(Joint(j.name, j.type, k, k + 1, j.axis, j.origin_rotation, j.origin_xyz, j.lower, j.upper)
                   for k, j in enumerate(robot.joints[first:]))
    return Robot(f"{robot.name}_tail", (Link("base"), *robot.links[first + 1:]), joints)


def test_mujoco_takes_a_chain_of_1000_joints_built_without_xml():
    """MuJoCo's M on ``chain:1000``, built through MjSpec (about 4 s, nearly all of it MuJoCo's compiler): the
    block of the last 40 joints depends on them alone (it does not change when the whole subchain moves
    rigidly), so Pinocchio on that 40-joint subchain checks it."""
    robot, tail = get_robot("chain:1000"), 40
    assert body_depth(robot) > MUJOCO_XML_MAX_BODY_DEPTH
    with get_engine("mujoco")(get_robot("chain:5")):
        pass
    with recursion_headroom(), get_engine("mujoco")(robot) as engine:
        assert engine.model.nbody == 1001 and engine.model.nv == 1000
        states = random_states(robot, 2, seed=1)
        M = [engine.mass_matrix(q) for q, _, _ in states]
    with get_engine("pinocchio")(_last_links(robot, tail)) as reference:
        for (q, _, _), M_q in zip(states, M):
            assert relative_difference(M_q[-tail:, -tail:], reference.mass_matrix(q[-tail:])) < 1e-12
            assert np.array_equal(M_q, M_q.T)


def test_mujoco_engine_on_the_mjspec_path_agrees_with_the_others(monkeypatch):
    """The engine's MjSpec path on robots small enough for all engines (the XML limit lowered to 0)."""
    from eombench.benchmarks.engines import mujoco_engine

    monkeypatch.setattr(mujoco_engine, "MUJOCO_XML_MAX_BODY_DEPTH", 0)
    monkeypatch.setattr(mujoco_engine, "to_mjcf", None)                # the XML path would fail now
    report = cross_check(get_robot("chain:12"), states=3)
    assert report["ok"] is True and all(pair[f"max_rel_{q}"] < 1e-12 for pair in report["pairs"] for q in "Mhg")
    constrained = cross_check(spatial_loop(), states=2)
    assert constrained["constrained"]["ok"] is True


# ---------------------------------------------------------------------------
# What the engines cannot take: PyBullet past 128 coordinates, Pinocchio past the memory
# ---------------------------------------------------------------------------

def test_pybullet_reads_only_128_joint_positions():
    """The limit the PyBullet engine goes by, on PyBullet itself: with 129 joints its mass matrix does not
    depend on the 129th position, and its inverse dynamics not on the 129th and 130th; with 128 (and on
    the joints before) both do.  Should a PyBullet release lift the limit, this test says so."""
    import os
    import tempfile

    def insensitive(n: int) -> tuple[list[int], list[int]]:
        robot = get_robot(f"chain:{n}")
        client = pybullet.connect(pybullet.DIRECT)
        try:
            with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as file:
                file.write(urdf_for_bullet(to_urdf(robot)))
            body = pybullet.loadURDF(file.name, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=client)
            os.unlink(file.name)
            pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
            q = np.random.default_rng(1).uniform(-1, 1, n)
            zeros = [0.0] * n

            def mass(q):
                return np.array(pybullet.calculateMassMatrix(body, list(q), physicsClientId=client))

            def gravity(q):
                return np.array(pybullet.calculateInverseDynamics(body, list(q), zeros, zeros, physicsClientId=client))

            found = ([], [])
            for k in range(n - 4, n):                      # the last joints: the ones past 128 and 128 itself
                moved = q.copy()
                moved[k] += 0.5
                for terms, evaluate in zip(found, (mass, gravity)):
                    if np.array_equal(evaluate(moved), evaluate(q)):
                        terms.append(k)
            return found
        finally:
            pybullet.disconnect(client)

    assert insensitive(128) == ([], [])
    assert insensitive(130) == ([128], [128, 129])


def test_references_on_chain_128_compare_all_four_engines():
    result = runner.invoke(app, ["references", "chain:128", "--states", "2", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [engine["name"] for engine in report["engines"]] == ["pinocchio", "mujoco", "pybullet", "drake"]
    assert report["ok"] is True and "skipped" not in report


def test_references_on_chain_129_leave_pybullet_out_and_say_why():
    result = runner.invoke(app, ["references", "chain:129", "--states", "2", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [engine["name"] for engine in report["engines"]] == ["pinocchio", "mujoco", "drake"]
    assert [(pair["a"], pair["b"]) for pair in report["pairs"]] == [("pinocchio", "mujoco"), ("pinocchio", "drake"),
                                                                    ("mujoco", "drake")]
    assert report["ok"] is True and all(pair[f"max_rel_{q}"] < 1e-12 for pair in report["pairs"] for q in "Mhg")
    assert list(report["skipped"]) == ["pybullet"]
    assert "129 coordinates" in report["skipped"]["pybullet"] and "at most 128" in report["skipped"]["pybullet"]
    with pytest.raises(EngineLimitExceeded, match="at most 128"):
        get_engine("pybullet")(get_robot("chain:129"))
    table = runner.invoke(app, ["references", "chain:129", "--states", "1"])
    assert table.exit_code == 0, table.output
    for pair in ("pinocchio / mujoco", "pinocchio / drake", "mujoco / drake"):
        assert pair in table.stdout
    assert "pybullet: left out (pybullet cannot take" in table.stdout
    assert "all engine pairs agree within tol 1e-09" in table.stdout


def test_verify_leaves_an_engine_that_cannot_take_the_robot_out_before_any_work_and_says_why(monkeypatch):
    """``verify`` asks each engine's limit before it forms anything (the 129-joint case of PyBullet, made
    to hold for the planar 2R so that the exact check stays quick)."""
    from eombench.benchmarks.engines.pybullet_engine import PyBulletEngine

    monkeypatch.setattr(PyBulletEngine, "limit_exceeded",
                        classmethod(lambda cls, robot: f"pybullet cannot take {robot.dof} coordinates here"))
    result = runner.invoke(app, ["verify", "planar_2r", "--methods", "newton_euler", "--states", "2", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["engines_skipped"] == {"pybullet": "pybullet cannot take 2 coordinates here"}
    assert sorted({row["engine"] for row in report["engines"]}) == ["mujoco", "pinocchio"] and report["ok"]
    table = runner.invoke(app, ["verify", "planar_2r", "--methods", "newton_euler", "--states", "2"])
    assert table.exit_code == 0 and "pybullet: left out (pybullet cannot take 2 coordinates here)" in table.stdout


CHAIN_1000_TOL = 50 * 1000 * np.finfo(float).eps
"""MuJoCo against Drake on ``chain:1000``, in relative difference as
:func:`~eombench.benchmarks.harness.compare.relative_difference` defines it (to the largest entry): 1.1e-11.
Both engines run recursions over the 1,000 bodies, each pass a composition or a sum of up to n terms,
so their rounding errors grow like n ε (2.2e-13 at n = 1000; measured 1.6e-13 for M, h and g over 20
states, and 0.7–1.5 n ε from chain:50 to chain:1000).  50 n ε leaves a factor of some 70 for other
states and builds; any difference of model (an inertia, an axis, a frame, gravity) is 1e-6 or more
(PyBullet's own diagonalization of inertias was 6e-6)."""


@pytest.mark.slow      # the engines on a 1,000-joint chain (~4 s): make test-slow
def test_references_on_chain_1000_compare_mujoco_with_drake_and_say_why_the_others_are_left_out(monkeypatch):
    """Pinocchio's Data for 1,000 coordinates would take 66 GB (here: with 24 GB available), PyBullet reads 128
    positions: both are left out before anything is built, with their reasons, and MuJoCo and Drake, which
    both take the chain, are compared — and agree (:data:`CHAIN_1000_TOL`)."""
    import time

    monkeypatch.setattr(pinocchio_engine, "available_memory", lambda: 24_000_000_000)
    start = time.perf_counter()
    result = runner.invoke(app, ["references", "chain:1000", "--states", "3", "--json"])
    seconds = time.perf_counter() - start
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    report = json.loads(result.stdout)
    assert (report["dof"], report["states"]) == (1000, 3)
    assert [engine["name"] for engine in report["engines"]] == ["mujoco", "drake"]
    [pair] = report["pairs"]
    assert (pair["a"], pair["b"]) == ("mujoco", "drake")
    assert all(0.0 < pair[f"max_rel_{q}"] <= CHAIN_1000_TOL for q in "Mhg"), pair     # computed apart, not copied
    assert pair["ok"] is True and report["ok"] is True
    assert list(report["skipped"]) == ["pinocchio", "pybullet"]
    assert report["skipped"]["pinocchio"].startswith("pinocchio cannot take a model of 1000 coordinates")
    assert "about 66 GB to build for nv = 1000, and 24 GB of memory are available" in report["skipped"]["pinocchio"]
    assert report["skipped"]["pybullet"].startswith("pybullet cannot take a model of 1000 coordinates")
    assert "at most 128" in report["skipped"]["pybullet"]
    assert seconds < 20, f"references chain:1000 took {seconds:.1f} s"


def test_references_on_chain_1000_without_drake_say_in_one_line_why_nothing_is_compared(monkeypatch):
    """With Drake left out too (here: limited to fewer coordinates), MuJoCo is the one engine left: one line,
    exit 2, before anything is built."""
    from eombench.benchmarks.engines import ENGINES

    class SmallDrake(ENGINES["drake"]):
        @classmethod
        def limit_exceeded(cls, robot):
            return f"drake is limited to 500 coordinates here, not {robot.dof}" if robot.dof > 500 else None

    monkeypatch.setattr(pinocchio_engine, "available_memory", lambda: 24_000_000_000)
    monkeypatch.setitem(ENGINES, "drake", SmallDrake)
    result = runner.invoke(app, ["references", "chain:1000"])
    assert result.exit_code == 2, result.output
    assert result.stdout == "" and "Traceback" not in result.stderr
    [line] = result.stderr.splitlines()
    assert line.startswith("eombench: error: chain:1000:0: pinocchio cannot take a model of 1000 coordinates")
    assert "pybullet cannot take a model of 1000 coordinates" in line
    assert "drake is limited to 500 coordinates here, not 1000" in line
    assert line.endswith("fewer than two engines can take it, so there is nothing to compare")


def test_pinocchio_is_left_out_when_its_data_would_not_fit(monkeypatch):
    monkeypatch.setattr(pinocchio_engine, "available_memory", lambda: 100_000_000)
    robot = get_robot("chain:120")                                   # 66 · 120³ bytes = 114 MB
    with pytest.raises(EngineLimitExceeded, match=r"about 0.114 GB to build for nv = 120, and 0.1 GB"):
        get_engine("pinocchio")(robot)
    report = cross_check(robot, states=2)
    assert [engine["name"] for engine in report["engines"]] == ["mujoco", "pybullet", "drake"]
    assert list(report["skipped"]) == ["pinocchio"] and report["ok"] is True
    with get_engine("pinocchio")(get_robot("chain:110")):            # 88 MB: fits
        pass


def test_a_pinocchio_data_takes_what_the_engine_reckons():
    """The figure behind the refusal, measured on Pinocchio in a fresh process: the peak memory of building
    one Data for nv = 200 (``VmHWM``: the high-water mark of this process's own memory, which ``ru_maxrss``
    is not — it keeps the parent's across ``exec``) is within 15 % of DATA_PEAK_BYTES_PER_NV3 · nv³ (0.53 GB)."""
    script = (
        "import pinocchio as pin\n"
        "from eombench.robots.catalogue import get_robot\n"
        "from eombench.robots.export import to_urdf\n"
        "def peak():\n"
        "    return next(int(l.split()[1]) * 1024 for l in open('/proc/self/status') if l.startswith('VmHWM'))\n"
        "model = pin.buildModelFromXML(to_urdf(get_robot('chain:200')))\n"
        "before = peak()\n"
        "data = model.createData()\n"
        "print(peak() - before)\n")
    grown = fresh_process_number(script)
    assert grown == pytest.approx(pinocchio_engine.DATA_PEAK_BYTES_PER_NV3 * 200 ** 3, rel=0.15)


def test_available_memory_is_lowered_by_a_data_limit():
    assert 0 < engine_base.available_memory() <= _meminfo("MemTotal")
    script = (
        "import resource\n"
        "from eombench.benchmarks.engines.base import available_memory\n"
        "used = next(int(l.split()[1]) * 1024 for l in open('/proc/self/status') if l.startswith('VmData'))\n"
        "resource.setrlimit(resource.RLIMIT_DATA, (used + 300_000_000, resource.RLIM_INFINITY))\n"
        "print(available_memory())\n")
    left = fresh_process_number(script)
    assert 250_000_000 < left <= 300_000_000


def fresh_process_number(script: str, timeout: float = 120) -> int:
    """The integer ``script`` prints, run in a fresh Python process (its own memory and limits)."""
    return int(subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                              timeout=timeout).stdout)


def _meminfo(key: str) -> int:
    with open("/proc/meminfo") as file:
        return next(int(line.split()[1]) * 1024 for line in file if line.startswith(key + ":"))
