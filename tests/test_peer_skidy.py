"""The skidy peer (benchmarks/peers/skidy.py): its closed-form M, C q̇, Qgrav and Q from the exported URDF agree with
eombench's newton_euler through the same check, with revolute and prismatic joints and on a tree whose URDF lists
the branches in another order; a flipped gravity is caught; a robot skidy cannot take is not applicable, and why."""

from __future__ import annotations

import concurrent.futures as cf
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import skidy  # noqa: F401 - installed here (the peers extra): a failed import fails this module
from peer_checks import mhg_differences, relative_differences

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.peers import PEERS, NotApplicable, get_peer
from eombench.benchmarks.peers import skidy as skidy_peer
from eombench.benchmarks.peers.skidy import SkidyPeer, closed_form, kind_probe, skidy_order
from eombench.benchmarks.results.store import Store
from eombench.benchmarks.runner.bench import Cell, Plan, Runner
from eombench.robots.catalogue import get_robot
from eombench.robots.export import to_urdf
from eombench.robots.model import PRISMATIC, REVOLUTE, Joint, Link, Robot, validate

QUARTER_X = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))      # a quarter turn about x


def _differences(formed, robot) -> dict[str, float]:
    """a, Γ, Q against newton_euler's (:func:`peer_checks.relative_differences`) at seeded states."""
    q = np.random.default_rng(7).uniform(-2.5, 2.5, (3, robot.dof))
    return relative_differences(*reduction.float_reduction(formed, q), q, robot)


def _terms_differences(formed, robot) -> dict[str, float]:
    rng = np.random.default_rng(3)
    return mhg_differences(formed, robot, rng.uniform(-2, 2, (3, robot.dof)), rng.uniform(-2, 2, (3, robot.dof)))


def _tree() -> Robot:
    """Two branches from the base and a slider on the first: joint frames turned by quarter turns (skidy's products
    keep their zeros, so it forms this in seconds), offset centres of mass, full inertias."""
    def body(name, mass, com):
        return Link(name, mass=mass, com=com, inertia=((0.05, 0.004, -0.003), (0.004, 0.07, 0.002),
                                                        (-0.003, 0.002, 0.06)))

    links = (Link("base"), body("arm", 1.3, (0.2, 0.05, 0.0)), body("leg", 0.9, (0.0, -0.1, 0.15)),
             body("slide", 0.6, (0.05, 0.0, -0.04)))
    joints = (Joint("shoulder", REVOLUTE, 0, 1, axis=(0.0, 0.0, 1.0), origin_xyz=(0.0, 0.0, 0.3)),
              Joint("hip", REVOLUTE, 0, 2, axis=(0.0, 1.0, 0.0), origin_rotation=QUARTER_X,
                    origin_xyz=(0.1, -0.2, 0.0)),
              Joint("rail", PRISMATIC, 1, 3, axis=(1.0, 0.0, 0.0), origin_rotation=QUARTER_X,
                    origin_xyz=(0.4, 0.0, 0.1)))
    return validate(Robot("skidy_tree", links, joints, gravity=(0.0, 0.0, -9.81)))


def _reordered_urdf(robot: Robot, joint_order: list[str], link_order: list[str]) -> str:
    """The exported URDF with its ``<joint>`` and ``<link>`` elements in the given orders (the same robot)."""
    root = ET.fromstring(to_urdf(robot))
    links = {e.get("name"): e for e in root.findall("link")}
    joints = {e.get("name"): e for e in root.findall("joint")}
    for e in [*links.values(), *joints.values()]:
        root.remove(e)
    root.extend([links[name] for name in link_order] + [joints[name] for name in joint_order])
    return ET.tostring(root, encoding="unicode")


def test_the_peer_is_registered_by_its_file_alone():
    assert PEERS["skidy"] is SkidyPeer and SkidyPeer.default and SkidyPeer.unavailable() is None
    assert set(SkidyPeer.routes) == {"mhg", "tau"} and SkidyPeer.backends == ("sympy",)
    assert all("simplify=False, cse=False, parallel=False" in route for route in SkidyPeer.routes.values())
    assert "Christoffel" in SkidyPeer.static_reason("canonical")


