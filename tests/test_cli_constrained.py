"""The commands on constrained robots (10.40): verify, references, derive, bench; and bad input, one line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

CONSOLE_SCRIPT = str(Path(sys.executable).parent / "eombench")


def eombench(*args, timeout=600):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, timeout=timeout)


def test_verify_fourbar_passes_with_every_method_and_the_engines():
    result = eombench("verify", "fourbar")
    assert result.returncode == 0, result.stderr
    assert "Constrained dynamics (10.40)" in result.stdout and "all checks hold" in result.stdout


def test_verify_an_mjcf_mechanism_as_json(tmp_path):
    """A four-bar written as MJCF with <equality><connect>: read back, every check, exit 0."""
    from eombench.robots.catalogue import get_robot
    from eombench.robots.export import to_mjcf

    path = tmp_path / "mechanism.xml"
    path.write_text(to_mjcf(get_robot("slider_crank").numeric()))
    result = eombench("verify", str(path), "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["ok"] and report["constrained"]["mobility"] == 1
    assert {e["engine"] for e in report["constrained"]["engines"]} == {"pinocchio", "mujoco", "pybullet"}
    ok_rows = [e for e in report["constrained"]["engines"] if e["status"] == "ok"]
    assert all(e["qdd"] <= 1e-9 for e in ok_rows if e["engine"] == "pinocchio")
    motion = report["constrained"]["motion"]
    assert motion["energy_drift"] <= motion["energy_bound"] and motion["constraint_drift"] <= motion["drift_bound"]


def test_references_puts_the_engines_accelerations_and_multipliers_side_by_side():
    result = eombench("references", "fourbar", "--states", "4", "--json")
    assert result.returncode == 0, result.stderr
    c = json.loads(result.stdout)["constrained"]
    assert c["rows"] == ["cut.x", "cut.y"]
    state = c["states"][0]
    assert set(state["engines"]) == {"pinocchio", "mujoco"} and "pybullet" in c["unsupported"]
    assert len(state["engines"]["pinocchio"]["qdd"]) == 3 and len(state["engines"]["mujoco"]["lam"]) == 2
    (pair,) = c["pairs"]
    assert pair["ok"] and 0 < pair["max_rel_qdd"] <= pair["tol"]


def test_derive_prints_the_constraint_jacobian_and_the_multiplier_terms():
    result = eombench("derive", "fourbar", "--method", "general_laws")
    assert result.returncode == 0, result.stderr
    assert "J_13 = l3*sin(q3)" in result.stdout
    assert "Q^r_3 = l3*lam1*sin(q3) - l3*lam2*cos(q3)" in result.stdout


BAD_URDF_CYCLE = """<robot name="cycle">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/>\
<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="b"><inertial><mass value="1"/>\
<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="c"><inertial><mass value="1"/>\
<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="j2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="j1"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""

FOURBAR_MJCF = """<mujoco model="fb">
 <worldbody>
  <site name="ground" pos="{ground} 0 0"/>
  <body name="crank"><joint name="j1" type="hinge" axis="0 0 1"/>
   <inertial pos="0.15 0 0" mass="1" diaginertia="0.001 0.01 0.01"/>
   <body name="coupler" pos="0.3 0 0"><joint name="j2" type="hinge" axis="0 0 1"/>
    <inertial pos="0.5 0 0" mass="1" diaginertia="0.002 0.08 0.08"/>
    <site name="coupler_end" pos="1 0 0"/>
    <body name="rocker" pos="1 0 0"><joint name="j3" type="hinge" axis="0 0 1"/>
     <inertial pos="0.4 0 0" mass="1" diaginertia="0.002 0.05 0.05"/>
     <site name="rocker_end" pos="0.8 0 0"/>
    </body>
   </body>
  </body>
 </worldbody>
 <equality>{equality}</equality>
</mujoco>
"""


@pytest.mark.parametrize("case,text,expected", [
    ("mimic cycle", BAD_URDF_CYCLE, "cycle"),
    ("unknown site", FOURBAR_MJCF.format(ground=1.0, equality='<connect site1="coupler_end" site2="nowhere"/>'),
     "nowhere"),
    ("cannot close", FOURBAR_MJCF.format(ground=9.0, equality='<connect site1="rocker_end" site2="ground"/>'),
     "cannot close"),
    ("no motion left", FOURBAR_MJCF.format(ground=1.0, equality='<weld site1="rocker_end" site2="ground"/>'),
     "leave no motion"),
])
def test_bad_constraints_are_one_line_and_exit_2(tmp_path, case, text, expected):
    path = tmp_path / ("robot.urdf" if text.startswith("<robot") else "robot.xml")
    path.write_text(text)
    result = eombench("verify", str(path))
    assert result.returncode == 2, (case, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in result.stderr, (case, result.stderr)


@pytest.mark.slow      # a bench of a mechanism on every backend (~17 s): make test-slow
def test_bench_on_a_mechanism_checks_the_constrained_accelerations(tmp_path):
    """Every method's cell on the four-bar, for every target: equivalent, with its KKT q̈ against Pinocchio's
    (qdd_vs_…)."""
    result = eombench("bench", "--robots", "fourbar", "--methods", "newton_euler,lagrange", "--backends",
                      "symengine,casadi", "--repeat", "1", "--out", str(tmp_path), "--quiet")
    assert result.returncode == 0, result.stderr
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    cells = [r for r in rows if r.get("kind") == "bench"]
    assert len(cells) == 4 * 3 and {r["target"] for r in cells} == {"canonical", "mhg", "tau"}
    for r in cells:
        assert r["equivalent"] is True and r["mobility"] == 1
        assert r["qdd_vs_pinocchio"] <= 1e-9 and 0 < r["qdd_vs_mujoco"] <= 2e-2
