"""The verbs about derivation methods: ``eombench methods``, ``derive`` and ``verify``.

In-process runs with Typer's ``CliRunner`` (stdout and stderr apart).  What
``derive`` prints is parsed back with sympy and compared with the textbook
equations of the planar elbow arm (``textbook_2r``); ``verify`` is run on
Newton–Euler alone where no other method is needed, and against a
deliberately wrong plugin (``tests/plugins``) to see it fail by name.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from plugins import use_entry_points
from test_cli_references import assert_one_line_error
from textbook_2r import planar_2r_textbook
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app
from eombench.methods.backends import SympyBackend
from eombench.methods.kinematics import coordinates
from eombench.robots.catalogue import get_robot

runner = CliRunner()

PLUGINS = dict(flipped_gravity="plugins.wrong_methods:FlippedGravity", broken="plugins.broken_plugin")
WIDE = {"COLUMNS": "250"}      # rich wraps table cells to the terminal width


def run(*args: str):
    return runner.invoke(app, list(args), env=WIDE)


# ---------------------------------------------------------------------------
# eombench methods
# ---------------------------------------------------------------------------

def test_methods_json_lists_every_method_with_its_availability():
    result = run("methods", "--json")
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)
    assert isinstance(rows, list) and rows
    methods = [r for r in rows if r["kind"] == "method"]
    peers = [r for r in rows if r["kind"] == "peer"]
    assert len(methods) + len(peers) == len(rows)
    for row in methods:
        assert set(row) == {"name", "title", "equations", "backends", "own_routes", "origin", "available", "error",
                            "kind"}
        assert row["backends"] == (["sympy", "symengine", "casadi"] if row["available"] else [])
        assert isinstance(row["equations"], list) and isinstance(row["available"], bool)
        assert (row["error"] is None) == row["available"]
    for row in peers:
        assert set(row) == {"name", "title", "kind", "backends", "targets", "terms", "routes", "default", "available",
                            "error"}
        assert row["targets"] and set(row["targets"]) <= {"mhg", "tau"} and row["backends"]    # no peer forms Γ
        assert set(row["routes"]) == set(row["targets"]) and all(row["routes"].values())
        assert (row["error"] is None) == row["available"]
    assert [r["name"] for r in peers if not r["default"]] == ["drake_manipulator_dynamics"]   # the labelled trap
    assert {"sympy_kane", "urdf2casadi", "adam_casadi"} <= {r["name"] for r in peers}
    (newton_euler,) = [r for r in rows if r["name"] == "newton_euler"]
    assert newton_euler["available"] and newton_euler["origin"] == "built-in"
    assert newton_euler["title"].startswith("Newton–Euler")
    assert "10.9" in newton_euler["equations"]


def test_methods_imports_no_peer_tool_and_names_each_methods_backends():
    """``eombench methods`` took 3 s because it imported every peer's tool (roboticstoolbox alone 1.3 s) to say
    whether it is there; it looks the packages up instead, so none of them is imported."""
    script = ("import sys\nfrom eombench.benchmarks.cli.app import main\ncode = main(['methods'])\n"
              "print(sorted(m for m in ('roboticstoolbox', 'adam', 'pydrake', 'urdf2casadi', 'sympy.physics.mechanics')"
              " if m in sys.modules), code)")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[] 0"
    header = next(line for line in done.stdout.splitlines() if "┃ name" in line)
    assert "backends" in header and re.search(r"│ newton_euler +│.*│ sympy, +│", done.stdout)
    assert "installed" in done.stdout


def test_verify_shows_a_robot_file_by_its_name_and_its_path_once(tmp_path):
    """``verify`` titled a file's robot by the URDF's robot name, ``bench`` by the full path; every verb shows it by
    its file name now, with the path once, in the header."""
    folder = tmp_path / "models"
    folder.mkdir()
    urdf = folder / "swing.urdf"
    urdf.write_text(_pendulum_urdf())
    result = run("verify", str(urdf), "--methods", "newton_euler", "--states", "2")
    assert result.exit_code == 0, result.output
    assert result.stdout.count(str(urdf)) == 1 and f"robot swing.urdf: {urdf}" in result.stdout
    assert "Methods on swing.urdf" in result.stdout and "pendulum_of_the_file" not in result.stdout


def _pendulum_urdf() -> str:
    return """<robot name="pendulum_of_the_file">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0 0 -0.5"/><mass value="2"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/></inertial></link>
  <joint name="swing" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""


