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

Constrained robots (closed loops, coupled joints: :attr:`Robot.constraints`) are written as a
``sympy.physics.mechanics`` user writes them: the constraint equations ``f^ν(q)`` from the mechanics
model's own points and frames (:func:`constraint_equations`: ``P1.pos_from(O) − P2.pos_from(O)``
expressed in ``N`` for a loop, plus ``½ vee(Gᵀ − G)`` with ``G = W1.dcm(W2)`` of the weld frames for a
weld, ``q_j − Σ c_k q_i^k`` for a coupling; the kept rows, in the order of ``robot.constraints``), then

* ``sympy_lagrange``: ``LagrangesMethod(L, q, hol_coneqs=f, forcelist=drives, frame=N)``.  Its
  ``mass_matrix`` is ``[M | −Jᵀ]`` (``lam_coeffs = −∂ḟ/∂q̇ = −J``) and its ``forcing`` ``F``, so the
  residuals ``E = [M | −Jᵀ] [q̈; λ_s] − F = M q̈ − F − λ_s,ν ∂f^ν/∂q^γ``: eombench's ``λ_ν`` is sympy's
  ``lam_vec[ν]`` as it is (no sign change), and the result is the full (10.40) in all tree coordinates.
  (Mind that sympy's own ``eom`` attribute carries the multiplier term with the opposite sign; the peer
  uses ``mass_matrix`` and ``forcing``, as ``mass_matrix_full``/``rhs`` do.)
* ``sympy_kane``: ``KanesMethod`` with the dependent coordinates and speeds (:func:`dependent_split`:
  the pivot columns of ``J`` at the robot's assembly, QR with column pivoting, revolute coordinates
  preferred — so the delta's nine leg angles, its platform slides independent — and dependent speeds and
  rows ordered so that the LU solve inside ``KanesMethod`` pivots on entries that do not vanish at the
  assembly), ``configuration_constraints = f`` and ``velocity_constraints = ḟ`` (``f.diff(t)``, as
  sympy's docs do) in that row order, and ``kd_eqs q̇ − u``; the split is the user's modelling choice and
  is made before the timed part.  Kane's equations are then the reduced
  ones — one per degree of freedom, no multipliers: ``Aᵀ (M u̇ + …) = Aᵀ F`` with ``u_dep = A_rs u_ind``
  — and the result is a reduced :class:`Formed` (``reduced=True``): residuals ``E_r = k_d u̇ − F_r``
  (the first ``p`` rows of ``mass_matrix`` and ``forcing``) with ``u → dq``, ``u̇ → ddq`` for every
  coordinate; the dependent speeds and their rates stay in them as Kane leaves them (they are not
  eliminated: ``E_r`` holds at consistent states, ``J q̇ = 0`` and ``J q̈ + J̇ q̇ = 0``).
  :attr:`Formed.accelerations` solves Kane's whole ``mass_matrix u̇ = forcing`` (the ``p`` dynamic rows
  and the ``m`` differentiated velocity constraints) for ``q̈`` of all coordinates at given states.
