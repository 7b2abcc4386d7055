"""The ``sympy.physics.mechanics`` peers: what a sympy user would pick, formed from the same robot model.

``sympy_kane`` and ``sympy_lagrange`` build the robot in
``sympy.physics.mechanics`` (reference frames oriented by each joint's fixed
origin and its motion, points, rigid bodies, gravity and the joint drives as
loads) and run ``KanesMethod`` or ``LagrangesMethod`` on it, as their
documentation shows.  What they form is the mass matrix ``M`` and the forcing
``F`` of ``M u̇ = F`` (Kane: generalized speeds ``u = q̇``); they give no
Christoffel symbols.  The formation time is the time from the robot model to
``M`` and ``F``, in plain sympy (sympy's tree-walking ``diff`` and
``xreplace``, no graph tricks — that is what the peers are).

To go through the same reduction and equivalence check as the methods, the
result is written as residuals ``E = M q̈ − F`` in the symbols of
:mod:`eombench.methods.kinematics` (outside the timed part).
"""

from __future__ import annotations

import time

import sympy as sp

from eombench.methods.backends import get_backend
from eombench.methods.base import Formed
from eombench.methods.kinematics import coordinates
from eombench.robots.model import Robot

from . import Peer

PEER_BACKEND = "sympy"


class _MechanicsModel:
    """The robot as ``sympy.physics.mechanics`` objects."""

    def __init__(self, robot: Robot, tau: list):
        import sympy.physics.mechanics as me

        n = robot.dof
        self.q = list(me.dynamicsymbols(f"q1:{n + 1}")) if n else []
        self.u = list(me.dynamicsymbols(f"u1:{n + 1}")) if n else []
        self.world = me.ReferenceFrame("N")
        origin = me.Point("O")
        origin.set_vel(self.world, 0)
        frames, points = [], []
        self.bodies, self.loads = [], []
        g = sum((sp.sympify(c) * e for c, e in zip(robot.gravity, self.world)), sp.S.Zero * self.world.x)
        for i, joint in enumerate(robot.joints):
            parent = robot.parent_body(i)
            P = self.world if parent is None else frames[parent]
            P_point = origin if parent is None else points[parent]
            J = me.ReferenceFrame(f"J{i + 1}")                    # the joint frame, fixed in the parent
            J.orient_explicit(P, sp.Matrix(joint.origin_rotation))
            axis = sum((sp.sympify(c) * e for c, e in zip(joint.axis, J)), sp.S.Zero * J.x)
            offset = sum((sp.sympify(c) * e for c, e in zip(joint.origin_xyz, P)), sp.S.Zero * P.x)
            B = me.ReferenceFrame(f"B{i + 1}")
            if joint.is_revolute:
                B.orient_axis(J, axis, self.q[i])
                point = P_point.locatenew(f"P{i + 1}", offset)
                point.v2pt_theory(P_point, self.world, P)
            else:
                B.orient_explicit(J, sp.eye(3))
                point = P_point.locatenew(f"P{i + 1}", offset + self.q[i] * axis)
                point.set_vel(P, self.q[i].diff() * axis)
                point.v1pt_theory(P_point, self.world, P)
            link = robot.links[joint.child]
            com = point.locatenew(f"C{i + 1}", sum((sp.sympify(c) * e for c, e in zip(link.com, B)),
                                                   sp.S.Zero * B.x))
            com.v2pt_theory(point, self.world, B)
            inertia = me.inertia(B, link.inertia[0][0], link.inertia[1][1], link.inertia[2][2],
                                 link.inertia[0][1], link.inertia[1][2], link.inertia[0][2])
            body = me.RigidBody(f"body{i + 1}", com, B, sp.sympify(link.mass), (inertia, com))
            body.potential_energy = -sp.sympify(link.mass) * g.dot(com.pos_from(origin))
            self.bodies.append(body)
            self.loads.append((com, sp.sympify(link.mass) * g))
            if joint.is_revolute:                              # the drive and its reaction on the parent
                self.loads += [(B, tau[i] * axis), (P, -tau[i] * axis)] if parent is not None else [(B, tau[i] * axis)]
            else:                                              # the drive, and its reaction at the same place
                self.loads += [(point, tau[i] * axis)]
                if parent is not None:
                    reaction = P_point.locatenew(f"R{i + 1}", offset + self.q[i] * axis)
                    reaction.v2pt_theory(P_point, self.world, P)   # the point of the parent under the slider
                    self.loads.append((reaction, -tau[i] * axis))
            frames.append(B)
            points.append(point)


