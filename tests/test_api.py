"""The Python API (``eombench.form``, ``verify``, ``robot``, ``load``, ``report``): what a notebook gets, checked
against the textbook, against Pinocchio on a URDF written here (in no catalogue), and the README's example run as
written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import sympy as sp
from textbook_2r import planar_2r_textbook

import eombench
from eombench.errors import InputError

ROOT = Path(__file__).resolve().parent.parent

# A spatial arm of four joints written for this test (in no catalogue): revolute joints about tilted axes, a
# prismatic joint, placements with rotations, full inertia tensors with products of inertia, a fixed joint merged
# into its parent, and a root link the file attaches to nothing.
ARM_URDF = """<robot name="test_arm">
  <link name="base"><inertial><mass value="3"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
  </inertial></link>
  <link name="upper"><inertial><origin xyz="0.05 0.02 0.2" rpy="0.1 0.2 0.3"/><mass value="2.5"/>
    <inertia ixx="0.03" ixy="0.002" ixz="-0.001" iyy="0.025" iyz="0.003" izz="0.01"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.1 -0.01 0.03"/><mass value="1.5"/>
    <inertia ixx="0.01" ixy="-0.001" ixz="0.0005" iyy="0.012" iyz="0.001" izz="0.008"/></inertial></link>
  <link name="slide"><inertial><origin xyz="0 0 0.05"/><mass value="0.8"/>
    <inertia ixx="0.004" ixy="0" ixz="0.0002" iyy="0.005" iyz="0" izz="0.002"/></inertial></link>
  <link name="flange"><inertial><origin xyz="0.01 0 0"/><mass value="0.3"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="wrist"><inertial><origin xyz="0 0.02 0.01"/><mass value="0.4"/>
    <inertia ixx="0.0012" ixy="0.0001" ixz="0" iyy="0.001" iyz="0" izz="0.0008"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3" rpy="0 0 0.4"/><axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.1 0 0.4" rpy="0.3 -0.2 0.1"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="extend" type="prismatic"><parent link="fore"/><child link="slide"/>
    <origin xyz="0.2 0 0" rpy="0 1.2 0"/><axis xyz="0 0 1"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/>
  </joint>
  <joint name="mount" type="fixed"><parent link="slide"/><child link="flange"/><origin xyz="0 0 0.1" rpy="0.5 0 0"/>
  </joint>
  <joint name="twist" type="revolute"><parent link="flange"/><child link="wrist"/>
    <origin xyz="0.02 0 0.05" rpy="0 0 -0.7"/><axis xyz="0.3 0.4 0.866"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def arm_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("api") / "test_arm.urdf"
    path.write_text(ARM_URDF)
    return path


def _pinocchio(path: Path):
    model = pin.buildModelFromUrdf(str(path))
    return model, model.createData()