"""

from __future__ import annotations

import time

import numpy as np
import sympy as sp

from eombench.methods.backends import get_backend
from eombench.methods.base import Formed
from eombench.methods.kinematics import coordinates
from eombench.robots.constraints import JointCoupling, Weld, vee_skew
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
        self.origin = origin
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
        # link k (robot.links[k], 0 = the base) -> its frame and the origin of its frame
        self.link_frames = {0: (self.world, origin)}
        for i, joint in enumerate(robot.joints):
            self.link_frames[joint.child] = (frames[i], points[i])


def constraint_equations(model: _MechanicsModel, robot: Robot) -> list:
    """The kept rows ``f^ν(q(t))`` of ``robot.constraints``, from the mechanics model's own points and
    frames (in the order of the multipliers): a loop ``P1.pos_from(O) − P2.pos_from(O)`` in ``N``; a weld
    besides ``½ vee(Gᵀ − G)``, ``G = W1.dcm(W2) = F1ᵀ F2`` of the weld frames ``W_k`` (oriented in link
    ``body_k`` by ``rotation_k``); a coupling ``q_j − Σ_k c_k q_i^k``."""
    import sympy.physics.mechanics as me

    N, O = model.world, model.origin
    rows: list = []
    for c in robot.constraints:
        if isinstance(c, JointCoupling):
            every = [model.q[c.joint] - sum((sp.sympify(ck) * model.q[c.leader] ** k
                                             for k, ck in enumerate(c.coefficients)), sp.S.Zero)]
        else:
            (F1, O1), (F2, O2) = model.link_frames[c.body1], model.link_frames[c.body2]
            P1 = O1.locatenew(f"{c.name}_P1", sum((sp.sympify(x) * e for x, e in zip(c.point1, F1)), sp.S.Zero * F1.x))
            P2 = O2.locatenew(f"{c.name}_P2", sum((sp.sympify(x) * e for x, e in zip(c.point2, F2)), sp.S.Zero * F2.x))
            every = list((P1.pos_from(O) - P2.pos_from(O)).to_matrix(N))
            if isinstance(c, Weld):
                W1, W2 = me.ReferenceFrame(f"{c.name}_W1"), me.ReferenceFrame(f"{c.name}_W2")
                W1.orient_explicit(F1, sp.Matrix(c.rotation1))
                W2.orient_explicit(F2, sp.Matrix(c.rotation2))
                every += list(vee_skew(W1.dcm(W2).tolist()))
        rows += [every[r] for r in c.rows]
    return rows


def dependent_split(robot: Robot) -> tuple[list[int], list[int], list[int]]:
    """Kane's independent and dependent coordinates, and the order of the constraint rows.

    The dependent coordinates are the pivot columns of ``J = ∂f/∂q`` at the robot's assembly (QR with
    column pivoting, :func:`eombench.benchmarks.constrained._independent_split`), taken among the revolute
    coordinates when those alone give a well-conditioned block (``σ_min > 1e-6 σ_max``), else among all.
    The preference keeps prismatic coordinates — which a loop of slides and legs touches in every leg
    (the delta's platform slides) — independent, so that ``B_dep`` splits into one block per leg and
    Kane's symbolic solve ``A_rs = −B_dep⁻¹ B_ind`` stays small (measured on the delta, sympy 1.14: the
    formation takes 2–3 s either way, but Kane's mass matrix and forcing come to 155 thousand operations
    by ``count_ops`` with the slides independent, 4.9 million with the plain pivots); on the fourbar and
    five-bar (revolute only) it is the plain choice; on the slider-crank at its dead-centre assembly (the
    revolute block is singular there) and on the panda's fingers it falls back to the plain pivots.

    Then the order: ``KanesMethod`` solves ``B_dep`` by sympy's ``LUsolve``, which pivots on the diagonal
    as given (it swaps rows only past an entry it can prove zero).  An entry that is not identically zero
    but vanishes on the constraint manifold — the slider-crank's ``−(l1 sin q1 + l2 sin(q1 + q2))``, its
    own ``y`` row — is then a pivot of 0/0 at every consistent state and Kane's equations are garbage
    there.  So the dependent speeds and the rows are ordered by Gaussian elimination with complete
    pivoting on ``J_dep`` at the assembly: each of sympy's pivots is, at the assembly, the largest entry
    left.  Returns ``(independent, dependent, rows)``: coordinate indices (independent ascending,
    dependent in pivot order) and the kept rows' indices in the order to hand them to Kane."""
    import scipy.linalg

    from eombench.benchmarks.constrained import _independent_split
    from eombench.robots.constraints import assemble, numerics

    numeric = robot.numeric() if robot.is_parametric else robot
    at = numeric.assembly if numeric.assembly is not None else assemble(numeric)
    J = numerics(numeric).J(np.asarray(at, dtype=float))
    m, n = J.shape
    revolute = [k for k, j in enumerate(numeric.joints) if j.is_revolute]
    split = None
    if len(revolute) >= m:
        pivots = scipy.linalg.qr(J[:, revolute], pivoting=True)[2]
        dependent = sorted(revolute[k] for k in pivots[:m])
        sigma = np.linalg.svd(J[:, dependent], compute_uv=False)
        if sigma[-1] > 1e-6 * max(1.0, sigma[0]):
            split = sorted(set(range(n)) - set(dependent)), dependent
    independent, dependent = split or _independent_split(J)
    rows, columns = _complete_pivoting(J[:, dependent])
    return independent, [dependent[k] for k in columns], rows