def _residuals(M, F, replace: dict, qdd: list) -> list:
    """``E = M q̈ − F`` with the mechanics symbols replaced (each subexpression once)."""
    from eombench.methods.dag import map_sympy_graph

    memo = dict(replace)
    n = M.shape[0]
    rebuilt = lambda expr: map_sympy_graph(expr, memo, lambda atom: atom, lambda e, args: e.func(*args))  # noqa: E731
    return [sum((rebuilt(M[g, a]) * qdd[a] for a in range(n)), sp.S.Zero) - rebuilt(F[g]) for g in range(n)]


class _Peer(Peer):
    backends = (PEER_BACKEND,)
    terms = "M, forcing"
    modules = ("sympy.physics.mechanics",)
    install = "sympy"

    def _peer_form(self, robot: Robot):
        backend = get_backend(PEER_BACKEND)
        x = coordinates(backend, robot.dof)
        start = time.perf_counter()
        model = _MechanicsModel(robot, x.tau)
        M, F = self._mass_matrix_and_forcing(model)
        return (backend, x, model, M, F), time.perf_counter() - start

    def _residuals(self, robot: Robot, result) -> Formed:
        backend, x, model, M, F = result
        t = sp.Symbol("t")
        replace = {}
        for i in range(robot.dof):
            replace[model.q[i]] = x.q[i]
            replace[self._speed(model, i)] = x.qd[i]
            replace[self._speed(model, i).diff(t)] = x.qdd[i]
            replace[model.q[i].diff(t)] = x.qd[i]
        E = _residuals(M, F, replace, x.qdd)
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=E,
                      intermediates={"mass_matrix": M, "forcing": F})

    def _speed(self, model, i):
        raise NotImplementedError

    def _mass_matrix_and_forcing(self, model):
        raise NotImplementedError


class KanePeer(_Peer):
    name = "sympy_kane"
    title = "sympy.physics.mechanics KanesMethod (peer; mass matrix and forcing, no Christoffel symbols)"

    def _speed(self, model, i):
        return model.u[i]

    def _mass_matrix_and_forcing(self, model):
        import sympy.physics.mechanics as me

        kd = [qi.diff() - ui for qi, ui in zip(model.q, model.u)]
        kane = me.KanesMethod(model.world, q_ind=model.q, u_ind=model.u, kd_eqs=kd)
        kane.kanes_equations(model.bodies, model.loads)
        return kane.mass_matrix, kane.forcing


class LagrangePeer(_Peer):
    name = "sympy_lagrange"
    title = "sympy.physics.mechanics LagrangesMethod (peer; mass matrix and forcing, no Christoffel symbols)"

    def _speed(self, model, i):
        return model.q[i].diff()

    def _mass_matrix_and_forcing(self, model):
        import sympy.physics.mechanics as me

        L = me.Lagrangian(model.world, *model.bodies)
        lagrange = me.LagrangesMethod(L, model.q, forcelist=[ld for ld in model.loads if not _is_gravity(ld, model)],
                                      frame=model.world)
        lagrange.form_lagranges_equations()
        return lagrange.mass_matrix, lagrange.forcing


def _is_gravity(load, model) -> bool:
    """Gravity is in the Lagrangian (potential energy); only the drives are loads."""
    return any(load[0] is body.masscenter for body in model.bodies)


PEERS = [KanePeer, LagrangePeer]
