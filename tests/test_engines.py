"""The reference engines: agreement with each other, identities of (10.9), closed forms.

Every test compares independent computations: four engines with each other,
Pinocchio's Coriolis matrix with its own RNEA and with finite differences of its
CRBA, and all engines with equations of motion derived by hand.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import sympy as sp
from handmade_robots import (
    GRAVITY,
    PLANAR_2R,
    branching_tree,
    pendulum,
    planar_2r,
    planar_2r_closed_form,
    random_chain,
    slider,
    spatial_chain,
)

from eombench.benchmarks.engines import CELL_ENGINES, ENGINES, ReferenceEngine, engines_for, get_engine
from eombench.benchmarks.engines.pybullet_engine import PyBulletEngine, pybullet
from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.references import evaluate_engines
from eombench.benchmarks.harness.states import random_states
from eombench.robots.catalogue import get_robot, robot_names
from eombench.robots.model import Link, Robot

ENGINE_NAMES = ("pinocchio", "mujoco", "pybullet", "drake")
TOL = 1e-9

HANDMADE = {
    "spatial_rpr": spatial_chain,
    "branching_tree": branching_tree,
    **{f"random_chain_{n}": (lambda n=n: random_chain(n, seed=n)) for n in (1, 2, 7, 20, 50)},
}


def states_for(robot: Robot, seed: int = 0):
    """A few states; fewer for the big robots to keep the suite fast."""
    return random_states(robot, 6 if robot.dof <= 10 else 3, seed)


def assert_engines_agree(robot: Robot, states) -> None:
    names, left_out = engines_for(robot, ENGINE_NAMES)
    # every engine takes every robot, but PyBullet a floating one (its dynamics commands give the joints only)
    assert left_out == ({"pybullet": left_out.get("pybullet", "")} if robot.floating else {}), left_out
    assert not robot.floating or "floating base" in left_out["pybullet"]
    results = evaluate_engines(robot, states, names)
    for a, b in itertools.combinations(names, 2):
        for k, (result_a, result_b) in enumerate(zip(results[a], results[b])):
            for quantity in ("M", "h", "g"):
                difference = relative_difference(getattr(result_a, quantity), getattr(result_b, quantity))
                assert difference <= TOL, f"{robot.name}: {a} vs {b}, {quantity} at state {k}: {difference:.2e}"


# ---------------------------------------------------------------------------
# The registry and the interface
# ---------------------------------------------------------------------------

def test_registry_names_its_four_engines():
    assert tuple(ENGINES) == ENGINE_NAMES
    for name, engine_class in ENGINES.items():
        assert issubclass(engine_class, ReferenceEngine)
        assert engine_class.name == name
        assert get_engine(name) is engine_class
        assert engine_class.version()[0].isdigit()


def test_unknown_engine_name_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown reference engine 'bullet'.*pinocchio, mujoco, pybullet, drake"):
        get_engine("bullet")


def test_the_cells_compare_with_pinocchio_mujoco_and_pybullet_only():
    """Drake is a reference of ``eombench references``; the cells' ``vs_<engine>`` columns (and the report's
    plots of them) are those of the three other engines."""
    from eombench.reports import plots

    assert CELL_ENGINES == ("pinocchio", "mujoco", "pybullet") == plots.ENGINES
    assert set(CELL_ENGINES) < set(ENGINES)


@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_argument_sizes_are_checked(name):
    with get_engine(name)(spatial_chain()) as engine:
        with pytest.raises(ValueError, match=r"q must have 3 entries .* received 2 entries"):
            engine.mass_matrix([0.0, 0.0])
        with pytest.raises(ValueError, match=r"qd must have 3 entries .* received 4 entries"):
            engine.velocity_term(np.zeros(3), np.zeros(4))
        with pytest.raises(ValueError, match=r"q must have 3 entries .* received shape \(3, 1\)"):
            engine.gravity_term(np.zeros((3, 1)))


@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_a_parametric_robot_is_evaluated_at_its_default_parameters(name):
    mass, length = sp.symbols("m l", positive=True)
    numeric = pendulum(mass=1.5, length=0.6)
    rod = numeric.links[1]
    parametric = Robot("pendulum_parametric", (numeric.links[0], Link("rod", mass, (length, 0, 0), rod.inertia)),
                       numeric.joints, gravity=numeric.gravity, parameters={mass: 1.5, length: 0.6})
    q = np.array([0.4])
    with get_engine(name)(parametric) as engine, get_engine(name)(numeric) as reference:
        assert engine.robot.is_parametric is False
        assert np.array_equal(engine.mass_matrix(q), reference.mass_matrix(q))
        assert np.array_equal(engine.gravity_term(q), reference.gravity_term(q))


def test_only_pinocchio_provides_a_coriolis_matrix():
    q, qd, _ = random_states(spatial_chain(), 1, seed=1)[0]
    for name in ENGINE_NAMES:
        with get_engine(name)(spatial_chain()) as engine:
            assert (engine.coriolis_matrix(q, qd) is None) == (name != "pinocchio")


def test_pybullet_engine_disconnects_its_client():
    engine = PyBulletEngine(spatial_chain())
    client = engine._client
    assert pybullet.isConnected(client)
    with engine:
        pass
    assert not pybullet.isConnected(client)
    engine.close()  # a second close is harmless


def test_a_urdf_pybullet_refuses_is_a_model_error(monkeypatch):
    import eombench.benchmarks.engines.pybullet_engine as pybullet_engine
    from eombench.robots.model import ModelError

    monkeypatch.setattr(pybullet_engine, "urdf_for_bullet", lambda urdf: "<robot name='empty'/>")
    with pytest.raises(ModelError, match="spatial_rpr: PyBullet could not load the exported URDF"):
        PyBulletEngine(spatial_chain())


# ---------------------------------------------------------------------------
# The engines agree with each other
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("robot_name", list(HANDMADE))
def test_engines_agree_on_handmade_robots(robot_name):
    robot = HANDMADE[robot_name]()
    assert_engines_agree(robot, states_for(robot))


CATALOGUE_SPECS = robot_names() + [f"chain:{n}" for n in (1, 2, 7, 20, 50)] + ["chain:7:3"]


@pytest.mark.parametrize("spec", CATALOGUE_SPECS)
def test_engines_agree_on_catalogue_robots(spec):
    robot = get_robot(spec)
    assert_engines_agree(robot, states_for(robot, seed=11))


def test_tree_coordinates_are_mapped_back_to_the_robot_joint_order():
    """Pinocchio, MuJoCo, PyBullet and Drake number the tree depth-first, the robot breadth-first; after
    mapping, the engines agree entry by entry (a wrong mapping would permute rows of M, h and g)."""
    robot = branching_tree()
    for name in ENGINE_NAMES:
        with get_engine(name)(robot) as engine:
            assert engine._engine_index.tolist() != list(range(robot.dof)), f"{name} numbers the tree as we do"
    assert_engines_agree(robot, states_for(robot))


# ---------------------------------------------------------------------------
# Identities of (10.9)
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ENGINE_NAMES)
@pytest.mark.parametrize("robot_name", ["spatial_rpr", "branching_tree", "random_chain_7"])
def test_mass_matrix_is_symmetric_positive_definite(name, robot_name):
    robot = HANDMADE[robot_name]()
    with get_engine(name)(robot) as engine:
        for q, _, _ in states_for(robot):
            M = engine.mass_matrix(q)
            assert np.array_equal(M, M.T)
            assert np.linalg.eigvalsh(M)[0] > 0


@pytest.mark.parametrize("robot_name", ["spatial_rpr", "branching_tree", "random_chain_7"])
def test_pinocchio_coriolis_matrix_reproduces_the_velocity_term(robot_name):
    robot = HANDMADE[robot_name]()
    with get_engine("pinocchio")(robot) as engine:
        for q, qd, _ in states_for(robot):
            assert relative_difference(engine.coriolis_matrix(q, qd) @ qd, engine.velocity_term(q, qd)) < 1e-12


@pytest.mark.parametrize("robot_name", ["spatial_rpr", "branching_tree", "random_chain_7"])
def test_mdot_minus_twice_pinocchio_coriolis_matrix_is_skew_symmetric(robot_name):
    """``Ṁ − 2C`` is skew-symmetric for a C built from Christoffel symbols; ``Ṁ = dM/dt`` along
    ``q̇`` by central finite differences (error ~ step², far below the tested 1e-7)."""
    robot = HANDMADE[robot_name]()
    step = 1e-5
    with get_engine("pinocchio")(robot) as engine:
        for q, qd, _ in states_for(robot):
            mass_rate = (engine.mass_matrix(q + step * qd) - engine.mass_matrix(q - step * qd)) / (2 * step)
            N = mass_rate - 2 * engine.coriolis_matrix(q, qd)
            assert np.max(np.abs(N + N.T)) < 1e-7 * np.max(np.abs(N))


@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_velocity_term_is_quadratic_in_velocity(name):
    """``C(q, q̇) q̇`` is a quadratic form in ``q̇``: scaling ``q̇`` by s scales it by s² (no gravity leaks in)."""
    robot = spatial_chain()
    with get_engine(name)(robot) as engine:
        for q, qd, _ in states_for(robot):
            assert relative_difference(engine.velocity_term(q, 3.0 * qd), 9.0 * engine.velocity_term(q, qd)) < 1e-12
            assert np.max(np.abs(engine.velocity_term(q, np.zeros(robot.dof)))) < 1e-14


# ---------------------------------------------------------------------------
# Closed forms, independent of every engine
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_pendulum_closed_form(name):
    mass, length, izz = 1.3, 0.7, 0.05
    with get_engine(name)(pendulum(mass, length, izz)) as engine:
        for q in (-2.0, 0.0, 0.3, 1.9):
            result = engine.evaluate([q], [1.7])
            assert result.M[0, 0] == pytest.approx(izz + mass * length**2, rel=1e-12)
            assert result.g[0] == pytest.approx(mass * GRAVITY * length * math.cos(q), rel=1e-12, abs=1e-14)
            assert abs(result.h[0]) < 1e-13


@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_slider_closed_form(name):
    with get_engine(name)(slider(mass=2.5)) as engine:
        result = engine.evaluate([0.3], [-1.2])
        assert result.M[0, 0] == pytest.approx(2.5, rel=1e-12)
        assert result.g[0] == pytest.approx(2.5 * GRAVITY, rel=1e-12)
        assert abs(result.h[0]) < 1e-13


@pytest.mark.parametrize("name", ENGINE_NAMES)
def test_planar_2r_closed_form(name):
    robot = planar_2r(**PLANAR_2R)
    with get_engine(name)(robot) as engine:
        for q, qd, _ in random_states(robot, 5, seed=7):
            M, velocity_term, gravity_term = planar_2r_closed_form(q, qd, **PLANAR_2R)
            result = engine.evaluate(q, qd)
            assert relative_difference(result.M, M) < 1e-12
            assert relative_difference(result.h, velocity_term) < 1e-12
            assert relative_difference(result.g, gravity_term) < 1e-12


def test_gravity_follows_the_robot_gravity_vector():
    """Turning gravity around turns g around and leaves M and C q̇ alone."""
    robot = spatial_chain()
    flipped = Robot(robot.name, robot.links, robot.joints, gravity=tuple(-x for x in robot.gravity))
    q, qd, _ = random_states(robot, 1, seed=2)[0]
    for name in ENGINE_NAMES:
        with get_engine(name)(robot) as engine, get_engine(name)(flipped) as engine_flipped:
            up, down = engine.evaluate(q, qd), engine_flipped.evaluate(q, qd)
            assert relative_difference(up.g, -down.g) < 1e-14
            assert relative_difference(up.M, down.M) == 0.0
            assert relative_difference(up.h, down.h) < 1e-14


# ---------------------------------------------------------------------------
# PyBullet: inertias handed over in principal axes
# ---------------------------------------------------------------------------

def nearly_symmetric_rods(seed: int) -> Robot:
    """A chain whose links have two principal moments equal to 1e-6 relative (rods), in rotated
    frames: Bullet's own diagonalization of such tensors is off by ~1e-7 in M (see pybullet_engine)."""
    robot = random_chain(3, seed=seed)
    rng = np.random.default_rng(seed)
    links = [robot.links[0]]
    for link in robot.links[1:]:
        rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        tensor = rotation @ np.diag([0.1, 0.1 * (1 + 1e-6), 0.13]) @ rotation.T
        links.append(Link(link.name, link.mass, link.com, tuple(tuple(float(x) for x in row) for row in tensor)))
    return Robot(f"rods_{seed}", tuple(links), robot.joints)