@pytest.mark.parametrize("target", ["tau", "mhg"])
@pytest.mark.parametrize("name", ["planar_2r", "scara"])
def test_skidy_gives_newton_eulers_a_gamma_q_and_m_h_g(name, target):
    """planar_2r (gravity in its plane) and the SCARA (a prismatic joint), through the same reduction; for mhg the
    M, h = C q̇ and g = Qgrav it hands over are newton_euler's term by term."""
    robot = get_robot(name).numeric()
    formed = get_peer("skidy").form(robot, target=target)
    assert formed.seconds > 0 and formed.import_seconds >= 0 and formed.backend.name == "sympy"
    differences = _differences(formed, robot)
    assert max(differences.values()) < 1e-9, differences
    if target == "mhg":
        assert max(_terms_differences(formed, robot).values()) < 1e-9
    else:
        assert formed.mhg is None and len(formed.intermediates["tau"]) == robot.dof


@pytest.mark.slow
@pytest.mark.parametrize("target", ["tau", "mhg"])
def test_skidy_gives_newton_eulers_terms_on_the_puma560(target):
    """About 30 s of skidy per target: its 36 × 36 products, the rotations' float noise snapped by its own
    simplify_numbers (without it the formation runs for more than 10 minutes)."""
    robot = get_robot("puma560").numeric()
    formed = get_peer("skidy").form(robot, target=target)
    assert max(_differences(formed, robot).values()) < 1e-9
    if target == "mhg":
        assert max(_terms_differences(formed, robot).values()) < 1e-9


class _BranchesSwapped(SkidyPeer):
    """skidy handed the tree's URDF with its two branches in the other order (the same robot)."""

    name = "skidy_branches_swapped"

    def _urdf(self, robot):
        return _reordered_urdf(robot, ["hip", "shoulder", "rail"], ["base", "leg", "arm", "slide"])


@pytest.mark.parametrize("peer", [SkidyPeer, _BranchesSwapped])
def test_skidys_coordinates_are_mapped_to_eombenchs_by_joint_name(peer):
    """On a tree whose URDF lists the hip first, skidy's q_1 is the hip, eombench's q_2: mapped by name, the terms
    are newton_euler's."""
    robot = _tree()
    result, _ = peer()._peer_form(robot, "mhg")
    assert result["order"] == (["hip", "shoulder", "rail"] if peer is _BranchesSwapped
                               else ["shoulder", "hip", "rail"])
    assert peer().applicable(robot, "mhg") is None
    formed = peer().form(robot, target="mhg")
    assert max(_differences(formed, robot).values()) < 1e-9
    assert max(_terms_differences(formed, robot).values()) < 1e-9


def test_the_residuals_are_in_eombenchs_symbols_only():
    robot = _tree()
    for target in ("tau", "mhg"):
        formed = get_peer("skidy").form(robot, target=target)
        x = formed.coordinates
        used = set().union(*(e.free_symbols for e in formed.residuals))
        assert used <= set(x.q) | set(x.qd) | set(x.qdd) | set(x.tau) and set(x.tau) | set(x.qdd) <= used
        for g, e in enumerate(formed.residuals):       # E = τ_skidy − τ: −1 on its own drive
            assert e.diff(x.tau[g]) == -1 and all(e.diff(t) == 0 for k, t in enumerate(x.tau) if k != g)


class _UpsideDown(SkidyPeer):
    """skidy handed the gravity vector with the wrong sign (its V̇_0 = −g read the other way round)."""

    name = "skidy_upside_down"

    def _gravity(self, robot):
        return tuple(-c for c in super()._gravity(robot))


@pytest.mark.parametrize("target", ["tau", "mhg"])
def test_a_flipped_gravity_is_caught_in_q_and_g_only(target):
    """Q of the wrong sign (|−Q − Q| / |Q| = 2) in the reduction; for mhg the g it hands over is wrong too, and
    M and h are not."""
    robot = get_robot("planar_2r").numeric()
    formed = _UpsideDown().form(robot, target=target)
    differences = _differences(formed, robot)
    if target == "mhg":
        differences.update(_terms_differences(formed, robot))
    wrong = {k for k, v in differences.items() if v > 1.0}
    assert wrong == ({"Q", "g"} if target == "mhg" else {"Q"}), differences
    assert all(v < 1e-9 for k, v in differences.items() if k not in wrong), differences


