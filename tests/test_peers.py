"""The peers (benchmarks/peers): the CasADi tools agree with eombench's methods through the same check,
a wrong convention is caught, a peer that cannot run is a row that says why."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from eombench.benchmarks import reduction
from eombench.benchmarks.bench import Cell, Plan, Runner, peer_comparison, summary
from eombench.benchmarks.peers import PEERS, NotApplicable, get_peer
from eombench.benchmarks.peers.casadi_peers import AdamCasadi, Urdf2casadiRNEA
from eombench.benchmarks.store import Store, load
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot

CASADI_PEERS = ["urdf2casadi", "urdf2casadi_crba", "adam_casadi"]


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
@pytest.mark.parametrize("peer, robot", [(p, r) for p in CASADI_PEERS for r in ("planar_2r", "puma560", "ur5")]
                         + [("urdf2casadi", "chain:4:7"), ("urdf2casadi_crba", "chain:4:7")])
def test_the_casadi_peers_give_newton_eulers_a_gamma_q(peer, robot):
    model = get_robot(robot).numeric()
    formed = get_peer(peer).form(model)
    assert formed.seconds > 0 and formed.import_seconds >= 0
    assert _disagreement(formed, model) < 1e-10


def test_adam_takes_a_tree_and_urdf2casadi_says_it_cannot():
    from handmade_robots import random_tree
    from eombench.robots.model import REVOLUTE

    robot = random_tree([0, 1, 1, 3], [REVOLUTE] * 4, seed=8, name="fork_rrrr").numeric()
    assert _disagreement(get_peer("adam_casadi").form(robot), robot) < 1e-10
    with pytest.raises(NotApplicable, match="branches"):
        get_peer("urdf2casadi").form(robot)


class _UpsideDown(Urdf2casadiRNEA):
    """urdf2casadi handed the gravity vector with the wrong sign (a convention slip a user can make)."""

    name = "urdf2casadi_upside_down"

    def _peer_form(self, robot):
        flipped = dataclasses.replace(robot, gravity=tuple(-g for g in robot.gravity))
        return super()._peer_form(flipped)


class _Transposed(AdamCasadi):
    """adam's joint block read with the wrong joint order."""

    name = "adam_reversed"

    def _residuals(self, robot, result):
        formed = super()._residuals(robot, result)
        formed.residuals = formed.residuals[::-1]
        return formed


@pytest.mark.parametrize("wrong", [_UpsideDown, _Transposed])
def test_a_peer_with_another_convention_is_caught(wrong):
    robot = get_robot("puma560").numeric()
    assert _disagreement(wrong().form(robot), robot, structure_may_fail=True) > 1e-3


def test_every_peer_says_what_it_forms_and_where():
    for name, cls in PEERS.items():
        assert cls.terms in ("τ", "M, h, g", "M, forcing"), name
        assert cls.backends and cls.title and cls.modules, name
    with pytest.raises(ValueError, match="casadi only"):
        get_peer("adam_casadi").form(get_robot("planar_2r").numeric(), "sympy")


def _run(plan: Plan, folder) -> list[dict]:
    with Store(folder) as store, cf.ThreadPoolExecutor(2) as pool:
        return Runner(plan, store, pool, 2).run()


def test_a_peer_whose_tool_does_not_import_is_an_unavailable_row_and_the_run_goes_on(tmp_path, monkeypatch):
    """The cell's process cannot import adam (a stand-in package that raises shadows it): its row says
    ``unavailable`` and why; the other cells of the run are not touched."""
    fake = tmp_path / "shadow" / "adam"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('adam is broken on this machine')\n")
    monkeypatch.setenv("PYTHONPATH", str(fake.parent))
    plan = Plan("bench", [[Cell("planar_2r", "adam_casadi", "casadi")], [Cell("planar_2r", "urdf2casadi", "casadi")],
                          [Cell("planar_2r", "newton_euler", "casadi")]], timeout=120, memory_mb=8000)
    rows = {r["method"]: r for r in _run(plan, tmp_path / "out")}
    assert rows["adam_casadi"]["status"] == "unavailable"
    assert "adam is broken" in rows["adam_casadi"]["error"] and "adam-robotics" in rows["adam_casadi"]["error"]
    assert rows["adam_casadi"]["terms"] == "M, h, g"
    assert rows["urdf2casadi"]["status"] == "ok" and rows["urdf2casadi"]["equivalent"] is True
    assert rows["newton_euler"]["status"] == "ok"
    frame = load(tmp_path / "out")
    table = summary(frame)
    comparison = peer_comparison(table).set_index("peer")
    assert comparison.loc["adam_casadi", "status"].startswith("unavailable")
    assert comparison.loc["urdf2casadi", "ours"] == "newton_euler on casadi"
    assert comparison.loc["urdf2casadi", "ours_terms"].startswith("τ")
    assert comparison.loc["urdf2casadi", "ratio"] > 0


def test_bench_runs_the_casadi_peers_beside_the_methods_and_prints_the_ratios(tmp_path):
    import subprocess

    script = str(Path(sys.executable).parent / "eombench")
    done = subprocess.run([script, "bench", "--robots", "planar_2r", "--methods", "newton_euler,urdf2casadi,adam_casadi",
                           "--backends", "casadi,symengine", "--out", str(tmp_path), "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "peer urdf2casadi (τ)" in done.stdout and "peer adam_casadi (M, h, g)" in done.stdout
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    peers = {r["method"]: r for r in rows if r["peer"]}
    assert set(peers) == {"urdf2casadi", "adam_casadi"}
    assert all(r["backend"] == "casadi" and r["equivalent"] is True and r["import_s"] is not None
               for r in peers.values())
    assert {r["backend"] for r in rows if r["method"] == "newton_euler"} == {"casadi", "symengine"}
