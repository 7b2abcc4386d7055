"""Robots built by hand with :mod:`eombench.robots.model`, for the engine and CLI tests.

Random chains and trees have general joint axes, rotated joint frames, offset
centres of mass and full (non-diagonal) inertia tensors, so that no engine can
agree with the others by accident of a simple geometry.  The closed-form robots
(pendulum, slider, planar 2R arm) come with their textbook equations of motion,
derived by hand and independent of every engine.
"""

from __future__ import annotations

import math

import numpy as np

from eombench.robots.model import PRISMATIC, REVOLUTE, Joint, Link, Robot, rotation_rpy, validate


def _floats(values) -> tuple:
    return tuple(float(x) for x in values)


def random_inertia(rng: np.random.Generator) -> tuple:
    """A valid central inertia tensor in a random orientation (principal moments obey the triangle inequality)."""
    low, middle, high = np.sort(rng.uniform(0.02, 0.2, 3))
    high = min(high, 0.95 * (low + middle))
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    tensor = rotation @ np.diag([low, middle, high]) @ rotation.T
    tensor = 0.5 * (tensor + tensor.T)
    return tuple(_floats(row) for row in tensor)


def random_link(name: str, rng: np.random.Generator) -> Link:
    return Link(name, mass=float(rng.uniform(0.5, 2.0)), com=_floats(rng.normal(scale=0.1, size=3)),
                inertia=random_inertia(rng))


def random_joint(name: str, kind: str, parent: int, child: int, rng: np.random.Generator) -> Joint:
    axis = rng.normal(size=3)
    limits = (-2.5, 2.5) if kind == REVOLUTE else (-0.4, 0.4)
    return Joint(name, kind, parent, child, axis=_floats(axis / np.linalg.norm(axis)),
                 origin_rotation=rotation_rpy(*_floats(rng.uniform(-math.pi, math.pi, 3))),
                 origin_xyz=_floats(rng.normal(scale=0.3, size=3)), lower=limits[0], upper=limits[1])


def random_tree(parents, types, seed: int, name: str, massive_base: bool = False) -> Robot:
    """A robot whose joint ``k`` of type ``types[k]`` hangs below link ``parents[k]``; the fixed base
    is massless unless ``massive_base`` (its mass properties must not change anything)."""
    rng = np.random.default_rng(seed)
    links = [random_link("base", rng) if massive_base else Link("base")]
    joints = []
    for k, (parent, kind) in enumerate(zip(parents, types)):
        links.append(random_link(f"link{k + 1}", rng))
        joints.append(random_joint(f"joint{k + 1}", kind, parent, k + 1, rng))
    return validate(Robot(name, tuple(links), tuple(joints)))


def random_chain(n: int, seed: int = 0) -> Robot:
    """A serial chain of ``n`` joints, about a third of them prismatic."""
    rng = np.random.default_rng(10_000 + seed)
    types = [PRISMATIC if rng.random() < 0.3 else REVOLUTE for _ in range(n)]
    return random_tree(list(range(n)), types, seed, f"random_chain_{n}_{seed}")


def spatial_chain() -> Robot:
    """Three joints, revolute-prismatic-revolute, with general axes and non-diagonal inertias,
    on a base with mass and a non-diagonal inertia."""
    return random_tree([0, 1, 2], [REVOLUTE, PRISMATIC, REVOLUTE], seed=3, name="spatial_rpr", massive_base=True)


def branching_tree() -> Robot:
    """Two branches from the base and a fork on link 1, numbered breadth-first, so that the
    engines' depth-first numbering differs from the robot's joint order."""
    return random_tree([0, 0, 1, 2, 1], [REVOLUTE, REVOLUTE, PRISMATIC, REVOLUTE, REVOLUTE], seed=5,
                       name="branching_tree")


# ---------------------------------------------------------------------------
# Robots with closed-form equations of motion
# ---------------------------------------------------------------------------

GRAVITY = 9.81


