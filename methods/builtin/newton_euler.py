"""Newton–Euler, recursive: inverse dynamics by an outward and an inward pass.

The recursive form of the momentum theorem (10.1) and the angular-momentum
theorem (10.2) written body by body in body coordinates (Luh, Walker & Paul
1980; Featherstone's ``ID``).  Gravity enters as an acceleration of the base,
``v̇_0 = −g``.

Outward pass, body ``i`` with parent ``p``, ``R`` the rotation from body ``i``
to body ``p`` and ``p_i`` the origin of ``i`` in ``p``; ``z`` the joint axis:

.. math::

    \\omega_i = R^T\\omega_p + z\\,\\dot q^i, \\quad
    \\dot\\omega_i = R^T\\dot\\omega_p + (R^T\\omega_p)\\times z\\,\\dot q^i + z\\,\\ddot q^i
    \\quad\\text{(revolute)}

    \\dot v_i = R^T(\\dot v_p + \\dot\\omega_p\\times p_i + \\omega_p\\times(\\omega_p\\times p_i))
    \\;[+\\, 2\\,\\omega_i\\times z\\,\\dot q^i + z\\,\\ddot q^i \\text{ (prismatic)}]

    \\dot v_{C_i} = \\dot v_i + \\dot\\omega_i\\times c_i + \\omega_i\\times(\\omega_i\\times c_i),\\quad
    F_i = m_i\\dot v_{C_i},\\quad N_i = J_{C_i}\\dot\\omega_i + \\omega_i\\times J_{C_i}\\omega_i

Inward pass, over the children ``k`` of ``i``:

.. math::

    f_i = F_i + \\sum_k R_k f_k, \\qquad
    n_i = N_i + c_i\\times F_i + \\sum_k \\left(R_k n_k + p_k\\times R_k f_k\\right)

and the joint force of drive ``γ``: ``τ_γ = z·n_γ`` (revolute) or ``z·f_γ``
(prismatic).  Constraints (10.40): the cut's force ``F_c`` at the point ``P`` of body ``i`` and its
couple ``M_c`` are external loads of the recursion, in body axes
``f^e_i = R_iᵀ F_c`` and, about the body origin, ``n^e_i = R_iᵀ(M_c + (r_P − o_i) × F_c)``;
the inward pass carries ``f_i = F_i − f^e_i + …`` and ``n_i = N_i + c_i × F_i − n^e_i + …``,
so the joint forces come out short by the generalized reaction ``λ_ν ∂f^ν/∂q^γ``.
The equations of motion are ``τ(q, q̇, q̈) − τ = 0``; the method
gives no ``a``, ``Γ``, ``Q`` of its own: the harness reads them off as
``a = ∂τ/∂q̈``, ``Γ_αβ,γ = ½ ∂²τ_γ/∂q̇^α∂q̇^β``, ``Q = −τ(q, 0, 0)``.

Rotors and joint friction.  Joint ``γ``'s drive turns the rotor on it (armature ``I_a``, turning with
``q̇^γ`` about the axis) and overcomes the joint's friction, the pair of couples (forces) ``∓D_γ z`` across the
joint (``D_γ = f_v q̇^γ + f_c sgn q̇^γ``): the moment the joint transmits along its axis is ``z·n_γ``, and the
drive is ``τ_γ = z·n_γ + I_a q̈^γ + D_γ``.  In the ``mhg`` passes ``I_a`` is on the diagonal of its column
``M e_γ`` and ``D_γ`` in ``h``, the forces that depend on ``q̇`` (``h = C q̇ + D``).

Asked for ``M``, ``h``, ``g`` (the ``mhg`` target), the method forms them by its own recursion, as Walker and
Orin's first method does, instead of differentiating the full ``τ``: ``g = τ(q, 0, 0)`` by one pass with
gravity alone, ``h = C(q, q̇) q̇`` by one pass at ``q̈ = 0`` without gravity, and column ``α`` of ``M`` by one
pass at ``q̇ = 0``, ``q̈ = e_α``, without gravity — in which only the subtree of body ``α`` moves, so its
outward pass starts at ``α`` and its inward pass climbs from that subtree to the base.  The equations are then
``M q̈ + h + g − τ = 0``, and for a constrained robot they carry the cuts' reactions through the same inward pass.

Asked for the regressor ``Y = ∂τ/∂π`` of the bodies' standard parameters (the ``regressor`` target;
:mod:`eombench.robots.inertial`), the method forms it by its own recursion too (Atkeson, An & Hollerbach 1986): about
its origin, in its axes, body ``i``'s force and moment are linear in its ten parameters ``π_i = (m, h = m c, Ī)``,

.. math::

    f_i = m\\,\\dot v_i + \\dot\\omega_i\\times h + \\omega_i\\times(\\omega_i\\times h), \\qquad
    n_i = \\bar I\\dot\\omega_i + \\omega_i\\times\\bar I\\omega_i + h\\times\\dot v_i ,

so each of its ten columns is the spatial force ``(f, n)`` of a unit parameter at the body's motion of the outward
pass (``v̇_i`` the acceleration of its origin, gravity in it); the column climbs to the base by the inward pass,
``f ← R f``, ``n ← R n + p × f``, projected on each joint of its path: ``Y_γ,(i,k) = z·n`` (revolute) or ``z·f``
(prismatic) for ``γ`` on the path of ``i``, zero elsewhere.  No derivative is taken.  The equations are then
``Y π − τ = 0`` with ``π`` of the bodies' ``m``, ``c``, ``J_C``, and the cuts' reactions through the inward pass.

References
----------
J. Y. S. Luh, M. W. Walker, R. P. C. Paul, "On-line computational scheme for
mechanical manipulators", J. Dyn. Sys. Meas. Control 102 (1980) 69–76.
M. W. Walker, D. E. Orin, "Efficient dynamic computer simulation of robotic
mechanisms", J. Dyn. Sys. Meas. Control 104 (1982) 205–211, method 1.
C. G. Atkeson, C. H. An, J. M. Hollerbach, "Estimation of inertial parameters of manipulator loads and links",
Int. J. Robotics Research 5(3) (1986) 101–119.
R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer 2008, §5.3.
"""