def test_urdf_for_bullet_keeps_every_moving_inertia_tensor():
    """Rotating the diagonal tensor back, ``R diag(Λ) Rᵀ`` with R from the written rpy, gives the tensor."""
    import xml.etree.ElementTree as ET

    from eombench.benchmarks.engines.pybullet_engine import urdf_for_bullet
    from eombench.robots.export import to_urdf
    from eombench.robots.model import rotation_rpy

    robot = nearly_symmetric_rods(seed=4)
    root = ET.fromstring(urdf_for_bullet(to_urdf(robot)))
    for link in robot.links[1:]:
        inertial = root.find(f"link[@name='{link.name}']/inertial")
        entries = inertial.find("inertia").attrib
        assert float(entries["ixy"]) == float(entries["ixz"]) == float(entries["iyz"]) == 0.0
        R = np.array(rotation_rpy(*map(float, inertial.find("origin").get("rpy").split())), dtype=float)
        tensor = R @ np.diag([float(entries[k]) for k in ("ixx", "iyy", "izz")]) @ R.T
        assert relative_difference(tensor, np.array(link.inertia)) < 1e-14
        assert tuple(map(float, inertial.find("origin").get("xyz").split())) == link.com


@pytest.mark.parametrize("seed", range(3))
def test_pybullet_agrees_on_links_with_nearly_equal_principal_moments(seed):
    robot = nearly_symmetric_rods(seed)
    with get_engine("pinocchio")(robot) as pinocchio_engine, get_engine("pybullet")(robot) as pybullet_engine:
        for q, qd, _ in random_states(robot, 4, seed):
            assert relative_difference(pybullet_engine.mass_matrix(q), pinocchio_engine.mass_matrix(q)) < 1e-12
            assert relative_difference(pybullet_engine.velocity_term(q, qd),
                                       pinocchio_engine.velocity_term(q, qd)) < 1e-12