@pytest.mark.parametrize("method", ["newton_euler", "lagrange", "general_laws"])
def test_form_on_a_urdf_in_no_catalogue_gives_pinocchios_crba_and_rnea(arm_file, method):
    """The issue's test: ``eombench.form(FILE, method=…, backend="symengine").M(q)`` is Pinocchio's ``crba`` on the
    same file (its upper triangle, symmetrized), and ``tau`` its ``rnea``, ``g`` its generalized gravity, at seeded
    states; ``h`` is ``rnea(q, q̇, 0) − g``."""
    arm = eombench.form(str(arm_file), method=method, backend="symengine")
    assert arm.n == 4 and arm.backend == "symengine" and arm.method == method and arm.seconds > 0
    model, data = _pinocchio(arm_file)
    assert model.nq == 4
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = rng.uniform(-1.2, 1.2, 4), rng.uniform(-2, 2, 4), rng.uniform(-2, 2, 4)
        upper = pin.crba(model, data, q)
        crba = np.triu(upper) + np.triu(upper, 1).T
        np.testing.assert_allclose(arm.M(q), crba, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(arm.tau(q, qd, qdd), pin.rnea(model, data, q, qd, qdd), rtol=1e-11, atol=1e-11)
        gravity = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(arm.g(q), gravity, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(arm.h(q, qd), pin.rnea(model, data, q, qd, np.zeros(4)) - gravity,
                                   rtol=1e-11, atol=1e-11)
    batch = rng.uniform(-1, 1, (3, 4))
    assert arm.M(batch).shape == (3, 4, 4)
    np.testing.assert_allclose(arm.M(batch)[1], arm.M(batch[1]), rtol=0, atol=0)


@pytest.mark.parametrize("backend, kind", [("sympy", sp.MatrixBase), ("symengine", None), ("casadi", None)])
def test_form_gives_the_backends_matrices_in_the_documented_order(backend, kind):
    """``a[α, γ] = a_αγ``, ``Gamma[γ][α, β] = Γ_αβ,γ``, ``Q[γ] = Q_γ`` (0-based, as Python is), each the backend's
    own matrix, and equal to the textbook's planar elbow arm (Spong et al.)."""
    arm = eombench.form("planar_2r", method="newton_euler", backend=backend)
    robot = eombench.robot("planar_2r")
    a, G, Q = planar_2r_textbook(robot, [sp.Symbol("q1", real=True), sp.Symbol("q2", real=True)])
    names = {str(s): s for s in robot.parameters} | {"q1": sp.Symbol("q1", real=True), "q2": sp.Symbol("q2", real=True)}
    backend_of = arm.formed.backend
    if kind is not None:
        assert isinstance(arm.a, kind) and isinstance(arm.Q, kind) and isinstance(arm.Gamma[1], kind)
    else:
        assert type(arm.a).__module__.split(".")[0] == backend
    assert (arm.a.shape, arm.Q.shape, len(arm.Gamma), arm.Gamma[0].shape) == ((2, 2), (2, 1), 2, (2, 2))

    def same(entry, expected) -> bool:
        value = sp.sympify(str(backend_of.to_sympy(entry)), locals=names)
        return sp.simplify(sp.expand_trig(value - expected)) == 0

    for al in range(2):
        assert same(arm.Q[al], Q[al])
        for g in range(2):
            assert same(arm.a[al, g], a[al][g])
            for be in range(2):
                assert same(arm.Gamma[g][al, be], (G[al][be][g] + G[be][al][g]) / 2), (al, be, g)
    assert [str(s) for s in arm.q] == ["q1", "q2"] and [str(s) for s in arm.qd] == ["dq1", "dq2"]
    assert [str(s) for s in arm.qdd] == ["ddq1", "ddq2"] and len(arm.residuals) == 2


def test_the_numbers_follow_the_parameters_and_the_form_shows_itself_in_latex():
    arm = eombench.form("planar_2r", method="lagrange")
    defaults = {str(k): float(v) for k, v in arm.robot.parameters.items()}
    q = np.array([0.4, -0.3])
    M = arm.M(q)
    expected = sp.lambdify([sp.Symbol("q1", real=True), sp.Symbol("q2", real=True)],
                           arm.a.subs({s: defaults[str(s)] for s in arm.robot.parameters}))(*q)
    np.testing.assert_allclose(M, np.array(expected, dtype=float), rtol=1e-13)
    heavier = arm.M(q, parameters={"m2": 2 * defaults["m2"]})
    assert heavier[1, 1] > M[1, 1]
    with pytest.raises(ValueError, match="unknown parameter 'mass'"):
        arm.M(q, parameters={"mass": 1.0})
    with pytest.raises(ValueError, match="must have 2 entries"):
        arm.M([1.0, 2.0, 3.0])
    text = arm._repr_latex_()
    assert text.startswith("$$\\begin{aligned}") and text.endswith("\\end{aligned}$$")
    assert text.count("&=") == 2 and "\\ddot{q}_{1}" in text and "\\dot{q}_{1} \\dot{q}_{2}" in text
    assert "\\tau_{1}" in text and "\\tau_{2}" in text
    assert "formed in" in repr(arm)


def test_bad_input_is_the_input_error_the_verbs_raise():
    with pytest.raises(InputError, match="unknown robot 'nao'"):
        eombench.form("nao")
    with pytest.raises(InputError, match="unknown method 'hamilton'"):
        eombench.form("planar_2r", method="hamilton")
    with pytest.raises(InputError, match="backend 'maple' is not known"):
        eombench.form("planar_2r", backend="maple")
    assert "lagrange" in eombench.available_methods() and eombench.__version__


def test_verify_gives_the_verbs_report_as_dataframes():
    check = eombench.verify("planar_2r", methods=["lagrange", "newton_euler"], states=3)
    assert check.ok is True and check.failures == []
    assert list(check.pairs[["a", "b", "equal"]].itertuples(index=False, name=None)) == [
        ("lagrange", "newton_euler", True)]
    assert set(check.engines["engine"]) >= {"pinocchio", "mujoco", "pybullet"}
    assert (check.engines["max_rel_error"] <= 1e-9).all() and check.engines["ok"].all()
    page = check._repr_html_()
    assert "all checks hold" in page and page.count("<table") == 3


def test_load_and_report_are_the_stores_and_the_verbs_report(tmp_path):
    from test_reports import _synthetic_store

    folder = _synthetic_store(tmp_path / "store")
    frame = eombench.load(folder)
    assert len(frame) == len((folder / "results.jsonl").read_text().splitlines()) and "canonical_s" in frame
    written = eombench.report([folder], tmp_path / "report", formats=["html"])
    assert set(written) == {"html"} and written["html"].read_text().startswith("<!DOCTYPE html>")
    with pytest.raises(InputError, match="formats"):
        eombench.report([folder], tmp_path / "report", formats=["docx"])


def readme_example() -> str:
    """The Python block of the README's section "From Python", as written."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("### From Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs_as_written():
    code = readme_example()
    assert code.count("\n") == 6 and code.startswith("import eombench\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "Matrix([[I1 + I2" in done.stdout                                  # a, as sympy prints it
    assert re.search(r"^True\s", done.stdout, re.M), done.stdout              # the check holds