from __future__ import annotations

from eombench.methods.algebra import Backend, Vec, mat, vec
from eombench.methods.base import MHG, FormationMethod, Formed, Intermediates, Regressor
from eombench.methods.kinematics import (
    BodyFrame,
    coordinates,
    cut_reactions,
    forward_kinematics,
    gravity,
    joint_friction,
    rotor_inertias,
)
from eombench.methods.sparse import Placement, Sparse, body_centre
from eombench.methods.steps import (
    Quantity,
    Step,
    constrained,
    describe_cuts,
    joint_dynamics_intermediates,
    joint_dynamics_step,
    multiplier_part,
    per_body,
    per_coordinate,
    unique,
    vector,
)
from eombench.robots.inertial import (
    PARAMETERS,
    TENSOR_ENTRIES,
    joint_blocks,
    joint_column,
    parameter_bodies,
    standard_parameters,
)
from eombench.robots.model import Robot


def outward(s: Sparse, placements: list[Placement], centres: list[tuple], qd: list, qdd: list,
            base_acceleration: tuple) -> tuple[list, ...]:
    """The outward pass: ``ω_i``, ``ω̇_i``, ``v̇_i`` (body axes), then ``F_i = m_i v̇_Ci`` and
    ``N_i = J_Ci ω̇_i + ω_i × J_Ci ω_i`` — in :mod:`~eombench.methods.sparse` arithmetic, the hot path of the
    inverse dynamics (structural zeros ``None``; ``centres``: each body's ``m``, ``c``, ``J_C``)."""
    omega, omega_dot, v_dot, force, moment = [], [], [], [], []
    plus, cross, scale, down, apply = s.plus, s.cross, s.scale, s.apply_T, s.apply
    for j in placements:
        i, R, p, z = j.index, j.R, j.p, j.z
        w_p, wd_p, vd_p = (s.zero_vec, s.zero_vec, base_acceleration) if j.parent is None else \
            (omega[j.parent], omega_dot[j.parent], v_dot[j.parent])
        w_in = down(R, w_p)                                  # parent's ω in body axes, Rᵀ ω_p
        vd = down(R, plus(vd_p, cross(wd_p, p), cross(w_p, cross(w_p, p))))
        if j.revolute:
            w = plus(w_in, scale(z, qd[i]))
            wd = plus(down(R, wd_p), scale(cross(w_in, z), qd[i]), scale(z, qdd[i]))
        else:
            w = w_in
            wd = down(R, wd_p)
            vd = plus(vd, scale(cross(w, z), 2 * qd[i]), scale(z, qdd[i]))
        m, c, J = centres[i]
        vd_c = plus(vd, cross(wd, c), cross(w, cross(w, c)))   # acceleration of C_i
        omega.append(w)
        omega_dot.append(wd)
        v_dot.append(vd)
        force.append(scale(vd_c, m))                         # F_i = m_i v̇_Ci
        moment.append(plus(apply(J, wd), cross(w, apply(J, w))))   # N_i
    return omega, omega_dot, v_dot, force, moment


