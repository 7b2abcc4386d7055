"""The other route for the free joint: a joint kind of its own, measured against the six joints eombench uses.

eombench writes the free joint as six one-coordinate joints with five massless links between them
(:mod:`eombench.robots.floating`), so that every method forms (10.9) for a floating base with no line of its
own.  The issue that brought floating bases asked for the other route to be measured too: the free joint as
one joint of six coordinates in the recursion.  :func:`joint_kind_tau` is that route, for the recursive
inverse dynamics (Newton–Euler, where the two routes differ; a non-recursive method's trunk terms are the
same vectors ``e_α`` either way, and the massless links enter them multiplied by exact zeros):

* the trunk's pose is formed at once, ``R = Rz(ψ) Ry(θ) Rx(φ)``, ``p = (x, y, z)``;
* its angular velocity in body axes is ``ω = S(q) (ψ̇, θ̇, φ̇)`` with the columns of the body-axes Euler-rate
  map ``s_ψ = (−sθ, cθ sφ, cθ cφ)``, ``s_θ = (0, cφ, −sφ)``, ``s_φ = (1, 0, 0)``, and
  ``ω̇ = S q̈ + Ṡ q̇`` from their time derivatives;
* the origin's acceleration in body axes is ``Rᵀ (p̈ − g)``;
* after the inward pass, the free joint's forces are ``R f`` (the three slides) and ``Sᵀ n`` (the angles).

The tests check that this route gives the same τ as ``newton_euler`` at random states (so the measured
operation counts are of the same function).  ``python tests/test_free_joint_route.py [ROBOT]`` prints the
operation counts of τ after CSE of both routes on each backend (``solo12`` by default); the closing note of
issue 23 quotes them.
"""

from __future__ import annotations

import sys

import casadi
import numpy as np
import pytest

from eombench.benchmarks.harness.compare import relative_difference
from eombench.benchmarks.harness.states import random_states
from eombench.methods.algebra import Mat, Vec
from eombench.methods.backends import get_backend
from eombench.methods.kinematics import coordinates, forward_kinematics, gravity
from eombench.methods.registry import get_method
from eombench.robots.catalogue import get_robot
from eombench.robots.floating import rotation_zyx
from eombench.robots.model import FREE_JOINT_PARTS

FREE = len(FREE_JOINT_PARTS)
TRUNK = FREE - 1                                   # the body (coordinate index) the free joint moves


def joint_kind_tau(robot, backend):
    """τ of a floating robot by the recursion with the free joint as one joint of six coordinates, formed in
    the backend's formation context (sympy's: no distribution of numbers over sums), as the methods are."""
    b = get_backend(backend)
    with b.formation_context():
        return (b, *_joint_kind_tau(robot, b))