def pendulum(mass: float = 1.3, length: float = 0.7, izz: float = 0.05) -> Robot:
    """A rod turning about the z axis, centre of mass at distance ``length`` along x,
    in gravity ``-GRAVITY`` along y.

    Closed form: ``M = I_zz + m l²``, ``g(q) = m GRAVITY l cos q``, ``C q̇ = 0``.
    """
    rod = Link("rod", mass=mass, com=(length, 0.0, 0.0),
               inertia=((izz / 2, 0.0, 0.0), (0.0, izz, 0.0), (0.0, 0.0, izz)))
    hinge = Joint("hinge", REVOLUTE, 0, 1, axis=(0.0, 0.0, 1.0))
    return validate(Robot("pendulum", (Link("base"), rod), (hinge,), gravity=(0.0, -GRAVITY, 0.0)))


def slider(mass: float = 2.5) -> Robot:
    """A block sliding along the vertical axis: ``M = m``, ``g = m GRAVITY``, ``C q̇ = 0``."""
    block = Link("block", mass=mass, com=(0.1, -0.2, 0.3),
                 inertia=((0.1, 0.01, 0.0), (0.01, 0.2, 0.0), (0.0, 0.0, 0.25)))
    rail = Joint("rail", PRISMATIC, 0, 1, axis=(0.0, 0.0, 1.0))
    return validate(Robot("slider", (Link("base"), block), (rail,)))


PLANAR_2R = dict(m1=1.2, m2=0.8, l1=0.9, c1=0.4, c2=0.35, i1=0.07, i2=0.04)


def planar_2r(m1, m2, l1, c1, c2, i1, i2) -> Robot:
    """Two links in the vertical x-z plane, both hinges about y (gravity -z);
    link lengths ``l1``, centres of mass at ``c1``, ``c2`` along each link's x axis,
    central moments ``i1``, ``i2`` about y."""
    def rod(name, mass, centre, moment):
        return Link(name, mass=mass, com=(centre, 0.0, 0.0),
                    inertia=((moment / 3, 0.0, 0.0), (0.0, moment, 0.0), (0.0, 0.0, moment)))

    links = (Link("base"), rod("upper", m1, c1, i1), rod("lower", m2, c2, i2))
    joints = (Joint("shoulder", REVOLUTE, 0, 1, axis=(0.0, 1.0, 0.0)),
              Joint("elbow", REVOLUTE, 1, 2, axis=(0.0, 1.0, 0.0), origin_xyz=(l1, 0.0, 0.0)))
    return validate(Robot("planar_2r_by_hand", links, joints))


def planar_2r_closed_form(q, qd, m1, m2, l1, c1, c2, i1, i2):
    """``M``, ``C q̇`` and ``g`` of :func:`planar_2r` (Spong, Hutchinson & Vidyasagar, ch. 7).

    A rotation ``q`` about +y turns x toward -z, so the centre of mass of link 1
    sits at ``(c1 cos q1, 0, -c1 sin q1)`` and its height is ``-c1 sin q1``.
    """
    q1, q2 = q
    qd1, qd2 = qd
    m11 = i1 + i2 + m1 * c1**2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * math.cos(q2))
    m12 = i2 + m2 * (c2**2 + l1 * c2 * math.cos(q2))
    m22 = i2 + m2 * c2**2
    k = m2 * l1 * c2 * math.sin(q2)
    velocity_term = np.array([-k * (2 * qd1 * qd2 + qd2**2), k * qd1**2])
    # V = -GRAVITY (m1 c1 sin q1 + m2 (l1 sin q1 + c2 sin(q1 + q2))), g = dV/dq
    gravity_term = -GRAVITY * np.array([(m1 * c1 + m2 * l1) * math.cos(q1) + m2 * c2 * math.cos(q1 + q2),
                                        m2 * c2 * math.cos(q1 + q2)])
    return np.array([[m11, m12], [m12, m22]]), velocity_term, gravity_term