def _complete_pivoting(A: np.ndarray) -> tuple[list[int], list[int]]:
    """Row and column orders of Gaussian elimination with complete pivoting on the square ``A``."""
    A = np.array(A, dtype=float)
    m = A.shape[0]
    rows, columns = list(range(m)), list(range(m))
    for k in range(m):
        i, j = np.unravel_index(int(np.argmax(np.abs(A[k:, k:]))), (m - k, m - k))
        i, j = i + k, j + k
        A[[k, i], :] = A[[i, k], :]
        A[:, [k, j]] = A[:, [j, k]]
        rows[k], rows[i] = rows[i], rows[k]
        columns[k], columns[j] = columns[j], columns[k]
        if A[k, k] != 0:
            A[k + 1:, k:] -= np.outer(A[k + 1:, k] / A[k, k], A[k, k:])
    return rows, columns


def _residuals(M, F, replace: dict, unknowns: list, rows: int | None = None) -> list:
    """``E = M x − F`` (``x`` the unknowns: ``q̈``, and the multipliers of a constrained Lagrange) with the
    mechanics symbols replaced (each subexpression once); the first ``rows`` rows (all by default)."""
    from eombench.methods.dag import map_sympy_graph

    memo = dict(replace)
    rows = M.shape[0] if rows is None else rows
    rebuilt = lambda expr: map_sympy_graph(expr, memo, lambda atom: atom, lambda e, args: e.func(*args))  # noqa: E731
    return [sum((rebuilt(M[g, a]) * unknowns[a] for a in range(M.shape[1])), sp.S.Zero) - rebuilt(F[g])
            for g in range(rows)]


class _Peer(Peer):
    backends = (PEER_BACKEND,)
    terms = "M, forcing"
    modules = ("sympy.physics.mechanics",)
    install = "sympy"
    constrained = True

    def _peer_form(self, robot: Robot):
        backend = get_backend(PEER_BACKEND)
        x = coordinates(backend, robot.dof, robot.constraint_rows)
        setup = self._setup(robot)                 # the user's choices (not timed): Kane's dependent coordinates
        start = time.perf_counter()
        model = _MechanicsModel(robot, x.tau)
        M, F, extra = self._mass_matrix_and_forcing(model, robot, setup)
        return (backend, x, model, M, F, extra), time.perf_counter() - start

    def _replacements(self, robot: Robot, x, model) -> dict:
        t = sp.Symbol("t")
        replace = {}
        for i in range(robot.dof):
            replace[model.q[i]] = x.q[i]
            replace[self._speed(model, i)] = x.qd[i]
            replace[self._speed(model, i).diff(t)] = x.qdd[i]
            replace[model.q[i].diff(t)] = x.qd[i]
        return replace

    def _setup(self, robot: Robot):
        return None

    def _speed(self, model, i):
        raise NotImplementedError

    def _mass_matrix_and_forcing(self, model, robot: Robot, setup):
        raise NotImplementedError


class KanePeer(_Peer):
    name = "sympy_kane"
    title = "sympy.physics.mechanics KanesMethod (peer; mass matrix and forcing, no Christoffel symbols)"

    def _speed(self, model, i):
        return model.u[i]

    def _setup(self, robot: Robot):
        return dependent_split(robot) if robot.constraints else (list(range(robot.dof)), [], [])

    def _mass_matrix_and_forcing(self, model, robot: Robot, setup):
        import sympy.physics.mechanics as me

        independent, dependent, rows = setup
        kd = [qi.diff() - ui for qi, ui in zip(model.q, model.u)]
        if not robot.constraints:
            kane = me.KanesMethod(model.world, q_ind=model.q, u_ind=model.u, kd_eqs=kd)
        else:
            f = constraint_equations(model, robot)
            f = [f[r] for r in rows]                 # ordered for Kane's LU (see dependent_split)
            t = me.dynamicsymbols._t
            kane = me.KanesMethod(model.world, q_ind=[model.q[i] for i in independent],
                                  u_ind=[model.u[i] for i in independent], kd_eqs=kd,
                                  q_dependent=[model.q[i] for i in dependent], configuration_constraints=f,
                                  u_dependent=[model.u[i] for i in dependent],
                                  velocity_constraints=[fi.diff(t) for fi in f])
        kane.kanes_equations(model.bodies, model.loads)
        return kane.mass_matrix, kane.forcing, independent + dependent

    def _residuals(self, robot: Robot, result) -> Formed:
        backend, x, model, M, F, order = result
        replace = self._replacements(robot, x, model)
        if not robot.constraints:
            E = _residuals(M, F, replace, x.qdd)
            return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=E,
                          intermediates={"mass_matrix": M, "forcing": F})
        p = robot.mobility
        E = _residuals(M, F, replace, [x.qdd[i] for i in order], rows=p)
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=E, reduced=True,
                      accelerations=_kane_accelerations(M, F, replace, x, robot, order),
                      intermediates={"mass_matrix": M, "forcing": F, "speed_order": order,
                                     "independent": order[:p], "dependent": order[p:]})