def test_a_floating_base_is_not_applicable_and_skidy_says_so_itself():
    """The reason the peer gives is what skidy 0.0.1 does with the exported URDF's floating joint."""
    robot = get_robot("iris").numeric()
    assert robot.floating
    with pytest.raises(NotApplicable, match="fixed base.*NotImplementedError on a URDF floating joint"):
        get_peer("skidy").form(robot, target="tau")
    with skidy_peer._urdf_file(to_urdf(robot)) as path, pytest.raises(NotImplementedError, match="floating"):
        closed_form(path, robot.gravity, load_only=True)


@pytest.mark.parametrize("spec, words", [("fourbar", "constraints"), ("panda_fingers", "constraints"),
                                         ("planar_2r", "parametric")])
def test_a_constrained_or_parametric_robot_is_not_applicable(spec, words):
    robot = get_robot(spec)
    with pytest.raises(NotApplicable, match=words):
        get_peer("skidy").form(robot, target="mhg")


def test_robots_skidy_cannot_take_are_rows_that_say_why(tmp_path):
    """Through the runner, as bench runs it: the floating and the constrained robot are ``not applicable`` rows with
    the reason, not a failure of the run."""
    plan = Plan("bench", [[Cell("iris", "skidy", "sympy", 0, "tau")], [Cell("fourbar", "skidy", "sympy", 0, "mhg")]],
                timeout=120, memory_mb=8000)
    with Store(tmp_path) as store, cf.ThreadPoolExecutor(2) as pool:
        rows = {r["robot"]: r for r in Runner(plan, store, pool, 2).run()}
    assert rows["iris"]["status"] == "not applicable" and "fixed base" in rows["iris"]["error"]
    assert rows["fourbar"]["status"] == "not applicable" and "constraints" in rows["fourbar"]["error"]
    assert all(r["method"] == "skidy" and r["terms"] for r in rows.values())


class _LinksShuffled(SkidyPeer):
    """skidy handed the tree's URDF with its links out of the joints' order: skidy's reader would give the arm's
    mass to the leg's body."""

    name = "skidy_links_shuffled"

    def _urdf(self, robot):
        return _reordered_urdf(robot, ["shoulder", "hip", "rail"], ["base", "leg", "arm", "slide"])


def test_a_urdf_skidy_would_read_as_another_robot_is_not_applicable():
    reason = _LinksShuffled().applicable(_tree(), "tau")
    assert reason is not None and "numbers the bodies by the order of the URDF's links" in reason, reason
    with pytest.raises(NotApplicable, match="order of the URDF's links"):
        _LinksShuffled().form(_tree(), target="tau")


def test_a_joint_kind_skidy_cannot_form_is_found_by_its_probe(monkeypatch):
    """skidy 0.0.1 forms both kinds on the one-joint probe; a skidy whose formation refuses prismatic joints (a
    stand-in) makes every robot with one not applicable, whatever it is called, and leaves revolute robots alone."""
    assert kind_probe(REVOLUTE) is None and kind_probe(PRISMATIC) is None
    from skidy import SymbolicKinDyn

    original = SymbolicKinDyn.closed_form_inv_dyn_body_fixed

    def refuses_prismatic(self, *args, **kwargs):
        if any(list(x[:3]) == [0, 0, 0] for x in self.X):          # a prismatic joint's screw: no rotation
            raise NotImplementedError("prismatic joints are not supported")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(SymbolicKinDyn, "closed_form_inv_dyn_body_fixed", refuses_prismatic)
    kind_probe.cache_clear()
    try:
        for robot in (get_robot("scara").numeric(), _tree()):
            with pytest.raises(NotApplicable, match="cannot form a prismatic joint.*one-joint probe model.*"
                                                    "NotImplementedError: prismatic joints are not supported"):
                get_peer("skidy").form(robot, target="tau")
        assert get_peer("skidy").applicable(get_robot("planar_2r").numeric(), "tau") is None
    finally:
        kind_probe.cache_clear()


def test_skidys_order_is_the_urdfs_moving_joints_in_document_order():
    robot = _tree()
    assert skidy_order(to_urdf(robot)) == ["shoulder", "hip", "rail"]
    assert skidy_order(_reordered_urdf(robot, ["rail", "hip", "shoulder"], ["base", "arm", "leg", "slide"])) \
        == ["rail", "hip", "shoulder"]
