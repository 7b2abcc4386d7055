"""``eombench robots`` and ``eombench references``, and the cross-check behind the latter.

In-process runs use Typer's ``CliRunner`` (stdout and stderr captured apart);
two tests run the installed console script in a subprocess, where nothing can
be mocked: exit codes, streams and the absence of any native-library banner
are the real ones.
"""

from __future__ import annotations

import importlib.metadata
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import typer
from handmade_robots import spatial_chain
from typer.testing import CliRunner

from eombench.benchmarks.cli.app import app, main
from eombench.benchmarks.engines import ENGINES
from eombench.benchmarks.harness.references import cross_check, disagreements
from eombench.robots.catalogue import get_robot, list_robots
from eombench.robots.export import to_urdf

runner = CliRunner()

REPORT_KEYS = {"robot", "dof", "base", "states", "seed", "tol", "engines", "pairs", "ok"}
PAIR_KEYS = {"a", "b", "max_rel_M", "max_rel_h", "max_rel_g"}
ENGINE_NAMES = ("pinocchio", "mujoco", "pybullet", "drake")
ENGINE_PAIRS = list(itertools.combinations(ENGINE_NAMES, 2))


def run(*args: str):
    return runner.invoke(app, list(args))


def assert_one_line_error(result, *fragments: str) -> None:
    """Exit 2, nothing on stdout, exactly one line ``eombench: error: ...`` on stderr, no traceback."""
    assert result.exit_code == 2, result.output
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("eombench: error: ")
    assert "Traceback" not in result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


class PerturbedMassMatrix(ENGINES["pybullet"]):
    """A deliberately wrong engine: PyBullet with M scaled by (1 + 1e-6)."""

    def _mass_matrix(self, q):
        return (1 + 1e-6) * super()._mass_matrix(q)


# ---------------------------------------------------------------------------
# cross_check
# ---------------------------------------------------------------------------

def test_cross_check_report_shape_and_agreement():
    report = cross_check(spatial_chain(), states=4, seed=3)
    assert set(report) == REPORT_KEYS
    assert (report["robot"], report["dof"], report["states"], report["seed"], report["tol"]) == (
        "spatial_rpr", 3, 4, 3, 1e-9)
    assert [engine["name"] for engine in report["engines"]] == list(ENGINE_NAMES)
    assert [(pair["a"], pair["b"]) for pair in report["pairs"]] == ENGINE_PAIRS
    for pair in report["pairs"]:
        assert PAIR_KEYS <= set(pair)
        assert all(0.0 <= pair[f"max_rel_{q}"] <= 1e-9 for q in "Mhg")
    assert report["ok"] is True
    assert disagreements(report) == []
    assert cross_check(spatial_chain(), states=4, seed=3) == report


def test_cross_check_finds_a_wrong_engine(monkeypatch):
    monkeypatch.setitem(ENGINES, "pybullet", PerturbedMassMatrix)
    report = cross_check(spatial_chain(), states=3)
    by_pair = {(pair["a"], pair["b"]): pair for pair in report["pairs"]}
    assert by_pair["pinocchio", "mujoco"]["ok"] and by_pair["pinocchio", "drake"]["ok"]
    assert by_pair["mujoco", "drake"]["ok"]
    wrong = [("pinocchio", "pybullet"), ("mujoco", "pybullet"), ("pybullet", "drake")]
    for a, b in wrong:
        pair = by_pair[a, b]
        # (1 + ε) M against M: relative difference ε / (1 + ε)
        assert pair["max_rel_M"] == pytest.approx(1e-6 / (1 + 1e-6), rel=1e-9)
        assert pair["max_rel_h"] < 1e-12 and pair["max_rel_g"] < 1e-12
        assert not pair["ok"]
    assert report["ok"] is False
    assert disagreements(report) == [
        f"{a} and {b} disagree on M: largest relative difference 1e-06 > tol 1e-09" for a, b in wrong]


@pytest.mark.parametrize("arguments, message", [
    (dict(states=0), "positive integer"),
    (dict(tol=-1.0), "non-negative"),
    (dict(tol=float("nan")), "non-negative"),
    (dict(engines=("pinocchio",)), "at least two distinct engines"),
    (dict(engines=("mujoco", "mujoco")), "at least two distinct engines"),
])
def test_cross_check_rejects_bad_arguments(arguments, message):
    with pytest.raises(ValueError, match=message):
        cross_check(spatial_chain(), **arguments)


# ---------------------------------------------------------------------------
# eombench references
# ---------------------------------------------------------------------------

