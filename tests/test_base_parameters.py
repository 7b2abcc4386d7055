"""The base parameters (issue 36), found exactly: the textbook regrouping of a planar arm with its coefficients as
exact rationals, ``Y π = Y_b K π`` exactly at states the elimination never saw, the count equal to the numeric rank
of Pinocchio's stacked regressors on the catalogue's arms, ``eombench regressor`` and ``eombench.regressor``, and
bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import eombench
from eombench.benchmarks.harness.base_parameters import _Echelon, _exact_rows, base_parameters, study
from eombench.benchmarks.harness.regressor import regressor_expressions, regressor_terms
from eombench.graph.dag import _rational
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.inertial import inertial_parameters
from eombench.robots.model import Joint, Link, Robot, validate

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


def eombench_cli(*args, timeout=600):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)


def planar_arm(l1: float = 0.7) -> Robot:
    """Two links in the vertical x–y plane, joints about z, the second at ``(l1, 0, 0)`` in the first's frame."""
    inertia = ((0.01, 0.002, 0.001), (0.002, 0.02, 0.003), (0.001, 0.003, 0.025))
    links = (Link("base"), Link("one", 1.2, (0.3, 0.05, 0.02), inertia), Link("two", 0.8, (0.25, -0.04, 0.01), inertia))
    joints = (Joint("j1", "revolute", 0, 1), Joint("j2", "revolute", 1, 2, origin_xyz=(l1, 0.0, 0.0)))
    return validate(Robot("planar_arm", links, joints, gravity=(0.0, -9.81, 0.0)))


def test_the_planar_arm_has_the_textbook_regrouping_with_exact_coefficients():
    found = study(planar_arm(), "newton_euler", "sympy")
    base = found.base
    assert base.base_names == ("mc_1xR", "mc_1y", "I_1zzR", "mc_2x", "mc_2y", "I_2zz")
    l1 = Fraction(0.7)                                          # the exact rational of the file's float
    assert dict(base.merged(0)) == {10: l1}                     # mc_1x + l1 m_2 (Khalil & Dombre: MX1R)
    assert dict(base.merged(2)) == {10: l1 * l1}                # I_1zz + l1² m_2 (ZZ1R)
    assert base.unidentifiable == (0, 3, 4, 5, 6, 7, 8, 13, 14, 15, 16, 17, 18)
    assert base.regrouping(2) == "I_1zzR = I_1zz + 0.49 m_2"
    assert found.ok, [c for c in found.checks if not c.ok]


def test_y_pi_is_yb_k_pi_exactly_at_states_the_elimination_never_saw():
    robot = get_robot("puma560").numeric()
    formed = get_method("newton_euler").form(robot.exact(), "symengine", target="regressor")
    graph = formed.backend.graph(regressor_expressions(regressor_terms(formed)))
    P = inertial_parameters(robot)
    revolute = [j.is_revolute for j in robot.joints]
    base = base_parameters(graph, robot.dof, P.names, revolute, seed=1)
    other = base_parameters(graph, robot.dof, P.names, revolute, seed=2)
    assert other.base == base.base and other.K == base.K        # the same set and K from other states
    t, qd, qdd = (np.empty((2, robot.dof), dtype=object) for _ in range(3))
    rng = np.random.default_rng(99)
    for array in (t, qd, qdd):
        for index in np.ndindex(array.shape):
            array[index] = _rational(Fraction(int(rng.integers(-30, 31)), int(rng.integers(3, 11))))
    Y = _exact_rows(graph, robot.dof, P.count, revolute, t, qd, qdd)
    pi = [Fraction(int(rng.integers(-9, 10)), int(rng.integers(1, 7))) for _ in range(P.count)]
    K = base.K
    pi_b = [sum((k * p for k, p in zip(row, pi)), Fraction(0)) for row in K]
    for r in range(Y.shape[0]):
        full = sum((Fraction(int(y.numerator), int(y.denominator)) * p for y, p in zip(Y[r], pi)), Fraction(0))
        reduced = sum((Fraction(int(Y[r][j].numerator), int(Y[r][j].denominator)) * pb
                       for j, pb in zip(base.base, pi_b)), Fraction(0))
        assert full == reduced