# -- the passes of M, h, g: the same recursion with the quantities that vanish left out (None) ---------------------

def _plus(*vs: Vec | None) -> Vec | None:
    total = None
    for v in vs:
        if v is not None:
            total = v if total is None else total + v
    return total


def _cross(u: Vec | None, v: Vec | None) -> Vec | None:
    return None if u is None or v is None else u.cross(v)


def _down(b: BodyFrame, v: Vec | None) -> Vec | None:
    """A parent's vector in body ``i``'s axes, ``Rᵀ v``."""
    return None if v is None else b.R_local.T @ v


def gravity_pass(bodies: list[BodyFrame], base_acceleration: Vec) -> tuple[list, list]:
    """``q̇ = q̈ = 0``, gravity alone: ``ω_i = ω̇_i = 0``, ``v̇_i = Rᵀ v̇_p`` (``v̇_0 = −g``), ``F_i = m_i v̇_i``,
    and about the body origin ``n_i = c_i × F_i``."""
    f, n, v_dot = [], [], []
    for b in bodies:
        vd = b.R_local.T @ (base_acceleration if b.parent is None else v_dot[b.parent])
        v_dot.append(vd)
        f.append(vd * b.mass)
        n.append(b.com_local.cross(f[-1]))
    return f, n


def velocity_pass(bodies: list[BodyFrame], qd: list) -> tuple[list, list]:
    """``q̈ = 0`` without gravity: the forces of the velocities alone, whose drives are ``h = C(q, q̇) q̇``."""
    omega, omega_dot, v_dot, f, n = [], [], [], [], []
    for b in bodies:
        i, p, z = b.index, b.p_local, b.axis_local
        w_p, wd_p, vd_p = (None, None, None) if b.parent is None else \
            (omega[b.parent], omega_dot[b.parent], v_dot[b.parent])
        w_in = _down(b, w_p)
        vd = _down(b, _plus(vd_p, _cross(wd_p, p), _cross(w_p, _cross(w_p, p))))
        if b.revolute:
            w = _plus(w_in, z * qd[i])
            wd = _plus(_down(b, wd_p), None if w_in is None else w_in.cross(z) * qd[i])
        else:
            w, wd = w_in, _down(b, wd_p)
            vd = _plus(vd, None if w is None else w.cross(z) * (2 * qd[i]))
        c = b.com_local
        vd_c = _plus(vd, _cross(wd, c), _cross(w, _cross(w, c)))
        omega.append(w)
        omega_dot.append(wd)
        v_dot.append(vd)
        J = b.inertia_local
        force = None if vd_c is None else vd_c * b.mass
        f.append(force)
        n.append(_plus(None if wd is None else J @ wd, _cross(w, None if w is None else J @ w),
                       _cross(b.com_local, force)))
    return f, n