def test_references_json_on_a_catalogue_robot():
    result = run("references", "planar_2r", "--states", "3", "--seed", "5", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert set(report) == REPORT_KEYS
    assert (report["robot"], report["dof"], report["states"], report["seed"]) == ("planar_2r", 2, 3, 5)
    assert report["engines"] == [{"name": name, "version": importlib.metadata.version(distribution)}
                                 for name, distribution in (("pinocchio", "pin"), ("mujoco", "mujoco"),
                                                            ("pybullet", "pybullet"), ("drake", "drake"))]
    assert [(pair["a"], pair["b"]) for pair in report["pairs"]] == ENGINE_PAIRS
    assert report["ok"] is True
    assert report == cross_check(get_robot("planar_2r"), states=3, seed=5)


def test_references_table_on_a_urdf_file(tmp_path):
    path = tmp_path / "spatial.urdf"
    path.write_text(to_urdf(spatial_chain()))
    result = run("references", str(path), "--states", "2")
    assert result.exit_code == 0, result.output
    for a, b in ENGINE_PAIRS:
        assert f"{a} / {b}" in result.stdout
    assert "all engine pairs agree within tol 1e-09" in result.stdout
    assert result.stderr == ""


def test_references_exits_1_and_names_the_pair_and_the_term(monkeypatch):
    monkeypatch.setitem(ENGINES, "pybullet", PerturbedMassMatrix)
    result = run("references", "chain:3", "--states", "2", "--json")
    assert result.exit_code == 1
    assert json.loads(result.stdout)["ok"] is False
    assert result.stderr.splitlines() == [
        f"eombench: {a} and {b} disagree on M: largest relative difference 1e-06 > tol 1e-09"
        for a, b in (("pinocchio", "pybullet"), ("mujoco", "pybullet"), ("pybullet", "drake"))]
    table = run("references", "chain:3", "--states", "2")
    assert table.exit_code == 1
    assert "DISAGREE" in table.stdout and "pinocchio and pybullet disagree on M" in table.stdout


def test_references_tolerance_decides_the_verdict(monkeypatch):
    monkeypatch.setitem(ENGINES, "pybullet", PerturbedMassMatrix)
    assert run("references", "chain:3", "--states", "2", "--tol", "1e-5").exit_code == 0


MALFORMED_URDF = '<robot name="broken"><link name="base"><inertial><mass value="one"/></inertial></link></robot>'


@pytest.mark.parametrize("case", ["unknown name", "missing file", "malformed urdf", "not xml", "bad chain",
                                  "zero states", "negative states", "negative tol"])
def test_references_bad_input_is_one_line_and_exit_2(case, tmp_path):
    broken, garbage = tmp_path / "broken.urdf", tmp_path / "garbage.urdf"
    broken.write_text(MALFORMED_URDF)
    garbage.write_text("this is not XML <")
    args, fragments = {
        "unknown name": (["no_such_robot"], ["unknown robot 'no_such_robot'", "iiwa"]),
        "missing file": ([str(tmp_path / "missing.urdf")], ["missing.urdf"]),
        "malformed urdf": ([str(broken)], ["broken.urdf"]),
        "not xml": ([str(garbage)], ["garbage.urdf"]),
        "bad chain": (["chain:0"], ["chain:0"]),
        "zero states": (["iiwa", "--states", "0"], ["--states must be at least 1, got 0"]),
        "negative states": (["iiwa", "--states", "-3"], ["--states must be at least 1, got -3"]),
        "negative tol": (["iiwa", "--tol", "-1e-9"], ["--tol"]),
    }[case]
    assert_one_line_error(run("references", *args), *fragments)


@pytest.mark.parametrize("args", [["references"], ["references", "iiwa", "--states", "many"],
                                  ["references", "iiwa", "--no-such-option"], ["no-such-verb"]])
def test_usage_errors_exit_2_in_one_line_that_names_the_verb_and_its_help(args):
    result = run(*args)
    assert result.exit_code == 2
    assert result.stdout == ""
    assert "Traceback" not in result.stderr and "Usage:" not in result.stderr
    [line] = result.stderr.splitlines()
    verb = "eombench references" if args[0] == "references" else "eombench"
    assert line.startswith(f"eombench: error: {verb}: ") and line.endswith(f"; see '{verb} --help'"), line


def test_a_bare_eombench_still_prints_its_help():
    result = run()
    assert result.exit_code == 2 and "Usage: eombench" in result.output and "Commands" in result.output


def test_an_engine_that_does_not_import_is_reported_in_one_line(monkeypatch):
    from eombench.benchmarks.engines import EngineUnavailable, _engine_class

    placeholder = _engine_class("mujoco", "no_such_engine_module", "MujocoEngine", "mujoco")
    with pytest.raises(EngineUnavailable, match="reference engine 'mujoco' is not available .*pip install mujoco"):
        placeholder(spatial_chain())
    monkeypatch.setitem(ENGINES, "mujoco", placeholder)
    assert_one_line_error(run("references", "chain:2"), "reference engine 'mujoco' is not available")


def test_drake_not_installed_is_left_out_with_its_reason(monkeypatch):
    """Drake is optional (the ``peers`` extra): without it, the other three are compared and the report says why
    Drake is not there; with only one other engine left, the one line names both reasons."""
    from eombench.benchmarks.engines import _engine_class, pinocchio_engine

    placeholder = _engine_class("drake", "no_such_engine_module", "DrakeEngine", "drake", optional=True)
    monkeypatch.setitem(ENGINES, "drake", placeholder)
    result = run("references", "chain:3", "--states", "2", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert [engine["name"] for engine in report["engines"]] == ["pinocchio", "mujoco", "pybullet"]
    assert list(report["skipped"]) == ["drake"] and report["ok"] is True
    assert "reference engine 'drake' is not available" in report["skipped"]["drake"]
    assert "pip install drake" in report["skipped"]["drake"]
    assert "drake: left out (" in run("references", "chain:3", "--states", "2").stdout
    monkeypatch.setattr(pinocchio_engine, "available_memory", lambda: 24_000_000_000)
    assert_one_line_error(run("references", "chain:1000"), "pinocchio cannot take a model of 1000",
                          "pybullet cannot take a model of 1000", "reference engine 'drake' is not available",
                          "fewer than two engines can take it")


def test_main_returns_the_exit_status(capsys):
    assert main(["references", "no_such_robot"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("eombench: error: unknown robot")
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"eombench {importlib.metadata.version('eombench')}"


# ---------------------------------------------------------------------------
# eombench robots
# ---------------------------------------------------------------------------

def test_robots_json_is_the_catalogue_with_integer_dofs_and_the_families_apart():
    result = run("robots", "--json")
    assert result.exit_code == 0
    shown = json.loads(result.stdout)
    assert shown == list_robots()
    assert shown["robots"] and all(isinstance(r["dof"], int) and not isinstance(r["dof"], bool)
                                   for r in shown["robots"])
    assert "chain:N" not in [r["name"] for r in shown["robots"]]
    assert shown["families"] == [{**shown["families"][0], "name": "chain:N", "dof": None, "family": True}]


def test_robots_table_names_every_robot_and_family():
    result = run("robots")
    assert result.exit_code == 0
    catalogue = list_robots()
    for robot in catalogue["robots"] + catalogue["families"]:
        assert robot["name"] in result.stdout
    puma = next(line for line in result.stdout.splitlines() if "puma560" in line)
    assert "│   6 │" in puma
    chain = next(line for line in result.stdout.splitlines() if "chain:N" in line)
    assert "│   N │" in chain


def test_robots_piped_at_80_columns_keeps_every_path_whole():
    """In a pipe (80 columns) the source column would be ~24 wide and fold the paths inside their words; the sources
    follow the table there, one robot a row, wrapped between words only."""
    done = subprocess.run([sys.executable, "-m", "eombench.benchmarks.cli", "robots"], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "COLUMNS": "80"})
    assert done.returncode == 0, done.stderr
    assert max(len(line) for line in done.stdout.splitlines()) <= 80
    catalogue = list_robots()
    paths = [w for r in catalogue["robots"] + catalogue["families"] for w in r["source"].split() if "/" in w]
    assert len(paths) >= 15
    words = {w for line in done.stdout.splitlines() for w in line.split()}
    assert [p for p in paths if p not in words] == []


# ---------------------------------------------------------------------------
# Help texts
# ---------------------------------------------------------------------------

def test_every_verb_and_option_has_help():
    group = typer.main.get_command(app)
    assert group.help
    for name, command in group.commands.items():
        assert command.help and command.short_help is not False, name
        for parameter in command.params:
            if parameter.name != "help":
                assert getattr(parameter, "help", None), f"{name} {parameter.name} has no help"
    result = run("references", "--help")
    assert result.exit_code == 0
    for option in ("--states", "--seed", "--tol", "--json", "ROBOT"):
        assert option in result.stdout


# ---------------------------------------------------------------------------
# The real console script
# ---------------------------------------------------------------------------

CONSOLE_SCRIPT = Path(sys.executable).parent / "eombench"


@pytest.mark.skipif(not CONSOLE_SCRIPT.exists(), reason="the eombench console script is not installed")
def test_console_script_json_is_alone_on_stdout():
    done = subprocess.run([str(CONSOLE_SCRIPT), "references", "scara", "--states", "2", "--json"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)  # the whole of stdout is one JSON document
    assert report["robot"] == "scara" and report["ok"] is True
    assert done.stderr == ""  # not even PyBullet's build banner


@pytest.mark.skipif(not CONSOLE_SCRIPT.exists(), reason="the eombench console script is not installed")
def test_console_script_bad_robot_is_one_line_and_exit_2(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text(MALFORMED_URDF)
    done = subprocess.run([str(CONSOLE_SCRIPT), "references", str(broken)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert done.stdout == ""
    assert len(done.stderr.splitlines()) == 1 and done.stderr.startswith("eombench: error: ")
    assert "Traceback" not in done.stderr