def test_the_echelon_form_keeps_the_leftmost_independent_columns():
    echelon = _Echelon(4)
    assert echelon.add([Fraction(0), Fraction(2), Fraction(4), Fraction(1)])
    assert echelon.add([Fraction(0), Fraction(1), Fraction(2), Fraction(3)])
    assert not echelon.add([Fraction(0), Fraction(3), Fraction(6), Fraction(4)])       # the sum of the two
    assert sorted(echelon.rows) == [1, 3]
    assert echelon.rows[1] == [0, 1, 2, 0] and echelon.rows[3] == [0, 0, 0, 1]          # column 2 = 2 × column 1


ARMS = ("planar_2r", "scara", "stanford", "puma560", "ur5", "panda", "iiwa")


@pytest.mark.parametrize("arm", ARMS)
def test_the_count_equals_the_numeric_rank_of_pinocchios_regressors(arm):
    found = study(get_robot(arm))
    assert found.numeric.rank == found.base.count and found.numeric.base_rank == found.base.count
    assert found.numeric.regrouping_error < 1e-12 and found.pinocchio_difference < 1e-12
    assert found.ok, [c for c in found.checks if not c.ok]


def test_the_puma_560_has_36_base_parameters():
    """Seven per moving link less six of the first, whose axis is vertical: 7·6 − 6 (Mayeda, Yoshida & Osuka 1990)."""
    assert study(get_robot("puma560")).base.count == 36


def test_a_floating_base_and_a_read_off_on_casadi():
    found = study(get_robot("chain:2+floating"), "kane", "casadi")
    assert found.base_backend == "symengine" and found.ok and found.numeric.rank == found.base.count


def test_eombench_regressor_prints_the_base_parameters_and_json_says_the_same():
    done = eombench_cli("regressor", "planar_2r")
    assert done.returncode == 0, done.stderr
    assert "base parameters: 6" in done.stdout and "I_1zz + m_2" in done.stdout and "numeric rank" in done.stdout
    report = json.loads(eombench_cli("regressor", "planar_2r", "--method", "lagrange", "--json").stdout)
    assert report["count"] == 6 and report["index_base"] == 1 and report["ok"]
    assert [b["name"] for b in report["base_parameters"]][:3] == ["mc_1xR", "mc_1y", "I_1zzR"]
    assert report["base_parameters"][0]["regrouping"]["m_2"]["exact"] == "1"


@pytest.mark.parametrize(("args", "message"), [
    (("regressor", "fourbar"), "constraints (10.40)"),
    (("regressor", "planar_2r", "--method", "nope"), "nope"),
    (("regressor", "planar_2r", "--backend", "nope"), "--backend 'nope' is not known"),
    (("identify", "planar_2r", "--noise", "0,x"), "--noise"),
    (("identify", "planar_2r", "--samples", "1"), "--samples must be at least 2"),
])
def test_bad_input_is_one_line_and_exit_2(args, message):
    done = eombench_cli(*args)
    assert done.returncode == 2 and message in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_api_gives_y_yb_k_and_the_files_parameters():
    model = eombench.regressor("scara", method="newton_euler", backend="casadi")
    form = eombench.form("scara", method="newton_euler", backend="symengine")
    rng = np.random.default_rng(4)
    q, qd, qdd = (rng.uniform(-1, 1, (3, 4)) for _ in range(3))
    tau = form.tau(q, qd, qdd)
    assert np.allclose(np.einsum("sgj,j->sg", model.Y(q, qd, qdd), model.pi), tau, rtol=1e-12, atol=1e-12)
    assert np.allclose(np.einsum("sgb,b->sg", model.Yb(q, qd, qdd), model.pi_b), tau, rtol=1e-12, atol=1e-12)
    assert model.Y(q[0], qd[0], qdd[0]).shape == (4, 40) and model.K.shape == (len(model.base), 40)
    assert isinstance(model.K_exact, sp.Matrix) and model.ok and "base parameters" in repr(model)
    assert np.allclose(model.pi_b, np.array(model.K_exact, dtype=float) @ model.pi)