def acceleration_pass(bodies: list[BodyFrame], robot: Robot, alpha: int, one) -> tuple[list, list]:
    """``q̇ = 0``, ``q̈ = e_α``, without gravity: only the subtree of body ``α`` moves, ``ω̇_i = Rᵀ ω̇_p (+ z)``,
    ``v̇_i = Rᵀ (v̇_p + ω̇_p × p_i) (+ z)``, ``F_i = m_i (v̇_i + ω̇_i × c_i)``, ``n_i = J_Ci ω̇_i + c_i × F_i``; the
    drives are column ``α`` of ``M``."""
    omega_dot, v_dot, f, n = [None] * len(bodies), [None] * len(bodies), [None] * len(bodies), [None] * len(bodies)
    for b in bodies:
        i = b.index
        if alpha not in robot.ancestors(i):
            continue
        p, z = b.p_local, b.axis_local
        wd_p, vd_p = (None, None) if i == alpha else (omega_dot[b.parent], v_dot[b.parent])
        wd = _down(b, wd_p)
        vd = _down(b, _plus(vd_p, _cross(wd_p, p)))
        if i == alpha:
            if b.revolute:
                wd = z * one
            else:
                vd = z * one
        omega_dot[i], v_dot[i] = wd, vd
        force = _plus(vd, _cross(wd, b.com_local))
        f[i] = None if force is None else force * b.mass
        n[i] = _plus(None if wd is None else b.inertia_local @ wd, _cross(b.com_local, f[i]))
    return f, n


def inward(bodies: list[BodyFrame], f: list, n: list) -> None:
    """The inward pass in place: ``f_p = F_p + Σ_k R_k f_k``, ``n_p = n_p + Σ_k (R_k n_k + p_k × R_k f_k)``
    (``None``: a body that carries nothing)."""
    for b in reversed(bodies):
        if b.parent is None or (f[b.index] is None and n[b.index] is None):
            continue
        f_in_parent = None if f[b.index] is None else b.R_local @ f[b.index]
        moment = _plus(_down_to_parent(b, n[b.index]), _cross(b.p_local, f_in_parent))
        if f[b.parent] is None and n[b.parent] is None:
            f[b.parent], n[b.parent] = f_in_parent, moment
        elif f_in_parent is not None and n[b.index] is not None and f[b.parent] is not None \
                and n[b.parent] is not None:
            f[b.parent] = f[b.parent] + f_in_parent
            n[b.parent] = n[b.parent] + b.R_local @ n[b.index] + b.p_local.cross(f_in_parent)
        else:
            f[b.parent], n[b.parent] = _plus(f[b.parent], f_in_parent), _plus(n[b.parent], moment)


def _down_to_parent(b: BodyFrame, v: Vec | None) -> Vec | None:
    """Body ``i``'s vector in its parent's axes, ``R v``."""
    return None if v is None else b.R_local @ v


def parameter_columns(backend: Backend, w: Vec, wd: Vec, vd: Vec) -> list[tuple[Vec | None, Vec | None]]:
    """The ten columns ``(f, n)`` of a body's force and moment about its origin, linear in ``π = (m, h, Ī)``
    (:data:`~eombench.robots.inertial.PARAMETERS`' order) at the motion ``ω``, ``ω̇``, ``v̇`` (its axes): ``m``:
    ``(v̇, 0)``; ``h_k``: ``(ω̇ × e_k + ω × (ω × e_k), e_k × v̇)``; ``Ī_rc``: ``(0, E ω̇ + ω × E ω)`` with ``E`` the
    symmetric unit tensor of the entry ``(r, c)``; ``None`` where a part is zero."""
    columns: list[tuple[Vec | None, Vec | None]] = [(vd, None)]
    for k in range(3):
        e = vec(backend, tuple(int(j == k) for j in range(3)))
        columns.append((wd.cross(e) + w.cross(w.cross(e)), e.cross(vd)))
    for r, c in TENSOR_ENTRIES:
        E = mat(backend, tuple(tuple(int((i, j) in ((r, c), (c, r))) for j in range(3)) for i in range(3)))
        columns.append((None, E @ wd + w.cross(E @ w)))
    return columns