def test_methods_lists_a_broken_plugin_as_unavailable_and_does_not_crash(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    table = run("methods")
    assert table.exit_code == 0, table.output
    assert "no: ImportError: this plugin needs the package 'not_installed_cas'" in table.stdout
    assert "flipped_gravity" in table.stdout and "newton_euler" in table.stdout
    assert table.stderr == ""
    rows = {r["name"]: r for r in json.loads(run("methods", "--json").stdout)}
    assert rows["broken"]["available"] is False
    assert rows["broken"]["origin"] == "entry point plugins.broken_plugin"
    assert rows["broken"]["error"].startswith("ImportError: ")
    assert rows["flipped_gravity"]["available"] is True


# ---------------------------------------------------------------------------
# eombench derive
# ---------------------------------------------------------------------------

def textbook_entries() -> tuple[dict, dict]:
    """The non-zero entries of the textbook (10.9) of ``planar_2r`` by their labels — the handout's, from 1, each
    ``Γ_αβ,γ`` under both its names —, and the names of the symbols."""
    robot = get_robot("planar_2r")
    q = coordinates(SympyBackend(), 2).q
    a, G, Q = planar_2r_textbook(robot, q)
    entries = {f"a_{i + 1}{j + 1}": a[i][j] for i in range(2) for j in range(2)}
    entries |= {f"Γ_{i + 1}{j + 1},{k + 1}": (G[i][j][k] + G[j][i][k]) / 2
                for i in range(2) for j in range(2) for k in range(2)}
    entries |= {f"Q_{k + 1}": Q[k] for k in range(2)}
    names = {str(s): s for s in [*robot.parameters, *q]}
    return {label: e for label, e in entries.items() if sp.simplify(e) != 0}, names


def assert_textbook(printed: dict[str, str]) -> None:
    expected, names = textbook_entries()
    assert set(printed) == set(expected)
    for label, text in printed.items():
        difference = sp.sympify(text, locals=names) - expected[label]
        assert sp.simplify(sp.expand_trig(difference)) == 0, (label, text)


def printed_entries(text: str) -> dict[str, str]:
    """``label = expression`` lines of derive's text, a line ``Γ_12,1 = Γ_21,1 = e`` giving both labels."""
    out = {}
    for line in text.splitlines():
        if re.match(r"(a|Γ|Q)_[0-9,]+ = ", line):
            *labels, expression = line.split(" = ")
            out |= dict.fromkeys(labels, expression)
    return out


def test_derive_text_prints_the_textbook_entries():
    result = run("derive", "planar_2r", "--method", "newton_euler")
    assert result.exit_code == 0, result.output
    assert "a_11 = " in result.stdout and "cos(q2)" in result.stdout
    assert "indices 1..n" in result.stdout
    assert_textbook(printed_entries(result.stdout))
    assert result.stderr == ""


def test_summing_what_derive_prints_gives_the_engines_coriolis_and_centrifugal_terms():
    """The issue's test: Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β over the printed entries (1-based, both names of Γ_12,γ) is
    Pinocchio's ``C(q, q̇) q̇``, and ``Σ_α a_αγ q̈^α − Q_γ`` its ``M q̈ + g``, at a random state of the robot with
    its default parameters."""
    from eombench.benchmarks.engines import get_engine

    result = run("derive", "planar_2r", "--method", "lagrange")
    assert result.exit_code == 0, result.output
    printed = printed_entries(result.stdout)
    robot = get_robot("planar_2r")
    rng = np.random.default_rng(4)
    q, qd, qdd = (rng.uniform(-1.5, 1.5, 2) for _ in range(3))
    values = {str(k): float(v) for k, v in robot.parameters.items()} | {"q1": q[0], "q2": q[1]}
    number = {label: float(sp.sympify(text).subs(values)) for label, text in printed.items()}
    entry = lambda label: number.get(label, 0.0)  # noqa: E731 - an entry derive leaves out is zero
    h = [sum(entry(f"Γ_{al}{be},{g}") * qd[al - 1] * qd[be - 1] for al in (1, 2) for be in (1, 2)) for g in (1, 2)]
    rest = [sum(entry(f"a_{al}{g}") * qdd[al - 1] for al in (1, 2)) - entry(f"Q_{g}") for g in (1, 2)]
    with get_engine("pinocchio")(robot.numeric()) as engine:
        pin = engine.evaluate(q, qd)
    np.testing.assert_allclose(h, pin.h, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rest, pin.M @ qdd + pin.g, rtol=1e-12, atol=1e-12)
    only_half = dict(printed)
    only_half.pop("Γ_21,1")                     # the old listing (α ≤ β only) would sum to another term
    assert sum(float(sp.sympify(only_half.get(f"Γ_{al}{be},1", "0")).subs(values)) * qd[al - 1] * qd[be - 1]
               for al in (1, 2) for be in (1, 2)) != pytest.approx(pin.h[0])


def test_derive_json_parses_to_the_textbook_entries():
    result = run("derive", "planar_2r", "--method", "newton_euler", "--format", "json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert (report["robot"], report["method"]) == ("planar_2r", "newton_euler")
    assert_textbook(report["entries"])


def test_derive_latex_is_an_align_environment():
    result = run("derive", "planar_2r", "--method", "newton_euler", "--format", "latex")
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "\\begin{align*}" in text and "\\end{align*}" in text
    assert text.index("\\begin{align*}") < text.index("a_{11} &= ") < text.index("\\end{align*}")
    assert "\\cos{\\left(q_{2} \\right)}" in text
    body = text[text.index("\\begin{align*}"):]
    assert all(line.startswith("%") for line in text[:text.index("\\begin{align*}")].splitlines())
    assert "\\Gamma_{12,1} = \\Gamma_{21,1} &= " in body
    assert body.count(" \\\\") == len(textbook_entries()[0]) - 1          # Γ_12,1 and Γ_21,1 on one line


# ---------------------------------------------------------------------------
# eombench verify
# ---------------------------------------------------------------------------

def test_verify_json_report_shape():
    result = run("verify", "planar_2r", "--methods", "newton_euler", "--states", "3", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert {"robot", "methods", "pairs", "engines", "identities", "ok"} <= set(report)
    assert report["robot"] == "planar_2r" and report["ok"] is True
    assert [(m["name"], m["status"]) for m in report["methods"]] == [("newton_euler", "ok")]
    assert report["pairs"] == []
    assert {e["engine"] for e in report["engines"]} == {"pinocchio", "mujoco", "pybullet"}
    for row in report["engines"]:
        assert {"method", "engine", "max_rel_error"} <= set(row)
        assert row["method"] == "newton_euler" and 0 <= row["max_rel_error"] <= 1e-9
    names = [c["name"] for c in report["identities"]]
    for start in ("affine in q̈", "a symmetric", "Γ = Christoffel symbols of a", "Ṁ − 2C skew-symmetric",
                  "a positive definite"):
        assert sum(n.startswith(start) for n in names) == 1, names
    for check in report["identities"]:
        assert {"method", "name", "ok"} <= set(check) and check["ok"] is True
    assert result.stderr == ""


def test_verify_pairs_have_their_keys(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    result = run("verify", "planar_2r", "--methods", "newton_euler,flipped_gravity", "--states", "2", "--json")
    assert result.exit_code == 1
    (pair,) = json.loads(result.stdout)["pairs"]
    assert {"a", "b", "equal", "max_rel_error"} <= set(pair)
    assert (pair["a"], pair["b"], pair["equal"]) == ("newton_euler", "flipped_gravity", False)


def test_verify_table_exit_0_when_everything_holds():
    result = run("verify", "planar_2r", "--methods", "newton_euler", "--states", "2")
    assert result.exit_code == 0, result.output
    assert "newton_euler" in result.stdout and "all checks hold" in result.stdout
    assert result.stderr == ""


def test_verify_a_wrong_method_exits_1_and_names_the_entry_on_stderr(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    result = run("verify", "planar_2r", "--methods", "newton_euler,flipped_gravity", "--states", "2")
    assert result.exit_code == 1
    assert "SOME CHECKS FAIL" in result.stdout
    sentences = result.stderr.splitlines()
    assert any(re.match(r"methods 'newton_euler' and 'flipped_gravity' disagree: Q_1 at state [0-9]+ \(q = ", s)
               for s in sentences), result.stderr
    assert any(s.startswith("method 'flipped_gravity' disagrees with pinocchio beyond tol 1e-09") for s in sentences)
    assert "Traceback" not in result.stderr


def test_verify_skips_a_broken_plugin_it_was_not_asked_for(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    result = run("verify", "planar_2r", "--methods", "newton_euler", "--states", "2", "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["ok"] is True


@pytest.mark.parametrize("args, fragments", [
    (["verify", "planar_2r", "--methods", "nope"], ["unknown method 'nope'", "newton_euler"]),
    (["verify", "planar_2r", "--methods", ","], ["--methods is empty"]),
    (["verify", "no_such_robot", "--methods", "newton_euler"], ["unknown robot 'no_such_robot'"]),
    (["verify", "planar_2r", "--methods", "newton_euler", "--states", "0"], ["--states"]),
    (["verify", "planar_2r", "--methods", "newton_euler", "--exact-states", "0"], ["--exact-states"]),
    (["verify", "planar_2r", "--methods", "newton_euler", "--tol", "0"], ["--tol"]),
    (["verify", "planar_2r", "--methods", "newton_euler", "--timeout", "-1"], ["--timeout"]),
    (["derive", "planar_2r", "--method", "newton_euler", "--format", "pdf"], ["--format 'pdf'"]),
    (["derive", "planar_2r", "--method", "nope"], ["unknown method 'nope'"]),
    (["derive", "no_such_robot", "--method", "newton_euler"], ["unknown robot 'no_such_robot'"]),
])
def test_bad_input_is_one_line_and_exit_2(args, fragments):
    assert_one_line_error(run(*args), *fragments)


def test_asking_for_an_unavailable_method_is_one_line_and_exit_2(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    assert_one_line_error(run("verify", "planar_2r", "--methods", "newton_euler,broken"),
                          "method 'broken' is unavailable: ImportError: this plugin needs")
    assert_one_line_error(run("derive", "planar_2r", "--method", "broken"), "method 'broken' is unavailable")