def _kane_accelerations(M, F, replace: dict, x, robot: Robot, order: list):
    """``accelerations(q, q̇, τ) -> q̈`` (arrays ``(S, n)``): Kane's whole ``M u̇ = F`` (the reduced dynamic
    rows and the differentiated velocity constraints) solved at each state, compiled on first use."""
    compiled = []

    def build():
        from eombench.methods.dag import map_sympy_graph

        memo = dict(replace)
        values = {s: sp.Float(float(v)) for s, v in robot.parameters.items()}
        def rebuilt(expr):
            return map_sympy_graph(expr, memo, lambda a: a, lambda e, args: e.func(*args)).xreplace(values)

        Mx = sp.Matrix(M.shape[0], M.shape[1], [rebuilt(e) for e in M])
        Fx = sp.Matrix([rebuilt(e) for e in F])
        compiled.append(sp.lambdify([x.q, x.qd, x.tau], [Mx, Fx], "numpy", cse=True))

    def accelerations(q, qd, tau):
        if not compiled:
            build()
        q, qd, tau = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, tau))
        out = np.empty_like(q)
        for s in range(q.shape[0]):
            Ms, Fs = compiled[0](q[s], qd[s], tau[s])
            udot = np.linalg.solve(np.asarray(Ms, dtype=float), np.asarray(Fs, dtype=float).reshape(-1))
            out[s, order] = udot
        return out

    return accelerations


class LagrangePeer(_Peer):
    name = "sympy_lagrange"
    title = "sympy.physics.mechanics LagrangesMethod (peer; mass matrix and forcing, no Christoffel symbols)"

    def _speed(self, model, i):
        return model.q[i].diff()

    def _mass_matrix_and_forcing(self, model, robot: Robot, setup):
        import sympy.physics.mechanics as me

        L = me.Lagrangian(model.world, *model.bodies)
        drives = [ld for ld in model.loads if not _is_gravity(ld, model)]
        if not robot.constraints:
            lagrange = me.LagrangesMethod(L, model.q, forcelist=drives, frame=model.world)
        else:
            lagrange = me.LagrangesMethod(L, model.q, hol_coneqs=constraint_equations(model, robot),
                                          forcelist=drives, frame=model.world)
        lagrange.form_lagranges_equations()
        return lagrange.mass_matrix, lagrange.forcing, list(lagrange.lam_vec)

    def _residuals(self, robot: Robot, result) -> Formed:
        backend, x, model, M, F, lam_vec = result
        replace = self._replacements(robot, x, model)
        # column n + ν of [M | −Jᵀ] multiplies sympy's lam_vec[ν]; eombench's λ_ν takes its place as it is:
        # E = M q̈ − F − λ_ν ∂f^ν/∂q^γ
        E = _residuals(M, F, replace, list(x.qdd) + list(x.lam))
        intermediates = {"mass_matrix": M, "forcing": F}
        if lam_vec:
            intermediates["lam_vec"] = lam_vec
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=E,
                      intermediates=intermediates)


def _is_gravity(load, model) -> bool:
    """Gravity is in the Lagrangian (potential energy); only the drives are loads."""
    return any(load[0] is body.masscenter for body in model.bodies)


PEERS = [KanePeer, LagrangePeer]
