"""The findings: computed from the stores, with their numbers and the rows they rest on; absent where the stores
cannot support them; a different winner, a different sentence.  Stores are made for the purpose through the real
schema and store (:mod:`synthetic_stores`); the expected numbers are recomputed here from the rows written."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from synthetic_stores import evaluation_row, row, write, write_evaluation

from eombench.benchmarks.results.load import load_results
from eombench.reports import evaluation, findings, literature
from eombench.reports.render import fmt
from eombench.reports.site import build


def _found(folder, draw=False):
    frame = load_results(folder)
    return findings.compute(frame, evaluation.load(frame.attrs["evaluation"]), draw=draw)


def _kind(found, kind):
    return [f for f in found if f.kind == kind]


def _routes(nudge: float) -> list[dict]:
    """planar_2r, target mhg, two repetitions each: crba on casadi 10 ms, newton_euler on symengine 30 ms × nudge,
    lagrange on sympy 0.5 s; and a peer at 0.2 s."""
    rows = []
    for rep in (0, 1):
        rows += [row("planar_2r", "crba", "casadi", seconds=0.010 + 0.002 * rep, ops=50, repetition=rep),
                 row("planar_2r", "newton_euler", "symengine", seconds=(0.030 + 0.002 * rep) * nudge, ops=40,
                     repetition=rep),
                 row("planar_2r", "lagrange", "sympy", seconds=0.5 + 0.1 * rep, ops=200, repetition=rep),
                 row("planar_2r", "sympy_kane", "sympy", seconds=0.2, ops=30, repetition=rep)]
    return rows


def test_the_fastest_route_and_its_margin_come_from_the_rows_and_change_with_the_winner(tmp_path):
    (fast,) = _kind(_found(write(tmp_path / "a", _routes(1.0))), "fastest")
    # medians over the two repetitions, recomputed: crba 0.011 s, newton_euler 0.031 s, lagrange 0.55 s
    assert ("on planar_2r, crba on casadi in 0.011 s — " + f"{fmt(0.031 / 0.011, ',.3g')}× faster than the next "
            f"(newton_euler on symengine, 0.031 s) and {fmt(0.55 / 0.011, ',.3g')}× faster than the slowest "
            "(lagrange on sympy, 0.55 s) of 3 routes") in fast.text
    assert "M, h = C q̇ and g (--target mhg)" in fast.text and fast.rows == [("planar_2r-mhg", "planar_2r · M, h, g")]
    assert "sympy_kane" not in fast.text                       # a peer is not one of eombench's routes
    (other,) = _kind(_found(write(tmp_path / "b", _routes(0.1))), "fastest")    # newton_euler now 3.1 ms
    assert "on planar_2r, newton_euler on symengine in 0.0031 s" in other.text
    assert f"{fmt(0.011 / 0.0031, ',.3g')}× faster than the next (crba on casadi, 0.011 s)" in other.text
    assert other.text != fast.text


def test_the_smallest_equations_and_each_peer_like_with_like(tmp_path):
    found = _found(write(tmp_path, _routes(1.0) + [row("planar_2r", "crba", "casadi", "canonical", 0.001)]))
    (small,) = _kind(found, "smallest")
    assert "on planar_2r, sympy_kane with 30 operations, 6.67× fewer than the largest (lagrange on sympy, 200)" \
        in small.text
    (peer,) = _kind(found, "peer")
    # like with like: beside eombench's fastest route of mhg (crba, 0.011 s), not the faster canonical row (1 ms)
    assert peer.text.startswith("sympy_kane (sympy) beside eombench, like with like: for M, h, g, "
                                f"{fmt(0.2 / 0.011, ',.3g')}× the time of eombench's fastest route (planar_2r 0.2 s "
                                "against 0.011 s of crba on casadi)")
    assert f"{fmt(30 / 40, ',.3g')}× eombench's fewest operations after CSE" in peer.text
    assert peer.text.endswith("It is faster than no eombench route.")
    assert peer.rows == [("planar_2r-mhg-peers", "planar_2r · M, h, g · peers")]


def test_a_store_that_cannot_support_a_finding_has_none_of_it(tmp_path):
    lonely = write(tmp_path / "one", [row("puma560", "newton_euler", "casadi", "tau", 0.02, dof=6)])
    found = _found(lonely)
    assert [f.kind for f in found] == ["equivalence"]        # one route: no fastest, no smallest, no growth, ...
    killed = write(tmp_path / "killed", [row("puma560", m, "sympy", "mhg", None, status="timeout", dof=6)
                                         for m in ("lagrange", "kane")])
    assert _found(killed) == []
    page = build(load_results(killed), ["killed"])
    assert not page.findings and "Findings" not in [getattr(b, "text", "") for b in page.blocks]


def _chains(rows_per_n):
    rows = []
    for n in range(1, 9):
        rows += rows_per_n(n)
    return rows


def test_growth_exponents_with_their_intervals_beside_the_classic_complexities(tmp_path):
    wobble = {n: 1 + 0.05 * math.sin(n) for n in range(1, 9)}
    rows = _chains(lambda n: [row(f"chain:{n}", "newton_euler", "casadi", "canonical", 1e-3 * n ** 3 * wobble[n],
                                  dof=n, ops=100 * n ** 2 * wobble[n], kind="scale"),
                              row(f"chain:{n}", "newton_euler", "casadi", "tau", 1e-3 * n, dof=n, kind="scale",
                                  ops=281 * n * wobble[n], ops_equations_muls_after_cse=150 * n - 48,
                                  ops_equations_adds_after_cse=131 * n - 48)])
    found = _found(write(tmp_path, rows))
    growth = _kind(found, "growth")
    time = next(f for f in growth if f.text.startswith("Formation time") and "a, Γ, Q" in f.text)
    n = np.arange(3, 9)
    slope, _ = np.polyfit(np.log(n), np.log([1e-3 * k ** 3 * wobble[k] for k in n]), 1)   # least squares, recomputed
    fitted = re.search(r"newton_euler on casadi k = ([\d.]+) \[([\d.]+), ([\d.]+)\]", time.text)
    k, low, high = map(float, fitted.groups())
    assert k == round(slope, 2) and low < 3 < high
    assert "O(n) for the recursive Newton–Euler" in time.text and "O(n⁴)" in time.text
    assert time.rows == [("growth-canonical", "growth · a, Γ, Q")]
    size_tau = next(f for f in growth if f.text.startswith("Operations") and "τ" in f.text)
    assert re.search(r"newton_euler on casadi k = 1\.0\d \[[\d.]+, [\d.]+\] \(holds O\(n\)\)", size_tau.text)
    (published,) = _kind(found, "published")
    # at N = 6 the rows hold exactly the recursive Newton–Euler's 150n − 48 and 131n − 48
    assert "τ of a random 6-joint chain after CSE: newton_euler on casadi 852 multiplications and 738 additions" \
        in published.text
    assert "852 and 738 of the recursive Newton–Euler" in published.text and "66,271" not in published.text
    assert f"{literature.count(literature.INVERSE_DYNAMICS[2], 'multiplications', 6):,.0f}" in published.text


def test_the_stanford_arm_beside_kane_and_levinson(tmp_path):
    rows = [row("stanford", "newton_euler", "casadi", "tau", 0.02, dof=6, ops=500, ops_equations_muls_after_cse=300,
                ops_equations_adds_after_cse=200)]
    (published,) = _kind(_found(write(tmp_path, rows)), "published")
    assert ("stanford (n = 6): fewest from newton_euler on casadi, 300 multiplications and 200 additions, against "
            "Kane's dynamical equations, by hand (Kane & Levinson) 646 and 394 (quoted, not confirmed)"
            ) in published.text
    assert published.rows == [("stanford-tau", "stanford · τ")]


def test_the_equivalence_verdict_names_a_cell_that_fails(tmp_path):
    rows = _routes(1.0) + [row("planar_2r", "kane", "sympy", seconds=0.05, equivalent=False,
                               check="M[1,2]: 0.5 against Pinocchio's 0.25 at state 1")]
    (verdict,) = _kind(_found(write(tmp_path, rows)), "equivalence")
    assert verdict.text.startswith("Equivalence, M, h = C q̇ and g (--target mhg): 1 of 9 checked cells are NOT "
                                   "equivalent: planar_2r · kane on sympy · #1: M[1,2]: 0.5 against")
    assert "Pinocchio 1.0e-15, MuJoCo 2.0e-15, PyBullet 3.0e-15" in verdict.text
    assert ("failures", "failures") in verdict.rows
    good = _kind(_found(write(tmp_path / "good", _routes(1.0))), "equivalence")[0]
    assert "all 8 checked cells (3 methods and 1 peer, 1 robot) reduce to (10.9) and agree" in good.text


def test_the_generated_code_beside_pinocchio(tmp_path):
    rows = [evaluation_row("puma560", "pinocchio", "c++", "inverse_dynamics", "O3-native", 0.4),
            evaluation_row("puma560", "newton_euler", "casadi", "inverse_dynamics", "O2", 0.5, pinocchio_us=0.4),
            evaluation_row("puma560", "newton_euler", "casadi", "inverse_dynamics", "O3-native", 0.3,
                           pinocchio_us=0.4),
            evaluation_row("puma560", "lagrange", "symengine", "inverse_dynamics", "O3-native", 2.0, pinocchio_us=0.4)]
    (code,) = _kind(_found(write_evaluation(tmp_path, rows)), "evaluation")
    assert ("Generated C of τ (inverse_dynamics) beside Pinocchio's C++ rnea on the same states (× below 1: the "
            "generated code is faster): on puma560, newton_euler on casadi (O3-native) in 0.3 µs per state, 0.75× "
            "Pinocchio's 0.4 µs.") == code.text
    assert code.rows == [("evaluation-puma560", "evaluation · puma560")]


@pytest.mark.parametrize("draw", [True])
def test_every_finding_has_its_rows_and_they_are_anchors_of_the_report(tmp_path, draw):
    rows = _routes(1.0) + _chains(lambda n: [row(f"chain:{n}", "newton_euler", "casadi", "canonical", 1e-3 * n ** 2,
                                                 dof=n, ops=10 * n ** 2, kind="scale")])
    report = build(load_results(write(tmp_path, rows)), ["synthetic"])
    ids = {getattr(b, "id", None) for b in report.blocks}
    assert report.findings and [f.number for f in report.findings] == list(range(1, len(report.findings) + 1))
    for f in report.findings:
        assert f.rows and all(anchor in ids for anchor, _ in f.rows), (f.text, f.rows)
    assert sum(f.figure is not None for f in report.findings) >= 4


def test_the_work_beyond_the_output_names_the_methods_closest_to_and_farthest_from_their_floor(tmp_path):
    rows = []
    for method, seconds, floor in (("crba", 0.012, 0.01), ("newton_euler", 0.05, 0.01), ("lagrange", 0.4, 0.02)):
        for rep in (0, 1):
            rows.append(row("puma560", method, "symengine", seconds=seconds, floor_s=floor, repetition=rep, dof=6))
    rows.append(row("puma560", "sympy_kane", "sympy", seconds=1.0, floor_s=0.001, dof=6))     # a peer: not ranked
    (floor,) = _kind(_found(write(tmp_path / "a", rows)), "floor")
    assert "on symengine, crba at 1.2× its floor and lagrange at 20× (median of 3 methods 5×)" in floor.text
    assert "sympy_kane" not in floor.text and "Below 1" not in floor.text
    assert floor.rows == [("puma560-mhg", "puma560 · M, h, g")]
    without = [{**r, "floor_s": None} for r in rows]
    assert not _kind(_found(write(tmp_path / "b", without)), "floor")
