"""The peers (benchmarks/peers): the CasADi tools agree with eombench's methods through the same check,
a wrong convention is caught, a peer that cannot run is a row that says why."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from peer_checks import mhg_differences

from eombench.benchmarks.harness import reduction
from eombench.benchmarks.peers import PEERS, NotApplicable, Peer, get_peer
from eombench.benchmarks.peers.casadi_peers import AdamCasadi, Urdf2casadi
from eombench.benchmarks.results.analysis import peer_comparison, summary
from eombench.benchmarks.results.schema import TARGETS, TERMS
from eombench.benchmarks.results.store import Store, load
from eombench.benchmarks.runner.bench import Cell, Plan, Runner
from eombench.methods.base import MHG
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

CASADI_ROUTES = [("urdf2casadi", "tau"), ("urdf2casadi", "mhg"), ("adam_casadi", "mhg")]


def _states(n: int, count: int = 3, seed: int = 4):
    return np.random.default_rng(seed).uniform(-2.5, 2.5, (count, n))


def _disagreement(formed, robot, structure_may_fail: bool = False) -> float:
    """Largest relative difference of a, Γ, Q from newton_euler's (``inf`` when, with
    ``structure_may_fail``, the residuals are not even of form (10.9))."""
    q = _states(robot.dof)
    x, checks = reduction.float_reduction(formed, q)
    if structure_may_fail and not all(c.ok for c in checks):
        return float("inf")
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    y, _ = reduction.float_reduction(get_method("newton_euler").form(robot, "casadi"), q)
    return max(float(np.abs(getattr(x, k) - getattr(y, k)).max() / (1 + np.abs(getattr(y, k)).max()))
               for k in ("a", "gamma", "Q"))


# chain:4:7 has a prismatic joint, which adam 0.5 cannot take (its prismatic motion subspace is built from
# 3-vectors of zeros: 12 entries, and its CRBA stops on a dimension error); ur5 and the tree below are revolute
@pytest.mark.parametrize("peer, target, robot",
                         [(p, t, r) for p, t in CASADI_ROUTES for r in ("planar_2r", "puma560", "ur5")]
                         + [("urdf2casadi", "tau", "chain:4:7"), ("urdf2casadi", "mhg", "chain:4:7")])
def test_the_casadi_peers_give_newton_eulers_a_gamma_q(peer, target, robot):
    model = get_robot(robot).numeric()
    formed = get_peer(peer).form(model, target=target)
    assert formed.seconds > 0 and formed.import_seconds >= 0
    assert _disagreement(formed, model) < 1e-10
    if target == "mhg":                       # the M, h, g it hands over are newton_euler's, term by term
        q = _states(model.dof)
        assert max(mhg_differences(formed, model, q, _states(model.dof, seed=5)).values()) < 1e-10


def test_adam_takes_a_tree_and_urdf2casadi_says_it_cannot():
    from handmade_robots import random_tree

    from eombench.robots.model import REVOLUTE

    robot = random_tree([0, 1, 1, 3], [REVOLUTE] * 4, seed=8, name="fork_rrrr").numeric()
    assert _disagreement(get_peer("adam_casadi").form(robot), robot) < 1e-10
    for target in ("tau", "mhg"):
        with pytest.raises(NotApplicable, match="branches"):
            get_peer("urdf2casadi").form(robot, target=target)


def test_adams_prismatic_limit_is_found_by_a_probe_not_by_the_robots_name():
    """adam 0.5.0 builds a prismatic joint's motion subspace of 12 rows: a one-joint probe model finds it, and
    every robot with a prismatic joint is not applicable, whatever it is called; a revolute robot is."""
    from handmade_robots import slider

    for robot in (get_robot("scara").numeric(), get_robot("stanford").numeric(), slider()):
        with pytest.raises(NotApplicable, match="prismatic joint.*one-joint probe model.*incompatible dimensions"):
            get_peer("adam_casadi").form(robot, target="mhg")
    assert get_peer("adam_casadi").applicable(get_robot("ur5").numeric(), "mhg") is None


def test_a_peer_without_a_route_to_a_target_is_not_applicable_there_and_says_why():
    robot = get_robot("planar_2r").numeric()
    with pytest.raises(NotApplicable, match="no inverse dynamics with accelerations"):
        get_peer("adam_casadi").form(robot, target="tau")
    for name in PEERS:
        with pytest.raises(NotApplicable, match="Christoffel"):
            get_peer(name).form(robot, target="canonical")


class _UpsideDown(Urdf2casadi):
    """urdf2casadi handed the gravity vector with the wrong sign (a convention slip a user can make)."""

    name = "urdf2casadi_upside_down"

    def _peer_form(self, robot, target):
        flipped = dataclasses.replace(robot, gravity=tuple(-g for g in robot.gravity))
        return super()._peer_form(flipped, target)


class _Transposed(AdamCasadi):
    """adam's joint block read with the wrong joint order."""

    name = "adam_reversed"

    def _residuals(self, robot, result, target):
        formed = super()._residuals(robot, result, target)
        formed.residuals = formed.residuals[::-1]
        return formed


