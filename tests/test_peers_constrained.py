"""The sympy.physics.mechanics peers on constrained robots (10.40): LagrangesMethod with ``hol_coneqs`` gives the
full (10.40) with its multipliers, KanesMethod with dependent coordinates and speeds the reduced equations.

* ``sympy_lagrange``: the exact reduction passes on the catalogue mechanisms — including the check that the
  multiplier terms are ``−λ_ν ∂f^ν/∂q^γ`` against the harness's own ``f`` (so the mechanics model's own
  constraint equations, and the mapping of sympy's ``lam_vec`` to ``λ``, are right) — and ``a``, ``Γ``, ``Q``
  equal eombench's ``lagrange`` exactly; a peer with the multipliers' sign flipped is caught.
* ``sympy_kane``: ``q̈`` of all coordinates at consistent states equals the KKT ``q̈`` of eombench's
  ``newton_euler``, and its reduced residuals vanish there.

Formation seconds measured on a 2-core machine (numeric robots, sympy 1.14, best of three): fourbar — Kane 0.10 s,
Lagrange 0.23 s; five_bar — 0.27 s, 0.41 s; delta — 1.5 s, 4.6 s; panda_fingers — Kane about 200 s, Lagrange had
not finished after 25 min (stopped).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

from eombench.benchmarks import constrained, reduction
from eombench.benchmarks.peers import get_peer
from eombench.benchmarks.peers.mechanics import KanePeer, LagrangePeer, dependent_split
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.dh import load_dh_file
from constrained_robots import dh_bar as _bar

PLANAR = ["fourbar", "slider_crank", "five_bar"]
QDD_TOLERANCE = 1e-9


# ---------------------------------------------------------------------------
# Small constrained robots beyond the catalogue: a weld and polynomial couplings
# ---------------------------------------------------------------------------




def _load(tmp_path: Path, rows: list[dict], constraints: list[dict], **top):
    data = {"name": "t", "convention": "standard", "gravity": [0, -9.81, 0], **top, "joints": rows,
            "constraints": constraints}
    path = tmp_path / "table.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return load_dh_file(path)


def welded_arms(tmp_path: Path):
    """Two planar 2R arms from (0, 0) and (1, 0) whose tips are welded at a relative angle: rows x, y, rz
    (4 coordinates, mobility 1)."""
    rows = [_bar("a1", 1), _bar("a2", 1), _bar("b1", 1, parent="base", origin={"xyz": [1, 0, 0]}), _bar("b2", 1)]
    weld = {"name": "w", "type": "weld", "body1": "a2", "point1": [0, 0, 0], "rpy1": [0, 0, "pi/2"],
            "body2": "b2", "point2": [0, 0, 0], "rpy2": [0, 0, "pi/3"]}
    robot = _load(tmp_path, rows, [weld])
    assert robot.constraints[0].rows == (0, 1, 5) and robot.mobility == 1
    return robot


def geared_chain(tmp_path: Path):
    """A planar 3R chain whose second joint follows the first by a gear (multiplier and offset) and whose third
    follows it by a polynomial with a parameter (3 coordinates, mobility 1)."""
    rows = [_bar("a", 1), _bar("b", 1), _bar("c", 1)]
    couplings = [{"name": "gear", "type": "coupling", "joint": "b", "leader": "a", "multiplier": -2,
                  "offset": "pi/6"},
                 {"name": "cam", "type": "coupling", "joint": "c", "leader": "a", "polynomial": [0, "k", "1/10"]}]
    robot = _load(tmp_path, rows, couplings, parameters={"k": 0.5})
    assert robot.mobility == 1
    return robot


# ---------------------------------------------------------------------------
# sympy_lagrange: the full (10.40), exactly
# ---------------------------------------------------------------------------


def _lagrange_agrees_exactly(robot, points_count: int = 2) -> None:
    """The peer's residuals reduce exactly (every check, the multiplier check among them) and equal eombench's
    lagrange; in float at consistent states too."""
    exact = robot.exact()
    points = reduction.exact_points(exact, points_count, seed=3)
    formed = get_peer("sympy_lagrange").form(exact)
    assert not formed.reduced and len(formed.coordinates.lam) == robot.constraint_rows
    x = reduction.reduce_formed(formed, points)
    assert x.ok, [c for c in x.checks if not c.ok]
    assert reduction.MULTIPLIER_CHECK in {c.name for c in x.checks}
    y = reduction.reduce_formed(get_method("lagrange").form(exact, "sympy"), points)
    assert y.ok, [c for c in y.checks if not c.ok]
    same = reduction.agreement(x, y, points)
    assert same["equal"], same["detail"]

    numeric = robot.numeric() if robot.is_parametric else robot
    q = np.array([s.q for s in constrained.consistent_states(numeric, 3)])
    _, checks = reduction.float_reduction(get_peer("sympy_lagrange").form(numeric), q)
    assert all(c.ok for c in checks), [c for c in checks if not c.ok]
    assert reduction.MULTIPLIER_CHECK in {c.name for c in checks}


@pytest.mark.parametrize("name", PLANAR)
def test_lagrange_peer_with_hol_coneqs_reduces_exactly_and_equals_eombenchs_lagrange(name):
    _lagrange_agrees_exactly(get_robot(name))          # parametric: the exact points vary the parameters too


def test_lagrange_peer_writes_a_weld_from_its_own_frames(tmp_path):
    _lagrange_agrees_exactly(welded_arms(tmp_path))


def test_lagrange_peer_writes_couplings_with_offsets_and_polynomials(tmp_path):
    _lagrange_agrees_exactly(geared_chain(tmp_path))


@pytest.mark.slow
def test_lagrange_peer_on_the_delta_reduces_exactly_and_equals_eombenchs_lagrange():     # ~15 s
    _lagrange_agrees_exactly(get_robot("delta"), points_count=1)


class _FlippedMultipliers(LagrangePeer):
    """sympy's multipliers read with the other sign (what a user gets reading them off ``eom``)."""

    name = "sympy_lagrange_flipped"

    def _residuals(self, robot, result):
        formed = super()._residuals(robot, result)
        flip = {lam: -lam for lam in formed.coordinates.lam}
        formed.residuals = [sp.sympify(e).xreplace(flip) for e in formed.residuals]
        return formed


