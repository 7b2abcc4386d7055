"""Kane's dynamical equations: partial velocities, generalized active and inertia forces.

Kane's method (Kane & Levinson 1985; for robot arms, Kane & Levinson 1983)
chooses generalized speeds, here ``u_r = q̇^r``, forms the angular velocity
``ω_i`` of every body and the velocity ``v_Ci`` of its centre of mass, and
reads off their coefficients of ``u_r``: the *partial angular velocities* and
*partial velocities*

.. math::

    \\vec\\omega_i = \\sum_r \\vec\\omega^{\\,i}_r u_r, \\qquad
    \\vec v_{C_i} = \\sum_r \\vec v^{\\,C_i}_r u_r, \\qquad
    \\vec\\omega^{\\,i}_r = \\frac{\\partial\\vec\\omega_i}{\\partial u_r}
        = \\vec\\Omega_{r(i)}, \\quad
    \\vec v^{\\,C_i}_r = \\frac{\\partial\\vec v_{C_i}}{\\partial u_r} = \\vec T_{r(i)} .

The velocities are formed outward, body ``i`` from its parent ``p``, in the
body's own axes (the measure numbers in unit vectors fixed in the body, as Kane
and Levinson write them for a robot arm); ``R`` turns body ``i``'s axes into
its parent's, ``p_i`` is the origin ``O_i`` of body ``i`` in its parent, ``z``
the joint axis and ``c_i`` the centre of mass in body axes:

.. math::

    \\vec\\omega_i = R^T\\vec\\omega_p + \\vec z\\,u_i \\;\\text{(revolute)}, \\qquad
    \\vec v_{O_i} = R^T(\\vec v_{O_p} + \\vec\\omega_p\\times\\vec p_i)
        \\;[+\\,\\vec z\\,u_i \\text{ (prismatic)}], \\qquad
    \\vec v_{C_i} = \\vec v_{O_i} + \\vec\\omega_i\\times\\vec c_i .

The angular accelerations ``α_i`` and the accelerations ``a_Ci`` are the time
derivatives of these lines (a vector fixed in a body changes at ``ω ×`` it):

.. math::

    \\vec\\alpha_i = R^T\\vec\\alpha_p + (R^T\\vec\\omega_p)\\times\\vec z\\,u_i + \\vec z\\,\\dot u_i,
    \\qquad
    \\vec a_{O_i} = R^T(\\vec a_{O_p} + \\vec\\alpha_p\\times\\vec p_i
        + \\vec\\omega_p\\times(\\vec\\omega_p\\times\\vec p_i))
        \\;[+\\,2\\,\\vec\\omega_i\\times\\vec z\\,u_i + \\vec z\\,\\dot u_i],

    \\vec a_{C_i} = \\vec a_{O_i} + \\vec\\alpha_i\\times\\vec c_i
        + \\vec\\omega_i\\times(\\vec\\omega_i\\times\\vec c_i) .

With the inertia force ``R*_i = −m_i a_Ci`` and the inertia torque
``T*_i = −(J_i α_i + ω_i × J_i ω_i)`` (``J_i`` the central inertia in body
axes, a constant), the generalized active forces (gravity, the drive) and the
generalized inertia forces are

.. math::

    F_r = \\sum_i \\vec v^{\\,C_i}_r\\cdot m_i\\vec g + \\tau_r, \\qquad
    F^*_r = \\sum_i \\left(\\vec v^{\\,C_i}_r\\cdot\\vec R^*_i
        + \\vec\\omega^{\\,i}_r\\cdot\\vec T^*_i\\right),

and Kane's dynamical equations are

.. math:: F_r + F^*_r = 0, \\qquad r = 1, \\dots, n .

Since ``v_r^{Ci} = T_r(i)`` and ``ω_r^i = Ω_r(i)``, ``F_r − τ_r`` is ``Q_r``
of (10.10), and ``−F*_r`` is ``Σ a q̈ + ΣΣ Γ q̇ q̇`` of (10.9): the coefficient
of ``u̇_s`` in ``−F*_r`` is ``a_sr`` (10.8).  The residual is
``E_r = −(F_r + F*_r)``.  The method forms no ``a``, ``Γ``, ``Q`` of its own:
the harness reads them off the residuals.

Constraints (10.40).  The reactions of the cuts are not ideal for the tree,
so they are generalized active forces: the cut's force ``F_c`` at the point
``P`` of body ``i`` is projected on the partial velocity of ``P``,
``v_r^P = ∂(v_Oi + ω_i × (r_P − o_i))/∂u_r``, and its couple ``M_c`` on
``ω_r^i``:

.. math::

    F_r \\mathrel{+}= \\sum_{\\text{cuts}} \\left(\\vec F_c\\cdot\\vec v^{\\,P}_r
        + \\vec M_c\\cdot\\vec\\omega^{\\,i}_r\\right)
        = \\lambda_\\nu \\frac{\\partial f^\\nu}{\\partial q^r},

with ``F_c``, ``M_c`` linear in the multipliers ``λ_ν``
(:func:`~eombench.methods.kinematics.cut_reactions`).

Rotors and joint friction.  A rotor on joint ``r`` (armature ``I_a``, turning with ``u_r`` about the joint's
axis: its partial angular velocity is the axis for ``u_r`` alone) has the inertia torque ``−I_a u̇_r`` about
it, so ``F*_r`` gains ``−I_a u̇_r``.  The friction of joint ``r``, a pair of couples (forces) ``∓D_r e_r`` on the
body and its carrier (``D_r = f_v u_r + f_c sgn u_r``), projected on the two bodies' partial angular velocities
(velocities) leaves the joint's relative one, ``e_r``: ``F_r`` gains ``−D_r``.

Only the speeds that move a body have partial velocities of it
(``v_r^{Ci} = ω_r^i = 0`` for a joint ``r`` that does not carry body ``i``), and
a massless body (``m_i = 0``, ``J_i = 0``) has neither inertia force nor
weight, so the sums run over those terms alone.

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> len(formed.residuals), formed.forms_canonical
(2, False)

References
----------
T. R. Kane, D. A. Levinson, "The use of Kane's dynamical equations in
robotics", *Int. J. Robotics Research* 2(3) (1983) 3–21.
T. R. Kane, D. A. Levinson, *Dynamics: Theory and Applications*, McGraw-Hill
1985: §2.14 (partial velocities), §4.4 (generalized active forces), §4.11
(generalized inertia forces), §6.1 (Kane's dynamical equations).
M. Lazarević, *Mehanika robota*, predavanja, handout 10: form (10.9), the
generalized forces (10.10), the constrained form (10.40).
"""