@pytest.mark.parametrize("wrong, target", [(_UpsideDown, "tau"), (_UpsideDown, "mhg"), (_Transposed, "mhg")])
def test_a_peer_with_another_convention_is_caught(wrong, target):
    robot = get_robot("puma560").numeric()
    assert _disagreement(wrong().form(robot, target=target), robot, structure_may_fail=True) > 1e-3


def test_every_peer_says_what_it_forms_and_where():
    for name, cls in PEERS.items():
        assert cls.routes and set(cls.routes) <= {"mhg", "tau"}, name          # no peer forms Γ
        assert all(cls.terms(t) == TERMS[t] for t in cls.routes) and cls.terms("canonical") is None, name
        assert cls.backends and cls.title and cls.modules, name
    with pytest.raises(ValueError, match="casadi only"):
        get_peer("adam_casadi").form(get_robot("planar_2r").numeric(), "sympy")


@pytest.mark.parametrize("name", [n for n, cls in PEERS.items() if cls.unavailable() is None])
def test_every_peer_forms_exactly_the_terms_of_each_of_its_targets(name):
    """What a peer hands over for a target is that target's terms and no other: ``M``, ``h``, ``g`` of the right
    shapes for ``mhg`` (equal to newton_euler's), none of them for ``tau`` (its residuals are τ − τ_drive, equal to
    newton_euler's inverse dynamics)."""
    robot = get_robot("planar_2r").numeric()
    q, qd = _states(2), _states(2, seed=9)
    for target in PEERS[name].routes:
        formed = get_peer(name).form(robot, target=target)
        assert _disagreement(formed, robot) < 1e-9, (name, target)
        if target == "mhg":
            assert max(mhg_differences(formed, robot, q, qd).values()) < 1e-9, name
        else:
            assert formed.mhg is None, name


class _TauThatIsMHG(Urdf2casadi):
    """A peer that, asked for τ, forms M, h and g and hands them over: another target's terms."""

    name = "urdf2casadi_mhg_for_tau"

    def _peer_form(self, robot, target):
        return super()._peer_form(robot, "mhg")

    def _residuals(self, robot, result, target):
        return super()._residuals(robot, result, "mhg")


class _MHGWithoutTerms(Urdf2casadi):
    """A peer that, asked for M, h, g, hands over only residuals."""

    name = "urdf2casadi_no_terms"

    def _residuals(self, robot, result, target):
        formed = super()._residuals(robot, result, target)
        formed.mhg = None
        return formed


@pytest.mark.parametrize("wrong, target, words", [(_TauThatIsMHG, "tau", "formed M, h, g for the tau target"),
                                                  (_MHGWithoutTerms, "mhg", "did not hand over M")])
def test_a_peer_that_forms_other_terms_than_its_targets_is_refused(wrong, target, words):
    with pytest.raises(RuntimeError, match=words):
        wrong().form(get_robot("planar_2r").numeric(), target=target)