def test_the_multiplier_sign_is_checked():
    robot = get_robot("fourbar").exact()
    points = reduction.exact_points(robot, 1, seed=3)
    checks = {c.name: c for c in reduction.reduce_formed(_FlippedMultipliers().form(robot), points).checks}
    assert not checks[reduction.MULTIPLIER_CHECK].ok
    assert "−∂f/∂q from the constraint" in checks[reduction.MULTIPLIER_CHECK].detail


def test_lagrange_residuals_are_in_eombenchs_symbols_with_the_multipliers():
    formed = get_peer("sympy_lagrange").form(get_robot("fourbar").numeric())
    free = {str(s) for s in set().union(*(sp.sympify(e).free_symbols for e in formed.residuals))}
    assert {"lam1", "lam2", "ddq1", "ddq3", "tau1"} <= free
    assert free <= {f"{k}{i}" for k in ("q", "dq", "ddq", "tau") for i in (1, 2, 3)} | {"lam1", "lam2"}
    assert not any(e.atoms(sp.Function) - e.atoms(sp.sin, sp.cos) for e in map(sp.sympify, formed.residuals))


# ---------------------------------------------------------------------------
# sympy_kane: the reduced equations, and q̈ at consistent states
# ---------------------------------------------------------------------------


def _kane_matches_newton_euler(robot, count: int = 5) -> None:
    numeric = robot.numeric() if robot.is_parametric else robot
    formed = get_peer("sympy_kane").form(numeric)
    p = numeric.mobility
    assert formed.reduced and len(formed.residuals) == p and formed.seconds > 0
    states = constrained.consistent_states(numeric, count)
    q, qd, tau = (np.array([getattr(s, k) for s in states]) for k in ("q", "qd", "tau"))
    qdd = formed.accelerations(q, qd, tau)
    reference = get_method("newton_euler").form(numeric, "sympy")
    expected, _, _ = constrained.method_dynamics(reference.backend.graph(reference.residuals), numeric, states)
    assert qdd.shape == expected.shape == (count, numeric.dof)
    error = np.max(np.abs(qdd - expected)) / np.max(np.abs(expected))
    assert error <= QDD_TOLERANCE, error

    # the reduced residuals themselves vanish there (dependent speeds and rates as Kane leaves them)
    x = formed.coordinates
    graph = formed.backend.graph(formed.residuals)
    values = {str(s): column for symbols, array in ((x.q, q), (x.qd, qd), (x.qdd, expected), (x.tau, tau))
              for s, column in zip(symbols, array.T)}
    E = np.array([np.broadcast_to(np.asarray(e, dtype=float), (count,)) for e in graph.evaluate(values, "float")])
    scale = np.max(np.abs(tau)) + np.max(np.abs(expected))
    assert np.max(np.abs(E)) <= 1e-9 * scale, np.max(np.abs(E))


