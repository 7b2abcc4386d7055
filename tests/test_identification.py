"""Identification of the base parameters (issue 36): the exciting trajectory stays within the limits and its design
lowers the condition number of Y_b; zero noise recovers the base parameters from Pinocchio's torques to rounding;
noise is reported, not hidden; ``eombench identify`` writes a row the report shows with its figures; the base
regressor as generated C and NumPy against Pinocchio's regressor."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from eombench.benchmarks import codegen
from eombench.benchmarks.codegen import build
from eombench.benchmarks.harness.base_parameters import study
from eombench.benchmarks.harness.identification import Trajectory, identify
from eombench.benchmarks.harness.regressor import regressor_terms
from eombench.benchmarks.harness.states import position_ranges
from eombench.benchmarks.results.load import load_results
from eombench.methods.backends import get_backend
from eombench.methods.registry import get_method
from eombench.reports.site import write_report
from eombench.robots.catalogue import get_robot

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


@pytest.fixture(scope="module")
def scara():
    return identify(get_robot("scara"), noise=(0.0, 0.01), samples=120, iterations=25)


def test_the_trajectory_is_a_periodic_fourier_series_within_the_joints_limits(scara):
    trajectory = scara.trajectory
    t = np.linspace(0, 2 * np.pi / trajectory.omega, 400)
    q, qd, qdd = trajectory.at(t)
    lower, upper = position_ranges(get_robot("scara").numeric())
    assert np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9)
    for start, end in zip(trajectory.at(np.array([0.0])), trajectory.at(np.array([2 * np.pi / trajectory.omega]))):
        assert np.allclose(start, end)                                   # periodic: q, q̇, q̈ at T as at 0
    h = 1e-6                                                             # q̇, q̈ are q's derivatives
    ahead, behind = trajectory.at(t[1:2] + h)[0], trajectory.at(t[1:2] - h)[0]
    assert np.allclose((ahead - behind) / (2 * h), qd[1:2], atol=1e-6)
    assert Trajectory.of(trajectory.vector(), 4, trajectory.a.shape[1], trajectory.omega).vector().tolist() == \
        trajectory.vector().tolist()
    assert scara.condition < scara.condition_initial


def test_zero_noise_recovers_the_base_parameters_and_noise_is_reported(scara):
    recovered = scara.zero_noise()
    assert recovered["ok"] and recovered["relative"] < 1e-9, recovered
    zero, noisy = scara.estimates
    assert zero.noise == 0 and np.max(zero.residual_rms) < 1e-9 * np.max(zero.torque_rms)
    assert noisy.largest_error > 1e-6                                   # 1 % noise moves the estimates
    assert np.allclose(noisy.residual_rms, 0.01 * noisy.torque_rms, rtol=0.35)   # the residual is the noise


def test_eombench_identify_writes_a_row_the_report_shows(tmp_path):
    done = subprocess.run([CONSOLE_SCRIPT, "identify", "planar_2r", "--samples", "60", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "zero noise recovers the base parameters" in done.stdout and "condition number" in done.stdout
    row = json.loads((tmp_path / "identification.jsonl").read_text().splitlines()[-1])
    assert row["base_parameters"] == 6 and row["zero_noise"]["ok"]
    assert [e["noise"] for e in row["estimates"]] == [0, 0.01]
    frame = load_results([tmp_path])
    written = write_report(frame, tmp_path / "report", ("html", "md"))
    text = written["md"].read_text()
    assert "Identification of the base parameters" in text and "planar_2r · newton_euler on symengine" in text
    figures = {p.name for p in (tmp_path / "report" / "figures").iterdir()}
    assert any(name.endswith("_true.png") for name in figures) and any(name.endswith("_residuals.png")
                                                                        for name in figures)


@pytest.mark.parametrize("lang", ["c", "python"])
def test_the_base_regressor_is_generated_and_equals_pinocchios_columns(lang, tmp_path):
    robot = get_robot("stanford").numeric()
    backend = get_backend("casadi")
    method = get_method("kane")
    terms = codegen.evaluation_terms(method.form(robot, backend))
    base = study(robot, "kane", "casadi").base.base
    terms = codegen.with_base_regressor(terms, regressor_terms(method.form(robot, backend, target="regressor")), base)
    generated = codegen.generate(terms, lang)
    build.write(generated, tmp_path)
    if lang == "c":
        library = tmp_path / "libstanford.so"
        build.compile_shared(tmp_path / "stanford.c", library)
        evaluate = build.Library(library, "stanford")
        assert evaluate.base_parameters == len(base) and "int stanford_base_parameters(void)" in generated.files[
            "stanford.h"]
    else:
        evaluate = build.python_evaluator(build.load_python(tmp_path / "stanford.py"))
    result = build.check(robot, evaluate, base=base, states=5)
    assert result.passed and result.differences["base_regressor"] < 1e-12, result.differences
