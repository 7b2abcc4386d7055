"""The model without float noise (:mod:`eombench.robots.snapping`): near-exact rotation entries go on their exact
values only where the result is still a rotation, every verb's robot is snapped (the count said), the switch leaves
the files as written, the engines agree with the files as written within 1e-9, and the formed equations shrink."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eombench.benchmarks.engines import get_engine
from eombench.graph import dag
from eombench.methods.registry import get_method
from eombench.robots import catalogue, snapping


def _rz(angle):
    c, s = math.cos(angle), math.sin(angle)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def test_a_quarter_turn_written_to_rounding_snaps_to_the_exact_rotation():
    R = _rz(1.5707963267948966)            # cos = 6.1e-17
    snapped, moved = snapping.snap_rotation(R)
    assert snapped == ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)) and moved == 2
    eighth, moved = snapping.snap_rotation(_rz(math.pi / 4 + 3e-12))
    assert eighth[0][0] == eighth[1][1] == math.sqrt(0.5) and moved == 4


def test_a_rotation_that_snapping_would_unmake_stays_as_written():
    c = 0.25 + 7.5e-11                     # about (1, 1, 1)/√3: R[0][0] = (1 + 2c)/3 = 0.5 + 5e-11, the rest generic
    s = math.sqrt(1 - c * c)
    u = 1 / math.sqrt(3)                   # Rodrigues: c 1 + (1 − c) u uᵀ + s [u]ₓ
    K = ((0, -u, u), (u, 0, -u), (-u, u, 0))
    R = tuple(tuple(c * (i == j) + (1 - c) * u * u + s * K[i][j] for j in range(3)) for i in range(3))
    assert abs(R[0][0] - 0.5) < snapping.ROTATION_TOLERANCE
    assert snapping.snap_rotation(R) == (R, 0)
    generic = _rz(0.3)
    assert snapping.snap_rotation(generic) == (generic, 0)


@pytest.mark.parametrize("name", ["iiwa", "ur5", "anymal_c"])
def test_every_verbs_robot_is_snapped_and_the_switch_leaves_the_file_as_written(name, monkeypatch):
    snapped = catalogue.get_robot(name)
    assert snapped.snapped > 0
    monkeypatch.setenv(snapping.VARIABLE, "off")
    written = catalogue.get_robot(name)
    assert written.snapped == 0 and written != snapped
    assert all(x == 0 or abs(x) > snapping.LENGTH_TOLERANCE for j in snapped.joints for x in j.origin_xyz)


@pytest.mark.parametrize("name", ["iiwa", "ur5", "anymal_c"])
def test_the_engines_agree_with_the_files_as_written(name, monkeypatch):
    snapped = catalogue.get_robot(name).numeric()
    monkeypatch.setenv(snapping.VARIABLE, "off")
    written = catalogue.get_robot(name).numeric()
    rng = np.random.default_rng(0)
    with get_engine("pinocchio")(snapped) as a, get_engine("pinocchio")(written) as b:
        for _ in range(5):
            q, qd = rng.uniform(-2, 2, snapped.dof), rng.uniform(-1.5, 1.5, snapped.dof)
            x, y = a.evaluate(q, qd), b.evaluate(q, qd)
            for term in ("M", "h", "g"):
                u, v = getattr(x, term), getattr(y, term)
                assert np.max(np.abs(u - v)) <= 1e-9 * max(np.max(np.abs(v)), 1e-12), (term, name)


def test_the_formed_equations_shrink(monkeypatch):
    def tau_ops(robot):
        formed = get_method("newton_euler").form(robot.numeric(), "symengine")
        graph = dag.with_zeros(formed.backend.graph(formed.residuals), [f"tau{k + 1}" for k in range(robot.dof)])
        return dag.count_operations(graph)[1]

    snapped = tau_ops(catalogue.get_robot("iiwa"))
    monkeypatch.setenv(snapping.VARIABLE, "off")
    assert snapped < tau_ops(catalogue.get_robot("iiwa"))