from __future__ import annotations

from eombench.methods.algebra import Backend, Mat, Vec
from eombench.methods.base import FormationMethod, Formed
from eombench.methods.kinematics import (
    coordinates,
    cut_reactions,
    forward_kinematics,
    gravity,
    joint_friction,
    moved_by,
    rotor_inertias,
)
from eombench.methods.steps import (
    Quantity,
    Step,
    constrained,
    describe_cuts,
    joint_dynamics_intermediates,
    joint_dynamics_step,
    multiplier_part,
    nonzero,
    per_coordinate,
    vector,
)
from eombench.robots.model import Robot


def inertia_torque(J: Mat, alpha: Vec, omega: Vec) -> Vec:
    """``T*_i = −(J_i α_i + ω_i × J_i ω_i)``: the inertia torque of a rigid body."""
    return -(J @ alpha + omega.cross(J @ omega))


class Method(FormationMethod):
    name = "kane"
    title = "Kane's dynamical equations (partial velocities, generalized active and inertia forces)"
    equations = ("10.9", "10.10", "10.40")

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        n = robot.dof
        x = coordinates(backend, n, robot.constraint_rows)
        u, u_dot = x.qd, x.qdd                                   # generalized speeds u_r = q̇^r
        bodies = forward_kinematics(robot, backend, x.q)
        zero = Vec((backend.zero,) * 3)
        moves = [moved_by(robot, i) for i in range(n)]           # the r with v_r^Ci, ω_r^i ≠ 0
        massive = [not backend.is_zero(b.mass) for b in bodies]
        rotary_inertia = [not all(backend.is_zero(entry) for row in b.inertia_local.rows for entry in row)
                          for b in bodies]
        g = gravity(robot, backend)

        # Outward: ω_i, v_Oi, v_Ci and their time derivatives α_i, a_Oi, a_Ci, in body-i axes;
        # the gravity g in body-i axes alongside.
        omega, v_O, v_C, alpha, a_O, a_C, g_body = [], [], [], [], [], [], []
        for b in bodies:
            i, R, p, z, c = b.index, b.R_local, b.p_local, b.axis_local, b.com_local
            if b.parent is None:
                w_p, v_p, al_p, a_p, g_p = zero, zero, zero, zero, g
            else:
                k = b.parent
                w_p, v_p, al_p, a_p, g_p = omega[k], v_O[k], alpha[k], a_O[k], g_body[k]
            w_in = R.T @ w_p                                     # ω_p in body-i axes
            v = R.T @ (v_p + w_p.cross(p))                       # v_Oi
            a = R.T @ (a_p + al_p.cross(p) + w_p.cross(w_p.cross(p)))   # a_Oi
            if b.revolute:
                w = w_in + z * u[i]                              # ω_i
                al = R.T @ al_p + w_in.cross(z) * u[i] + z * u_dot[i]   # α_i
            else:
                w, al = w_in, R.T @ al_p
                v = v + z * u[i]
                a = a + w.cross(z) * (2 * u[i]) + z * u_dot[i]
            omega.append(w)
            v_O.append(v)
            alpha.append(al)
            a_O.append(a)
            g_body.append(R.T @ g_p)
            v_C.append(v + w.cross(c) if massive[i] else None)                          # v_Ci
            a_C.append(a + al.cross(c) + w.cross(w.cross(c)) if massive[i] else None)   # a_Ci

        # Partial angular velocities ω_r^i and partial velocities v_r^Ci: the coefficients of u_r.
        omega_r = [[zero] * n for _ in range(n)]                 # ω_r^i, [i][r]
        v_r = [[zero] * n for _ in range(n)]                     # v_r^Ci, [i][r]
        for i in range(n):
            speeds = [u[r] for r in moves[i]]
            rows = list(omega[i]) + (list(v_C[i]) if massive[i] else [])
            coefficient = backend.jacobian(rows, speeds)         # ∂(ω_i, v_Ci)/∂u_r
            for k, r in enumerate(moves[i]):
                omega_r[i][r] = Vec(coefficient[j][k] for j in range(3))
                if massive[i]:
                    v_r[i][r] = Vec(coefficient[3 + j][k] for j in range(3))

        # Inertia forces R*_i = −m_i a_Ci and torques T*_i = −(J_i α_i + ω_i × J_i ω_i); weights m_i g.
        R_star = [-(a_C[i] * b.mass) if massive[i] else zero for i, b in enumerate(bodies)]
        T_star = [inertia_torque(b.inertia_local, alpha[i], omega[i]) if rotary_inertia[i] else zero
                  for i, b in enumerate(bodies)]
        weight = [g_body[i] * b.mass if massive[i] else zero for i, b in enumerate(bodies)]

        # Generalized active forces F_r (gravity, drive) and generalized inertia forces F_r*.
        F = list(x.tau)                                          # the drive τ_r
        F_star = [backend.zero] * n
        for i in range(n):
            for r in moves[i]:
                if massive[i]:
                    F[r] = F[r] + v_r[i][r].dot(weight[i])
                    F_star[r] = F_star[r] + v_r[i][r].dot(R_star[i])
                if rotary_inertia[i] and bodies[r].revolute:
                    F_star[r] = F_star[r] + omega_r[i][r].dot(T_star[i])

        # the rotors' inertia torques −I_a u̇_r and the joints' friction −D_r, on the joint's own partials
        rotors, friction = rotor_inertias(robot, backend), joint_friction(robot, backend, u)
        for r, inertia in rotors.items():
            F_star[r] = F_star[r] - inertia * u_dot[r]
        for r, drag in friction.items():
            F[r] = F[r] - drag

        # (10.40) the cuts' reactions as generalized active forces: F_c on v_r^P, M_c on ω_r^i
        reactions = cut_reactions(robot, backend, bodies, x.q, x.lam)
        v_r_P = []
        for cut in reactions:
            i = cut.body
            to_body = bodies[i].R.T                               # world axes -> body-i axes
            rho = to_body @ (cut.point - bodies[i].position)      # r_P − o_i
            speeds = [u[r] for r in moves[i]]
            coefficient = backend.jacobian(list(v_O[i] + omega[i].cross(rho)), speeds)   # ∂v_P/∂u_r
            force, moment = to_body @ cut.force, to_body @ cut.moment
            partials = {}
            for k, r in enumerate(moves[i]):
                partials[r] = Vec(coefficient[j][k] for j in range(3))
                F[r] = F[r] + force.dot(partials[r])
                if bodies[r].revolute:
                    F[r] = F[r] + moment.dot(omega_r[i][r])
            v_r_P.append((i, partials))

        # Kane's dynamical equations F_r + F_r* = 0; residual E_r = −(F_r + F_r*)
        residuals = [-(F[r] + F_star[r]) for r in range(n)]
        return Formed(
            method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
            intermediates={"u_r": list(u), "omega(i)": omega, "v(O_i)": v_O, "v(C_i)": v_C,
                           "omega_r(i)": omega_r, "v_r(C_i)": v_r, "alpha(i)": alpha, "a(C_i)": a_C,
                           "R*(i)": R_star, "T*(i)": T_star, "m_i g": weight, "F_r": F, "F_r*": F_star,
                           **joint_dynamics_intermediates(rotors, friction),
                           **({"v_r(P) of the cuts (i, {r: v_r^P})": v_r_P} if reactions else {})},
        )

    def steps(self, formed: Formed) -> list[Step]:
        """The generalized speeds, the outward velocities and their partials, the accelerations, the inertia forces
        and torques, the generalized active and inertia forces and Kane's equations; for a cut chain, the cut's
        reaction as a generalized active force (10.40)."""
        it, n, robot, x = formed.intermediates, formed.robot.dof, formed.robot, formed.coordinates

        def bodies(key, label, tex):
            return [Quantity(label.format(i + 1), tex.format(i + 1), vector(v))
                    for i, v in enumerate(it[key]) if v is not None]

        def partial(key, label, tex):
            return [Quantity(label.format(r + 1, i + 1), tex.format(r + 1, i + 1), vector(it[key][i][r]))
                    for i in range(n) for r in moved_by(robot, i) if nonzero(it[key][i][r])]

        steps = [
            Step("Generalized speeds", "", "u_r = q̇^r, r = 1 … n (so u̇_r = q̈^r).", []),
            Step("Outward: angular velocities and velocities", "",
                 "In the axes of body i: ω_i = Rᵀ ω_p + z u_i (revolute), v_Oi = Rᵀ( v_Op + ω_p × p_i ) [+ z u_i, "
                 "prismatic], v_Ci = v_Oi + ω_i × c_i.",
                 bodies("omega(i)", "ω_{}", r"\vec\omega_{{{}}}") + bodies("v(C_i)", "v_C{}", r"\vec v_{{C_{{{}}}}}")),
            Step("Partial angular velocities and partial velocities", "(10.10)",
                 "The coefficients of u_r: ω_r^i = ∂ω_i/∂u_r (= Ω_r(i)) and v_r^Ci = ∂v_Ci/∂u_r (= T_r(i)), "
                 "zero for a joint r that does not move body i.",
                 partial("omega_r(i)", "ω_{}({})", r"\vec\omega_{{{}}}^{{({})}}")
                 + partial("v_r(C_i)", "v_{}(C{})", r"\vec v_{{{}}}^{{\,C_{{{}}}}}")),
            Step("Outward: angular accelerations and accelerations", "",
                 "The time derivatives of the velocity lines: α_i = Rᵀ α_p + (Rᵀ ω_p) × z u_i + z u̇_i, "
                 "a_Ci = a_Oi + α_i × c_i + ω_i × (ω_i × c_i).",
                 bodies("alpha(i)", "α_{}", r"\vec\alpha_{{{}}}") + bodies("a(C_i)", "a_C{}", r"\vec a_{{C_{{{}}}}}")),
            Step("Inertia forces and torques", "", "R*_i = −m_i a_Ci and T*_i = −( J_i α_i + ω_i × J_i ω_i ).",
                 bodies("R*(i)", "R*({})", r"\vec R^*_{{{}}}") + bodies("T*(i)", "T*({})", r"\vec T^*_{{{}}}")),
            Step("Generalized active forces", "(10.10)", "F_r = Σ_i v_r^Ci·m_i g + τ_r: Q_r of (10.10) plus the drive.",
                 per_coordinate(it["F_r"], "F_{}", r"F_{{{}}}")),
            Step("Generalized inertia forces", "(10.9)",
                 "F_r* = Σ_i ( v_r^Ci·R*_i + ω_r^i·T*_i ) = −( Σ a q̈ + ΣΣ Γ q̇ q̇ ).",
                 per_coordinate(it["F_r*"], "F*_{}", r"F^*_{{{}}}")),
            Step("Kane's dynamical equations", "→ (10.9)", "F_r + F_r* = 0, r = 1 … n: the form (10.9).", []),
        ]
        steps[-1:-1] = joint_dynamics_step(formed, "A rotor on joint r (armature I_a, partial angular velocity the "
                                           "axis for u_r alone) adds the generalized inertia force −I_a u̇_r to F_r*; "
                                           "the joint's friction, couples ∓D_r e_r on the body and its carrier "
                                           "(D_r = f_v u_r + f_c sgn u_r), adds −D_r to F_r.", "(10.10)")
        if not constrained(formed):
            return steps
        cut_velocities = [Quantity(f"v_{r + 1}(P of body {i + 1})", rf"\vec v_{{{r + 1}}}^{{\,P({i + 1})}}", vector(v))
                          for i, partials in it["v_r(P) of the cuts (i, {r: v_r^P})"] for r, v in partials.items()
                          if nonzero(v)]
        steps.insert(6, Step(
            "The cut's reaction as a generalized active force", "(10.40)",
            f"Where {describe_cuts(robot)}, the cut's reaction is not ideal for the tree: its force F_c at the point "
            "P of body i (the multipliers λ_ν) is projected on the partial velocity v_r^P of P and its couple M_c on "
            "ω_r^i; so F_r gains Σ_cuts ( F_c·v_r^P + M_c·ω_r^i ) = λ_ν ∂f^ν/∂q^r, shown here as the multipliers' "
            "part of F_r.",
            cut_velocities + [Quantity(f"F^c_{r + 1}", rf"F^{{c}}_{{{r + 1}}}", multiplier_part(v, x.lam))
                              for r, v in enumerate(it["F_r"])]))
        steps[-1] = Step("Kane's dynamical equations", "→ (10.40)",
                         "F_r + F_r* = 0 with the cut's generalized reaction inside F_r: the form (10.40).", [])
        return steps