def _joint_kind_tau(robot, b):
    x = coordinates(b, robot.dof)
    bodies = forward_kinematics(robot, b, x.q)      # used for the bodies below the trunk only
    zero = Vec((b.zero,) * 3)
    q, qd, qdd = x.q, x.qd, x.qdd
    (cp, sp), (cr, sr) = [(b.cos(q[k]), b.sin(q[k])) for k in (4, 5)]
    R = Mat(rotation_zyx(q[3], q[4], q[5], b.cos, b.sin))
    S = [Vec((-sp, cp * sr, cp * cr)), Vec((b.zero, cr, -sr)), Vec((b.constant(1), b.zero, b.zero))]
    S_dot = [Vec((-cp * qd[4], -sp * sr * qd[4] + cp * cr * qd[5], -sp * cr * qd[4] - cp * sr * qd[5])),
             Vec((b.zero, -sr * qd[5], -cr * qd[5])), zero]
    rates, accelerations = qd[3:6], qdd[3:6]
    w0 = S[0] * rates[0] + S[1] * rates[1] + S[2] * rates[2]
    wd0 = (S[0] * accelerations[0] + S[1] * accelerations[1] + S[2] * accelerations[2]
           + S_dot[0] * rates[0] + S_dot[1] * rates[1])
    vd0 = R.T @ (Vec(qdd[0:3]) - gravity(robot, b))

    omega, omega_dot, v_dot, force, moment = {}, {}, {}, {}, {}
    for i in range(TRUNK, robot.dof):
        body = bodies[i]
        if i == TRUNK:
            w, wd, vd = w0, wd0, vd0
        else:
            Rl, p, z = body.R_local, body.p_local, body.axis_local
            w_p, wd_p, vd_p = omega[body.parent], omega_dot[body.parent], v_dot[body.parent]
            w_in = Rl.T @ w_p
            vd = Rl.T @ (vd_p + wd_p.cross(p) + w_p.cross(w_p.cross(p)))
            if body.revolute:
                w = w_in + z * qd[i]
                wd = Rl.T @ wd_p + w_in.cross(z) * qd[i] + z * qdd[i]
            else:
                w, wd = w_in, Rl.T @ wd_p
                vd = vd + w.cross(z) * (2 * qd[i]) + z * qdd[i]
        c, J, m = body.com_local, body.inertia_local, body.mass
        omega[i], omega_dot[i], v_dot[i] = w, wd, vd
        force[i] = (vd + wd.cross(c) + w.cross(w.cross(c))) * m
        moment[i] = J @ wd + w.cross(J @ w) + c.cross(force[i])
    f, n = dict(force), dict(moment)
    for i in reversed(range(TRUNK + 1, robot.dof)):
        body = bodies[i]
        f_in_parent = body.R_local @ f[i]
        f[body.parent] = f[body.parent] + f_in_parent
        n[body.parent] = n[body.parent] + body.R_local @ n[i] + body.p_local.cross(f_in_parent)
    tau = list(R @ f[TRUNK]) + [s.dot(n[TRUNK]) for s in S]
    tau += [bodies[i].axis_local.dot(n[i] if bodies[i].revolute else f[i]) for i in range(TRUNK + 1, robot.dof)]
    return x, tau


def _values(x, exprs, states):
    """``exprs`` at ``states`` through a casadi Function (both routes formed on casadi)."""
    f = casadi.Function("tau", [casadi.vertcat(*x.q), casadi.vertcat(*x.qd), casadi.vertcat(*x.qdd)],
                        [casadi.vertcat(*exprs)])
    return [np.asarray(f(q, qd, qdd)).ravel() for q, qd, qdd in states]


@pytest.mark.parametrize("spec", ["solo12", "chain:4:2+floating", "iris", "space_manipulator"])
def test_the_free_joint_as_one_joint_gives_newton_eulers_tau(spec):
    robot = get_robot(spec).numeric()
    states = random_states(robot, 5, seed=3)
    _, x, tau = joint_kind_tau(robot, "casadi")
    ne = get_method("newton_euler").form(robot, "casadi")
    ours, theirs = _values(x, tau, states), _values(ne.coordinates, ne.intermediates["tau"], states)
    for a, c in zip(ours, theirs):
        assert relative_difference(a, c) <= 1e-12


def test_the_route_is_not_blind_to_the_rates_map():
    """A wrong column of S (the roll axis taken for the pitch axis) must show in τ."""
    robot = get_robot("chain:3:1+floating").numeric()
    _, x, tau = joint_kind_tau(robot, "casadi")
    ne = get_method("newton_euler").form(robot, "casadi")
    states = random_states(robot, 3, seed=4)
    swapped = [casadi.substitute(e, x.qd[4], x.qd[5]) for e in tau]
    theirs = _values(ne.coordinates, ne.intermediates["tau"], states)
    assert max(relative_difference(a, c) for a, c in zip(_values(x, swapped, states), theirs)) > 1e-6


def main(spec: str = "solo12") -> None:
    robot = get_robot(spec).numeric()
    print(f"operations of τ after CSE on {spec} ({robot.dof} coordinates): six one-coordinate joints "
          "(newton_euler) and the free joint as one joint of six coordinates")
    print(f"{'backend':<10} {'six joints':>11} {'one joint':>10} {'difference':>11}")
    for backend in ("casadi", "symengine", "sympy"):
        formed = get_method("newton_euler").form(robot, backend)
        six = formed.backend.count_ops(formed.intermediates["tau"])[1]
        b, _, tau = joint_kind_tau(robot, backend)
        one = b.count_ops(tau)[1]
        print(f"{backend:<10} {six:>11,} {one:>10,} {one - six:>+11,} ({(one - six) / six:+.1%})")


if __name__ == "__main__":
    main(*sys.argv[1:2])