def climbed(bodies: list[BodyFrame], i: int, f: Vec | None, n: Vec | None) -> dict[int, Vec]:
    """The drives of a spatial force ``(f, n)`` on body ``i`` (its axes, about its origin) carried to the base:
    ``z·n`` or ``z·f`` of every joint ``γ`` on the path of ``i``, the force moved to each parent on the way
    (``f ← R f``, ``n ← R n + p × f``); ``None`` where nothing is carried."""
    out = {}
    b: BodyFrame | None = bodies[i]
    while b is not None:
        carried = n if b.revolute else f
        out[b.index] = None if carried is None else b.axis_local.dot(carried)
        if b.parent is None:
            break
        f_parent = _down_to_parent(b, f)
        n = _plus(_down_to_parent(b, n), _cross(b.p_local, f_parent))
        f, b = f_parent, bodies[b.parent]
    return out


def drives(bodies: list[BodyFrame], f: list, n: list, zero) -> list:
    """``τ_γ = z·n_γ`` (revolute) or ``z·f_γ`` (prismatic); zero where nothing is carried."""
    out = []
    for b in bodies:
        carried = n[b.index] if b.revolute else f[b.index]
        out.append(zero if carried is None else b.axis_local.dot(carried))
    return out


class Method(FormationMethod):
    name = "newton_euler"
    title = "Newton–Euler, recursive (outward kinematics, inward forces)"
    equations = ("10.1", "10.2", "10.9", "10.40")
    own_routes = ("mhg", "regressor")
    handout_order = 4

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        x = coordinates(backend, robot.dof, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        s = Sparse(backend)
        placements = [Placement.of(s, b) for b in bodies]
        centres = [body_centre(s, b) for b in bodies]

        # Outward pass: ω_i, ω̇_i, v̇_i, v̇_Ci, then F_i and N_i; gravity as v̇_0 = −g.
        omega, omega_dot, v_dot, force, moment = outward(s, placements, centres, x.qd, x.qdd,
                                                         s.neg(s.vec(gravity(robot, backend))))

        # Inward pass: joint force f_i and moment n_i, then τ_γ.
        f = list(force)
        n = [s.plus(moment[i], s.cross(centres[i][1], force[i])) for i in range(robot.dof)]
        external = self._external_loads(robot, backend, bodies, x, [None] * robot.dof, [None] * robot.dof)
        for i, f_e, n_e in external:                       # (10.40) the cuts' loads, taken off
            f[i], n[i] = s.minus(f[i], s.vec(f_e)), s.minus(n[i], s.vec(n_e))
        for j in reversed(placements):
            if j.parent is not None:
                f_in_parent = s.apply(j.R, f[j.index])
                f[j.parent] = s.plus(f[j.parent], f_in_parent)
                n[j.parent] = s.plus(n[j.parent], s.apply(j.R, n[j.index]), s.cross(j.p, f_in_parent))
        tau = [s.out(s.dot(j.z, n[j.index] if j.revolute else f[j.index])) for j in placements]
        # the drive also turns the joint's rotor and overcomes its friction: τ_γ = z·n_γ + I_a q̈^γ + D_γ
        rotors, friction = rotor_inertias(robot, backend), joint_friction(robot, backend, x.qd)
        for gamma, inertia in rotors.items():
            tau[gamma] = tau[gamma] + inertia * x.qdd[gamma]
        for gamma, drag in friction.items():
            tau[gamma] = tau[gamma] + drag

        def written_out() -> dict:                         # for the teaching pages, when they read them
            return {**{name: [s.out_vec(v) for v in vs] for name, vs in (
                        ("omega(i)", omega), ("omega_dot(i)", omega_dot), ("v_dot(i)", v_dot), ("F(i)", force),
                        ("N(i)", moment), ("f(i)", f), ("n(i)", n))},
                    "tau": tau, **joint_dynamics_intermediates(rotors, friction),
                    **({"external (i, f_e, n_e)": external} if external else {})}

        return Formed(
            method=self.name, robot=robot, backend=backend, coordinates=x,
            residuals=[tau[g] - x.tau[g] for g in range(robot.dof)], intermediates=Intermediates(written_out),
        )

    def _form_for(self, robot: Robot, backend: Backend, target: str) -> Formed | None:
        """``M``, ``h``, ``g`` (``mhg``) or the regressor ``Y`` (``regressor``) by the recursion itself (the module
        docstring): no derivative."""
        if target == "regressor":
            return self._regressor(robot, backend)
        nq = robot.dof
        x = coordinates(backend, nq, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        f, n = gravity_pass(bodies, -gravity(robot, backend))                    # g = τ(q, 0, 0)
        inward(bodies, f, n)
        g = drives(bodies, f, n, backend.zero)
        f, n = velocity_pass(bodies, x.qd)                                       # h = C(q, q̇) q̇
        inward(bodies, f, n)
        h = drives(bodies, f, n, backend.zero)
        columns = []
        one = backend.constant(1)
        for alpha in range(nq):                                                  # M e_α
            f, n = acceleration_pass(bodies, robot, alpha, one)
            inward(bodies, f, n)
            columns.append(drives(bodies, f, n, backend.zero))
        M = [[columns[alpha][gamma] for alpha in range(nq)] for gamma in range(nq)]
        # the joints' rotors on the diagonal of M, their friction in h = C q̇ + D
        rotors, friction = rotor_inertias(robot, backend), joint_friction(robot, backend, x.qd)
        for gamma, inertia in rotors.items():
            M[gamma][gamma] = M[gamma][gamma] + inertia
        for gamma, drag in friction.items():
            h[gamma] = h[gamma] + drag
        # (10.40) the cuts' reactions through the same inward pass; without cuts (10.9) of M, h, g alone is the
        # harness's to write (mhg_residuals)
        residuals, external = None, []
        if robot.constraints:
            f, n = [None] * nq, [None] * nq
            external = self._external_loads(robot, backend, bodies, x, f, n)
            inward(bodies, f, n)
            reaction = drives(bodies, f, n, backend.zero)
            residuals = [sum((M[gamma][alpha] * x.qdd[alpha] for alpha in range(nq)), h[gamma] + g[gamma])
                         + reaction[gamma] - x.tau[gamma] for gamma in range(nq)]
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
                      mhg=MHG(M, h, g), intermediates={"M columns (α)": columns, "h": h, "g": g,
                                                       **joint_dynamics_intermediates(rotors, friction),
                                                       **({"external (i, f_e, n_e)": external} if external else {})})

    def _regressor(self, robot: Robot, backend: Backend) -> Formed:
        """``Y`` column by column: each body's ten columns at its motion of the outward pass, climbed to the base;
        then each joint's own (armature, viscous, dry friction: ``q̈^γ``, ``q̇^γ``, ``sgn q̇^γ`` on row ``γ``, the
        terms ``I_a q̈^γ + D_γ`` of its drive ``τ_γ`` with their parameter taken out)."""
        nq = robot.dof
        x = coordinates(backend, nq, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        s = Sparse(backend)
        placements = [Placement.of(s, b) for b in bodies]
        motion = outward(s, placements, [body_centre(s, b) for b in bodies], x.qd, x.qdd,
                         s.neg(s.vec(gravity(robot, backend))))
        omega, omega_dot, v_dot = ([s.out_vec(v) for v in vs] for vs in motion[:3])
        carriers = parameter_bodies(robot)
        Y = [[backend.zero] * (len(PARAMETERS) * len(carriers)) for _ in range(nq)]
        parameters = []
        for block, i in enumerate(carriers):
            b = bodies[i]
            parameters += standard_parameters(b.mass, tuple(b.com_local), b.inertia_local.rows)   # π_i of m, c, J_C
            for k, (f, n) in enumerate(parameter_columns(backend, omega[i], omega_dot[i], v_dot[i])):
                for gamma, drive in climbed(bodies, i, f, n).items():
                    if drive is not None:
                        Y[gamma][len(PARAMETERS) * block + k] = drive
        for joint in joint_blocks(robot):
            k = joint.index
            for name in joint.fields:
                own = joint_column(name, x.qd[k], x.qdd[k], backend.sign)
                for gamma in range(nq):
                    Y[gamma].append(own if gamma == k else backend.zero)
                parameters.append(backend.constant(getattr(robot.joints[k], name)))
        f, n = [None] * nq, [None] * nq                          # (10.40) the cuts' reactions, as in the mhg route
        external = self._external_loads(robot, backend, bodies, x, f, n)
        inward(bodies, f, n)
        reaction = drives(bodies, f, n, backend.zero)
        residuals = [sum((Y[gamma][j] * parameters[j] for j in range(len(parameters))
                          if not backend.is_zero(Y[gamma][j])), reaction[gamma]) - x.tau[gamma] for gamma in range(nq)]
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
                      regressor=Regressor(Y), intermediates={"omega(i)": omega, "omega_dot(i)": omega_dot,
                                                             "v_dot(i)": v_dot, "Y": Y,
                                                             **({"external (i, f_e, n_e)": external} if external
                                                                else {})})

    @staticmethod
    def _external_loads(robot: Robot, backend: Backend, bodies: list[BodyFrame], x, f: list, n: list) -> list:
        """(10.40) the cuts' reactions as external loads, in body axes about the body origin, taken off ``f``, ``n``
        in place (a ``None`` entry: a body that carries nothing else); the loads ``(i, f_e, n_e)``."""
        external = []
        for cut in cut_reactions(robot, backend, bodies, x.q, x.lam):
            b = bodies[cut.body]
            f_e = b.R.T @ cut.force
            n_e = b.R.T @ (cut.moment + (cut.point - b.position).cross(cut.force))
            f[cut.body] = -f_e if f[cut.body] is None else f[cut.body] - f_e
            n[cut.body] = -n_e if n[cut.body] is None else n[cut.body] - n_e
            external.append((cut.body, f_e, n_e))
        return external

    def steps(self, formed: Formed) -> list[Step]:
        """The outward recursion (ω_i, ω̇_i, v̇_i), the bodies' F_i and N_i, the inward recursion (f_i, n_i) and
        the drives τ_γ; for a cut chain, the cut's reaction as an external load (10.40)."""
        it, x = formed.intermediates, formed.coordinates
        steps = [
            Step("Outward recursion: angular velocities and accelerations", "(10.2)",
                 "ω_i = Rᵀ ω_p + z q̇^i, ω̇_i = Rᵀ ω̇_p + (Rᵀ ω_p) × z q̇^i + z q̈^i, in the axes of body i.",
                 per_body(it["omega(i)"], "ω_{}", r"\vec\omega_{{{}}}")
                 + per_body(it["omega_dot(i)"], "ω̇_{}", r"\dot{{\vec\omega}}_{{{}}}")),
            Step("Outward recursion: linear accelerations", "(10.1)",
                 "v̇_i = Rᵀ( v̇_p + ω̇_p × p_i + ω_p × (ω_p × p_i) ), with gravity as the base acceleration v̇_0 = −g.",
                 per_body(it["v_dot(i)"], "v̇_{}", r"\dot{{\vec v}}_{{{}}}")),
            Step("Forces and moments on the bodies", "(10.1), (10.2)",
                 "F_i = m_i v̇_Ci and N_i = J_Ci ω̇_i + ω_i × J_Ci ω_i.",
                 per_body(it["F(i)"], "F_{}", r"\vec F_{{{}}}") + per_body(it["N(i)"], "N_{}", r"\vec N_{{{}}}")),
            Step("Inward recursion: joint forces and moments", "(10.1), (10.2)",
                 "f_i = F_i + Σ_k R_k f_k and n_i = N_i + c_i × F_i + Σ_k ( R_k n_k + p_k × R_k f_k ).",
                 per_body(it["f(i)"], "f_{}", r"\vec f_{{{}}}") + per_body(it["n(i)"], "n_{}", r"\vec n_{{{}}}")),
            Step("Joint drives", "(10.9)", "τ_γ = z·n_γ (revolute) or z·f_γ (prismatic): the inverse dynamics.",
                 per_coordinate(it["tau"], "τ_{}", r"\tau_{{{}}}")),
        ]
        drives = steps[4]
        steps[4:4] = joint_dynamics_step(formed, "The drive of joint γ also turns its rotor (armature I_a) and "
                                         "overcomes its friction, couples ∓D_γ z across the joint (D_γ = f_v q̇^γ + "
                                         "f_c sgn q̇^γ): τ_γ = z·n_γ + I_a q̈^γ + D_γ.", "(10.9), (10.10)")
        if not constrained(formed):
            return steps
        steps[3].text = ("f_i = F_i − f_e(i) + Σ_k R_k f_k and n_i = N_i + c_i × F_i − n_e(i) + Σ_k ( R_k n_k + "
                         "p_k × R_k f_k ), the external loads of the cut on the bodies it acts on (zero elsewhere).")
        steps[3].equations += ", (10.40)"
        drives.equations = "(10.9), (10.40)"
        drives.text = ("τ_γ = z·n_γ (revolute) or z·f_γ (prismatic): the inverse dynamics of the tree under the "
                       "cut's load, τ_γ(q, q̇, q̈, λ) = Σ a q̈ + ΣΣ Γ q̇ q̇ − Q_γ − λ_ν ∂f^ν/∂q^γ.")
        quantities, used = [], set()
        for i, f_e, n_e in it.get("external (i, f_e, n_e)", []):
            tag = unique(f"{i + 1}", used)
            quantities += [Quantity(f"f_e({tag})", rf"\vec f_{{e({tag})}}", vector(f_e)),
                           Quantity(f"n_e({tag})", rf"\vec n_{{e({tag})}}", vector(n_e))]
        quantities += [Quantity(f"τ^c_{g + 1}", rf"\tau^{{c}}_{{{g + 1}}}", multiplier_part(v, x.lam))
                       for g, v in enumerate(it["tau"])]
        steps.insert(3, Step(
            "The cut's reaction as an external load", "(10.40)",
            f"Where {describe_cuts(formed.robot)}, the cut's force F_c at P (the multipliers λ_ν, world axes; the "
            "opposite force on the other body) and couple M_c load the tree from outside: in the axes of body i and "
            "about its origin o_i, f_e(i) = R_iᵀ F_c and n_e(i) = R_iᵀ ( M_c + (r_P − o_i) × F_c ). The inward "
            "recursion subtracts them, f_i = F_i − f_e(i) + …, n_i = N_i + c_i × F_i − n_e(i) + …, so each joint "
            "force comes out short by the cut's generalized reaction: the multipliers' part of τ_γ is "
            "τ^c_γ = −λ_ν ∂f^ν/∂q^γ.", quantities))
        return steps
