"""Mass matrix and gravity torque of a :class:`~eombench.robots.model.Robot` by Pinocchio.

The loader tests compare two descriptions of one robot through an engine that
shares no code with eombench's loaders: both are exported with
:func:`~eombench.robots.export.to_urdf` (or read from a URDF file directly) and
evaluated with ``crba`` and ``computeGeneralizedGravity``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from eombench.robots.export import to_urdf


def pinocchio_model(robot, *, gravity=None) -> pin.Model:
    """Pinocchio model of ``robot`` (numeric), with the robot's gravity (URDF has none)."""
    model = pin.buildModelFromXML(to_urdf(robot))
    model.gravity.linear = np.array(robot.gravity if gravity is None else gravity, dtype=float)
    return model


def pinocchio_urdf_file(path) -> pin.Model:
    """Pinocchio's own reading of a URDF file (gravity -9.81 along z)."""
    return pin.buildModelFromUrdf(str(path))


def mass_matrix_and_gravity(model: pin.Model, q) -> tuple[np.ndarray, np.ndarray]:
    """``M(q)`` (crba fills the upper triangle: symmetrized here) and ``g(q)``."""
    data = model.createData()
    q = np.asarray(q, dtype=float)
    upper = np.triu(pin.crba(model, data, q))
    mass_matrix = upper + np.triu(upper, 1).T
    gravity = pin.computeGeneralizedGravity(model, data, q).copy()
    return mass_matrix, gravity


def random_configurations(robot, count: int, seed: int = 0) -> list[np.ndarray]:
    """``count`` configurations inside the joint limits (±pi, ±0.5 m where there are none)."""
    rng = np.random.default_rng(seed)
    lower = np.array([j.lower if j.lower is not None else (-np.pi if j.is_revolute else -0.5) for j in robot.joints])
    upper = np.array([j.upper if j.upper is not None else (np.pi if j.is_revolute else 0.5) for j in robot.joints])
    return [rng.uniform(lower, upper) for _ in range(count)]


def assert_same_dynamics(first, second, configurations, *, atol=1e-10) -> None:
    """Equal ``M(q)`` and ``g(q)`` (to ``atol``, relative to their size) at every configuration."""
    for q in configurations:
        mass_a, gravity_a = mass_matrix_and_gravity(first, q)
        mass_b, gravity_b = mass_matrix_and_gravity(second, q)
        np.testing.assert_allclose(mass_a, mass_b, rtol=0, atol=atol * max(1.0, np.abs(mass_b).max()),
                                   err_msg=f"mass matrix differs at q = {q}")
        np.testing.assert_allclose(gravity_a, gravity_b, rtol=0, atol=atol * max(1.0, np.abs(gravity_b).max()),
                                   err_msg=f"gravity torque differs at q = {q}")
