"""The catalogue: every advertised robot loads as advertised and is a valid rigid-body model;
``chain:N`` is deterministic, varied and physically valid; specs that name nothing are refused."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pinocchio_reference import assert_same_dynamics, pinocchio_model, random_configurations

from eombench.robots import catalogue
from eombench.robots.catalogue import get_robot, list_robots
from eombench.robots.chains import MAX_CHAIN_DOF, random_chain
from eombench.robots.export import to_mjcf
from eombench.robots.model import ModelError, validate

URDF_LOADER = Path(catalogue.__file__).with_name("urdf.py")
NAMED = list_robots()["robots"]
URDF_BASED = {"double_pendulum", "puma560", "ur5", "panda", "iiwa"}


def _needs_loader(name: str) -> None:
    if name in URDF_BASED and not URDF_LOADER.exists():
        pytest.skip("the URDF loader (robots/urdf.py) is not there yet")


def test_list_robots_has_every_column_and_the_chain_family_apart():
    catalogue = list_robots()
    assert set(catalogue) == {"robots", "families"}
    rows = catalogue["robots"]
    names = [row["name"] for row in rows]
    assert len(names) == len(set(names))
    assert {"planar_2r", "double_pendulum", "scara", "stanford", "puma560", "ur5", "panda", "iiwa",
            "fourbar", "slider_crank", "five_bar", "delta", "panda_fingers", "solo12", "anymal_c", "talos", "iris",
            "space_manipulator"} == set(names)
    for row in rows:
        assert set(row) == {"name", "dof", "joint_types", "source", "parametric", "mobility", "base"}
        assert type(row["mobility"]) is int and 0 < row["mobility"] <= row["dof"]
        assert row["source"]
        assert type(row["dof"]) is int and row["dof"] == len(row["joint_types"])      # every robot: an integer DoF
    assert [f["name"] for f in catalogue["families"]] == ["chain:N"]


@pytest.mark.parametrize("row", NAMED, ids=[row["name"] for row in NAMED])
def test_every_catalogue_robot_loads_as_advertised_and_is_valid(row):
    _needs_loader(row["name"])
    robot = get_robot(row["name"])
    assert robot.name == row["name"]
    assert robot.dof == row["dof"]
    assert robot.describe()["joint_types"] == row["joint_types"]
    assert robot.is_parametric == row["parametric"]
    assert robot.mobility == row["mobility"]
    assert robot.floating == (row["base"] == "floating")
    # the open fixed-base robots are chains; the mechanisms close loops; legged robots branch from the trunk
    assert robot.is_serial or robot.constraints or robot.floating
    validate(robot)
    numeric = robot.numeric() if robot.is_parametric else robot
    # MuJoCo refuses inertias that no body can have (triangle inequality), independently of validate.
    assert mujoco.MjModel.from_xml_string(to_mjcf(numeric)).nv == row["dof"]


def test_the_chain_family_row_describes_what_chain_specs_give():
    family = list_robots()["families"][0]
    assert family["dof"] is None and family["family"] is True and not family["parametric"]
    assert set(family["parameters"]) == {"N", "SEED"} and family["spec"] == "chain:N or chain:N:SEED"
    assert family["description"] and family["source"]
    list_robots()["families"][0]["parameters"]["N"] = "changed"                # callers get copies
    assert list_robots()["families"][0]["parameters"]["N"] != "changed"
    for dof in (1, 7, 50):
        robot = get_robot(f"chain:{dof}")
        assert robot.dof == dof and not robot.is_parametric
        assert set(robot.describe()["joint_types"]) <= {"R", "P"}


def test_robots_are_built_once():
    assert get_robot("scara") is get_robot("scara")
    assert get_robot("chain:6:2") is get_robot("chain:6:2")


def test_puma560_catalogue_entry_is_the_hand_written_urdf():
    _needs_loader("puma560")
    assert get_robot("puma560").source.endswith("puma560.urdf")


def test_puma560_link1_placeholders_do_not_enter_the_dynamics():
    """Link 1 spins about a principal axis through its centre of mass: its mass and its
    other two moments (placeholders, see puma560_dh.yaml) change neither M(q) nor g(q)."""
    robot = get_robot(str(catalogue.DATA / "puma560_dh.yaml"))
    link = robot.links[1]
    assert link.com[:2] == (0, 0)
    other = replace(robot, links=(robot.links[0], replace(link, mass=7.0, inertia=((0.6, 0, 0), (0, 0.5, 0),
                                                                                    (0, 0, link.inertia[2][2]))))
                    + robot.links[2:])
    assert_same_dynamics(pinocchio_model(robot), pinocchio_model(validate(other)), random_configurations(robot, 4))


# ---------------------------------------------------------------------------
# Specs that name nothing
# ---------------------------------------------------------------------------


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ModelError) as caught:
        get_robot("puma")
    message = str(caught.value)
    assert message.startswith("unknown robot 'puma'; known: ")
    for row in NAMED:
        assert row["name"] in message
    assert "chain:N" in message and "give a path to a .urdf, .yaml or .toml file" in message


@pytest.mark.parametrize("spec", ["chain:0", "chain:-3", "chain:1.5", "chain:x", "chain:", "chain:3:-1", "chain:3:a",
                                  "chain:2:3:4", f"chain:{MAX_CHAIN_DOF + 1}"])
def test_malformed_chain_specs_are_refused(spec):
    with pytest.raises(ModelError, match=r"^" + spec.replace(".", r"\.") + r": .*chain:N or chain:N:SEED"):
        get_robot(spec)


@pytest.mark.parametrize("dof", [0, -1, 2.0, True, "3"])
def test_random_chain_refuses_what_is_not_a_positive_integer(dof):
    with pytest.raises(ModelError, match="integer number of joints"):
        random_chain(dof)


def test_robot_files_by_path(tmp_path):
    table = tmp_path / "arm.yaml"
    table.write_text("name: arm\nconvention: standard\njoints:\n  - {type: R, a: 0.3, alpha: 0, d: 0, theta: 0,"
                     " mass: 1.5, com: [-0.15, 0, 0], inertia: [0.001, 0.01, 0.01, 0, 0, 0]}\n")
    first = get_robot(str(table))
    assert first.dof == 1 and first.name == "arm"
    assert get_robot(str(table)) is first
    # An edited file is read again (the cache is keyed by modification time and size).
    table.write_text(table.read_text().replace("mass: 1.5", "mass: 2.25"))
    os.utime(table, ns=(first_mtime := table.stat().st_mtime_ns + 10**9, first_mtime))
    assert get_robot(str(table)).links[1].mass == 2.25

    with pytest.raises(ModelError, match="no such robot file"):
        get_robot(str(tmp_path / "absent.urdf"))
    other = tmp_path / "arm.json"
    other.write_text("{}")
    with pytest.raises(ModelError, match="unsupported robot file type '.json'"):
        get_robot(str(other))


def test_urdf_file_by_path():
    _needs_loader("puma560")
    robot = get_robot(str(catalogue.DATA / "puma560.urdf"))
    assert robot.dof == 6


# ---------------------------------------------------------------------------
# chain:N
# ---------------------------------------------------------------------------

build_chain = random_chain.__wrapped__  # without the cache, to see that building twice gives the same robot


def test_chain_is_the_same_for_the_same_seed_and_differs_for_another():
    assert build_chain(12, 5) == build_chain(12, 5)
    assert get_robot("chain:12") == build_chain(12, 0)
    other = build_chain(12, 6)
    assert other.joints != build_chain(12, 5).joints
    assert other.links != build_chain(12, 5).links


def test_a_longer_chain_of_one_seed_extends_the_shorter():
    short, long = build_chain(5, 3), build_chain(20, 3)
    assert long.joints[:5] == short.joints and long.links[:6] == short.links


def test_chain_parameters_are_plain_floats_and_limits_are_set():
    robot = build_chain(30, 1)
    for link in robot.links[1:]:
        assert type(link.mass) is float and 0.5 <= link.mass <= 5.0
        assert all(type(x) is float for x in link.com)
        assert all(type(x) is float for row in link.inertia for x in row)
    for joint in robot.joints:
        assert all(type(x) is float for x in joint.axis + joint.origin_xyz)
        assert 0.1 <= np.linalg.norm(joint.origin_xyz) <= 0.4
        assert (joint.lower, joint.upper) == ((-0.5, 0.5) if joint.is_prismatic else (-np.pi, np.pi))


def test_about_one_joint_in_four_is_prismatic():
    share = build_chain(MAX_CHAIN_DOF, 0).describe()["joint_types"].count("P") / MAX_CHAIN_DOF
    assert 0.2 < share < 0.3


@settings(max_examples=40, deadline=None)
@given(dof=st.integers(1, 50), seed=st.integers(0, 2**32 - 1))
def test_every_chain_is_a_valid_rigid_body_model(dof, seed):
    robot = build_chain(dof, seed)
    assert robot.dof == dof and robot.is_serial
    validate(robot)
    for joint in robot.joints:
        assert abs(np.linalg.norm(joint.axis) - 1.0) < 1e-12
        rotation = np.array(joint.origin_rotation)
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) > 0
    for link in robot.links[1:]:
        inertia = np.array(link.inertia)
        assert np.array_equal(inertia, inertia.T)
        low, middle, high = np.linalg.eigvalsh(inertia)
        assert low > 0
        assert low + middle > high * (1 + 1e-9)  # strictly: no flat (planar) bodies


def test_docstring_examples_run():
    import doctest

    from eombench.robots import chains

    assert doctest.testmod(chains).failed == 0


def test_short_names_tell_files_apart_by_as_few_folders_as_needed(tmp_path):
    left, right, alone = tmp_path / "left" / "arm.urdf", tmp_path / "right" / "arm.urdf", tmp_path / "x" / "leg.urdf"
    names = catalogue.short_names(["planar_2r", str(left), str(right), f"{alone}+floating", "chain:3"])
    assert names == {"planar_2r": "planar_2r", str(left): "left/arm.urdf", str(right): "right/arm.urdf",
                     f"{alone}+floating": "leg.urdf+floating", "chain:3": "chain:3"}
    assert catalogue.robot_file("iiwa") is None and catalogue.robot_file(f"{alone}+floating") == alone
    assert catalogue.robot_files_header(["iiwa", str(left)]) == [f"robot {left.name}: {left}"]