def test_the_peer_contract_refuses_an_mhg_of_the_wrong_shape():
    class Short(Urdf2casadi):
        name = "urdf2casadi_short"

        def _residuals(self, robot, result, target):
            formed = super()._residuals(robot, result, target)
            formed.mhg = MHG(formed.mhg.M[:1], formed.mhg.h, formed.mhg.g)
            return formed

    assert issubclass(Short, Peer)
    with pytest.raises(RuntimeError, match="did not hand over M"):
        Short().form(get_robot("planar_2r").numeric(), target="mhg")


def _run(plan: Plan, folder) -> list[dict]:
    with Store(folder) as store, cf.ThreadPoolExecutor(2) as pool:
        return Runner(plan, store, pool, 2).run()


def test_a_peer_whose_tool_does_not_import_is_an_unavailable_row_and_the_run_goes_on(tmp_path, monkeypatch):
    """The cell's process cannot import adam (a stand-in package that raises shadows it): its row says
    ``unavailable`` and why, and so do the later repetitions of its group without a process; the other
    cells of the run are not touched."""
    fake = tmp_path / "shadow" / "adam"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('adam is broken on this machine')\n")
    monkeypatch.setenv("PYTHONPATH", str(fake.parent))
    plan = Plan("bench", [[Cell("planar_2r", "adam_casadi", "casadi", r, "mhg") for r in range(2)],
                          [Cell("planar_2r", "urdf2casadi", "casadi", 0, "mhg")],
                          [Cell("planar_2r", "newton_euler", "casadi", 0, "mhg")]], timeout=120, memory_mb=8000)
    rows = _run(plan, tmp_path / "out")
    adam = [r for r in rows if r["method"] == "adam_casadi"]
    assert [r["status"] for r in adam] == ["unavailable", "unavailable"]
    assert all("adam is broken" in r["error"] and "adam-robotics" in r["error"] for r in adam)
    assert all(r["terms"] == "M, h, g" for r in adam)
    others = {r["method"]: r for r in rows if r["method"] != "adam_casadi"}
    assert others["urdf2casadi"]["status"] == "ok" and others["urdf2casadi"]["equivalent"] is True
    assert others["newton_euler"]["status"] == "ok"
    frame = load(tmp_path / "out")
    comparison = peer_comparison(summary(frame)).set_index("peer")
    assert comparison.loc["adam_casadi", "status"].startswith("unavailable")
    assert comparison.loc["urdf2casadi", "ours"] == "newton_euler on casadi"
    assert comparison.loc["urdf2casadi", "terms"] == "M, h, g"
    assert comparison.loc["urdf2casadi", "ratio"] > 0


def test_a_peer_with_no_route_to_the_target_is_refused_without_a_process(tmp_path):
    """No peer forms Γ: its canonical cells are ``not applicable`` rows written by the parent, with the reason."""
    plan = Plan("bench", [[Cell("planar_2r", "drake_symbolic", "drake", r, "canonical") for r in range(3)]],
                timeout=120, memory_mb=8000)
    rows = _run(plan, tmp_path / "out")
    assert [r["status"] for r in rows] == ["not applicable"] * 3
    assert all("Christoffel" in r["error"] and r["terms"] == "a, Γ, Q" and r["wall_s"] is None for r in rows)