@pytest.mark.parametrize("name", PLANAR)
def test_kane_peer_with_dependent_speeds_gives_newton_eulers_kkt_accelerations(name):
    _kane_matches_newton_euler(get_robot(name))


def test_kane_peer_on_a_weld_and_on_couplings(tmp_path):
    _kane_matches_newton_euler(welded_arms(tmp_path))
    _kane_matches_newton_euler(geared_chain(tmp_path))


def test_kane_peer_on_the_spatial_delta():                                                # ~15 s
    _kane_matches_newton_euler(get_robot("delta"))


@pytest.mark.slow
def test_kane_peer_on_the_panda_with_its_mimic_fingers():                                 # ~4 min
    _kane_matches_newton_euler(get_robot("panda_fingers"))


def test_kane_takes_the_deltas_slides_as_independent_and_orders_the_slider_cranks_pivots():
    independent, dependent, rows = dependent_split(get_robot("delta"))
    assert independent == [9, 10, 11] and sorted(dependent) == list(range(9)) and sorted(rows) == list(range(9))
    independent, dependent, rows = dependent_split(get_robot("slider_crank"))
    assert (independent, dependent, rows) == ([1], [0, 2], [1, 0])       # the y row pivots on the crank first


class _NaiveOrder(KanePeer):
    """The slider-crank's dependent speeds and rows in their natural order: sympy's LU then pivots on
    ``−(l1 sin q1 + l2 sin(q1 + q2))``, which is the y row itself and vanishes at every consistent state."""

    name = "sympy_kane_naive"

    def _setup(self, robot):
        independent, dependent, rows = super()._setup(robot)
        return independent, sorted(dependent), sorted(rows)


def test_kanes_lu_on_an_entry_that_vanishes_on_the_manifold_is_why_the_pivots_are_ordered():
    robot = get_robot("slider_crank").numeric()
    formed = _NaiveOrder().form(robot)
    states = constrained.consistent_states(robot, 3)
    q, qd, tau = (np.array([getattr(s, k) for s in states]) for k in ("q", "qd", "tau"))
    reference = get_method("newton_euler").form(robot, "sympy")
    expected, _, _ = constrained.method_dynamics(reference.backend.graph(reference.residuals), robot, states)
    assert np.max(np.abs(formed.accelerations(q, qd, tau) - expected)) / np.max(np.abs(expected)) > 1e-3


def test_an_open_tree_is_formed_as_before():
    for peer in ("sympy_kane", "sympy_lagrange"):
        formed = get_peer(peer).form(get_robot("planar_2r").numeric())
        assert not formed.reduced and formed.accelerations is None and not formed.coordinates.lam
        assert len(formed.residuals) == 2