def test_a_run_whose_every_row_is_not_applicable_says_so_and_exits_zero(tmp_path):
    """urdf2casadi cannot take a floating base: the run's only rows are refusals, and its summary is their one
    line, not a table (nor a crash on an empty one)."""
    import subprocess

    script = str(Path(sys.executable).parent / "eombench")
    done = subprocess.run([script, "bench", "--robots", "iris", "--methods", "urdf2casadi", "--target", "tau",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "not applicable: urdf2casadi" in done.stdout
    assert "base floats" in done.stdout and "equations s" not in done.stdout


def test_scale_with_a_peer_that_cannot_form_its_target_says_so_in_its_summary(tmp_path):
    """`scale` runs every peer by default; on the canonical target none can form: its row says "not applicable",
    and the summary prints (its count columns are NaN there, which once broke their integer format)."""
    import subprocess

    script = str(Path(sys.executable).parent / "eombench")
    done = subprocess.run([script, "scale", "--n", "1..2", "--methods", "newton_euler,urdf2casadi", "--backends",
                           "symengine", "--out", str(tmp_path), "--quiet"], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "COLUMNS": "250"})
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert "not applicable at N" in done.stdout and "Growth with the number of joints" in done.stdout


def _bench(tmp_path, *args):
    import subprocess

    script = str(Path(sys.executable).parent / "eombench")
    return subprocess.run([script, "bench", "--out", str(tmp_path), "--quiet", *args],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_bench_runs_the_peers_beside_the_methods_and_compares_only_rows_of_one_target(tmp_path):
    done = _bench(tmp_path, "--robots", "planar_2r", "--methods", "newton_euler,urdf2casadi,adam_casadi",
                  "--backends", "casadi,symengine", "--target", "mhg,tau", "--repeat", "1")
    assert done.returncode == 0, done.stderr
    assert re.search(r"peer urdf2casadi \(τ\) .*× the time of eombench's fastest τ, newton_euler on", done.stdout)
    assert re.search(r"peer urdf2casadi \(M, h, g\) .*× the time of eombench's fastest M, h, g, newton_euler",
                     done.stdout)
    assert re.search(r"peer adam_casadi \(M, h, g\) .*fastest M, h, g", done.stdout)
    assert "adam's KinDynComputations forms no inverse dynamics" in done.stdout       # its tau row
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    for r in rows:                                     # every row forms its target's terms
        assert r["terms"] == TERMS[r["target"]], r
    peers = {(r["method"], r["target"]): r for r in rows if r["peer"]}
    assert set(peers) == {("urdf2casadi", "tau"), ("urdf2casadi", "mhg"), ("adam_casadi", "tau"),
                          ("adam_casadi", "mhg")}
    assert peers["adam_casadi", "tau"]["status"] == "not applicable"
    ran = [r for key, r in peers.items() if key != ("adam_casadi", "tau")]
    assert all(r["backend"] == "casadi" and r["equivalent"] is True and r["import_s"] is not None for r in ran)
    assert peers["urdf2casadi", "mhg"]["mhg_s"] == peers["urdf2casadi", "mhg"]["equations_s"] > 0
    ours = [r for r in rows if r["method"] == "newton_euler" and r["target"] == "mhg"]
    assert ours and all(r["mhg_s"] >= r["equations_s"] > 0 and r["ops_M_after_cse"] > 0 for r in ours)
    assert {r["target"] for r in rows} == {"mhg", "tau"}
    assert set(TARGETS) >= {r["target"] for r in rows}


@pytest.mark.slow      # a bench with a crashing peer (~11 s): make test-slow
def test_a_peers_crash_is_its_row_and_a_line_not_the_runs_exit_code(tmp_path, monkeypatch):
    """urdf2casadi crashes in its formation here (a stand-in that raises shadows it): bench exits 0, the row is
    an error and the summary says so; with --strict-peers the same crash fails the run."""
    fake = tmp_path / "shadow" / "urdf2casadi"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "urdfparser.py").write_text("class URDFparser:\n    def __init__(self, func_opts=None):\n"
                                        "        raise RuntimeError('urdf2casadi broke on this model')\n")
    monkeypatch.setenv("PYTHONPATH", str(fake.parent))
    args = ("--robots", "planar_2r", "--methods", "newton_euler,urdf2casadi", "--backends", "casadi",
            "--target", "tau", "--repeat", "1")
    done = _bench(tmp_path / "a", *args)
    assert done.returncode == 0, done.stderr
    assert "urdf2casadi broke on this model" in done.stdout and "--strict-peers counts it" in done.stdout
    rows = {r["method"]: r for r in map(json.loads, (tmp_path / "a" / "results.jsonl").read_text().splitlines())}
    assert rows["urdf2casadi"]["status"] == "error" and rows["newton_euler"]["equivalent"] is True
    strict = _bench(tmp_path / "b", *args, "--strict-peers")
    assert strict.returncode == 1 and "urdf2casadi broke on this model" in strict.stdout
