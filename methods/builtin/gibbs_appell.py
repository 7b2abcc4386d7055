"""Gibbs–Appell equations: the acceleration energy, differentiated by the accelerations.

The Gibbs function (acceleration energy) of the chain is one scalar in
``q, q̇, q̈``, formed from the acceleration ``a_Ci`` of each centre of mass,
the angular acceleration ``α_i`` and the angular velocity ``ω_i`` of each body
(``J_Ci`` the central inertia in world axes; the rotational terms are
evaluated in the body's own axes, where the inertia ``J_i`` is constant,
``α_i·J_Ci α_i = (R_iᵀα_i)·J_i (R_iᵀα_i)``):

.. math::

    S = \\frac12\\sum_i\\left(m_i\\,\\vec a_{C_i}\\cdot\\vec a_{C_i}
        + \\vec\\alpha_i\\cdot J_{C_i}\\vec\\alpha_i
        + 2\\,\\vec\\alpha_i\\cdot(\\vec\\omega_i\\times J_{C_i}\\vec\\omega_i)\\right)
        \\;(+\\ \\text{terms free of } \\ddot q).

The exact ``S = ½ Σ_i ∫ a·a dm`` of body ``i`` is ``½ m_i a_Ci·a_Ci + ½ α_i·J_Ci α_i
+ α_i·(ω_i × J_Ci ω_i) + ½ ∫ |ω_i × (ω_i × ρ)|² dm``; the last term depends on ``q``
and ``q̇`` only.  It is dropped: a term free of ``q̈`` does not change ``∂S/∂q̈``,
and ``∂S/∂q̈`` is all the equations use.  (The square of the ``q̇``-only part
of ``a_Ci`` is free of ``q̈`` too; it is left inside ``a_Ci·a_Ci``, where it
costs nothing to form and vanishes under ``∂/∂q̈``.)

The accelerations are formed by an outward recursion in world axes, from
the base (at rest) to the tips; body ``i`` with parent ``p``, ``e_i`` the
joint axis (fixed in the parent, so ``ė_i = ω_p × e_i``), ``d_i = o_i − o_p``
the origin of body ``i`` seen from its parent's origin and ``c_i = r_i − o_i``
its centre of mass seen from its origin:

.. math::

    \\vec\\omega_i = \\sum_\\alpha \\vec\\Omega_{\\alpha(i)}\\dot q^\\alpha, \\qquad
    \\vec\\alpha_i = \\vec\\alpha_p + (\\vec\\omega_p\\times\\vec e_i)\\,\\dot q^i + \\vec e_i\\,\\ddot q^i
    \\quad\\text{(revolute; } \\vec\\alpha_i = \\vec\\alpha_p \\text{ prismatic)}

    \\vec a_{o_i} = \\vec a_{o_p} + \\vec\\alpha_p\\times\\vec d_i
        + \\vec\\omega_p\\times(\\vec\\omega_p\\times\\vec d_i)
        \\;[+\\, 2\\,(\\vec\\omega_p\\times\\vec e_i)\\,\\dot q^i + \\vec e_i\\,\\ddot q^i \\text{ (prismatic)}]

    \\vec a_{C_i} = \\vec a_{o_i} + \\vec\\alpha_i\\times\\vec c_i
        + \\vec\\omega_i\\times(\\vec\\omega_i\\times\\vec c_i)

so ``a_Ci = Σ T_α(i) q̈^α + ΣΣ Γ_αβ(i) q̇^α q̇^β`` (10.1) and
``α_i = Σ Ω_α(i) q̈^α + …``, with ``∂a_Ci/∂q̈^α = T_α(i)`` and ``∂α_i/∂q̈^α = Ω_α(i)``.
Only the coordinates that move a body enter its accelerations.  The Gibbs–Appell
equations are then

.. math::

    E_\\gamma = \\frac{\\partial S}{\\partial \\ddot q^\\gamma} - Q_\\gamma - \\tau_\\gamma = 0,
    \\qquad
    Q_\\gamma = \\frac{\\partial W}{\\partial \\ddot q^\\gamma}, \\quad
    W = \\sum_i m_i\\,\\vec g\\cdot\\vec a_{C_i},

with ``∂S/∂q̈^γ`` by differentiating the one scalar ``S`` by the acceleration symbols
(:meth:`Backend.jacobian <eombench.methods.algebra.Backend.jacobian>` of ``[S]``: ``diff`` by each
``q̈^γ`` on sympy and symengine, one pass of algorithmic differentiation on casadi).
The generalized forces are Appell's: the coefficients of ``δq̈^γ`` in the power of the
active forces on a variation of the accelerations at fixed ``q, q̇``, here formed as the
derivative of the scalar ``W = Σ_i F_R(i)·a_Ci`` (gravity, ``F_R(i) = m_i g``; the ``q̈``-free
part of ``W`` drops out like that of ``S``).  They are ``Σ_i F_R(i)·T_γ(i)``, the
first line of (10.10) (and ``−∂Π/∂q^γ``); the ideal reactions of the tree's joints do
no work on ``δa`` and drop out (second line of (10.10)).  Carried out,
``∂S/∂q̈^γ = Σ_i (m_i a_Ci·T_γ(i) + (J_Ci α_i + ω_i × J_Ci ω_i)·Ω_γ(i))`` is the left-hand
side of (10.3), and the equations have form (10.9) with ``a_αγ = ∂²S/∂q̈^α∂q̈^γ``
(10.8); the method forms no ``a``, ``Γ`` of its own: the harness reads them off.

Constraints (10.40).  The reactions of the cuts are not ideal for the tree: the cut's
force ``F_c`` at the point ``P`` of body ``i`` and its couple ``M_c`` (linear in the
multipliers ``λ_ν``, :func:`~eombench.methods.kinematics.cut_reactions`) enter like the
active forces, by their power on the accelerations,

.. math::

    W_c = \\sum_{\\text{cuts}}\\left(\\vec F_c\\cdot\\vec a_P + \\vec M_c\\cdot\\vec\\alpha_i\\right), \\quad
    \\vec a_P = \\vec a_{o_i} + \\vec\\alpha_i\\times(\\vec r_P - \\vec o_i)
        + \\vec\\omega_i\\times(\\vec\\omega_i\\times(\\vec r_P - \\vec o_i)),

    Q^r_\\gamma = \\frac{\\partial W_c}{\\partial\\ddot q^\\gamma}
        = \\sum_{\\text{cuts}}\\left(\\vec F_c\\cdot\\frac{\\partial\\vec a_P}{\\partial\\ddot q^\\gamma}
        + \\vec M_c\\cdot\\frac{\\partial\\vec\\alpha_i}{\\partial\\ddot q^\\gamma}\\right)
        = \\lambda_\\nu\\frac{\\partial f^\\nu}{\\partial q^\\gamma},

(``∂a_P/∂q̈^γ`` is the partial velocity ``∂r_P/∂q^γ`` of the point), and the residual is
``E_γ = ∂S/∂q̈^γ − Q_γ − τ_γ − Q^r_γ``.

Rotors and joint friction.  A rotor on joint ``γ`` (armature ``I_a``, turning with ``q̇^γ`` about the joint's
axis) adds its acceleration energy ``½ I_a (q̈^γ)²`` to ``S``.  The friction of joint ``γ``, a pair of couples
(forces) ``∓D_γ e_γ`` on the body and its carrier (``D_γ = f_v q̇^γ + f_c sgn q̇^γ``), has its power on the
joint's relative acceleration, whose ``q̈`` part is ``e_γ q̈^γ``: ``W_f = −Σ_γ D_γ q̈^γ``, and
``Q^f_γ = ∂W_f/∂q̈^γ = −D_γ``, kept apart from gravity's ``Q`` (it depends on ``q̇``).

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> len(formed.residuals), "S" in formed.intermediates, formed.forms_canonical
(2, True, False)

References
----------
J. W. Gibbs, "On the fundamental formulae of dynamics", Amer. J. Math. 2 (1879) 49–64.
P. Appell, "Sur une forme générale des équations de la dynamique", C. R. Acad. Sci. Paris
129 (1899) 459–460, and J. reine angew. Math. 121 (1900) 310–319.
E. A. Desloge, "The Gibbs–Appell equations of motion", Am. J. Phys. 56 (1988) 841–846
(the acceleration energy of a rigid body, and the generalized forces as ``∂/∂q̈``).
M. Lazarević, *Mehanika robota*, predavanja, handout 10: the kinematics of (10.1), (10.2),
the projections (10.3), the generalized forces (10.10), form (10.9) and, with constraints, (10.40).
"""

from __future__ import annotations

from eombench.methods.algebra import Backend, Vec
from eombench.methods.base import FormationMethod, Formed
from eombench.methods.kinematics import (
    BodyFrame,
    angular_velocity,
    angular_velocity_coefficients,
    coordinates,
    cut_reactions,
    forward_kinematics,
    gravity,
    joint_friction,
    rotor_inertias,
)
from eombench.methods.steps import (
    Quantity,
    Step,
    constrained,
    describe_cuts,
    joint_dynamics_intermediates,
    joint_dynamics_step,
    per_body,
    per_coordinate,
)
from eombench.robots.model import Robot


class Method(FormationMethod):
    name = "gibbs_appell"
    title = "Gibbs–Appell equations (the acceleration energy S, differentiated by the accelerations)"
    equations = ("10.1", "10.3", "10.9", "10.10", "10.40")

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        n = robot.dof
        x = coordinates(backend, n, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        zero = Vec((backend.zero,) * 3)
        g = gravity(robot, backend)
        Omega = angular_velocity_coefficients(robot, bodies)          # the Ω_α(i) ≠ 0

        # Outward recursion in world axes: ω_i, α_i, a_oi (body origin) and a_Ci; the base is at rest.
        omega, alpha, a_o, a_C = [], [], [], []
        for i, body in enumerate(bodies):
            p = body.parent
            if p is None:
                w_p, al_p, a_p, R_p = zero, zero, zero, None
            else:
                w_p, al_p, a_p, R_p = omega[p], alpha[p], a_o[p], bodies[p].R
            e = body.axis                                              # e_i, fixed in the parent
            d = body.p_local if R_p is None else R_p @ body.p_local     # d_i = o_i − o_p
            w = angular_velocity(Omega[i], x.qd, zero)                 # ω_i = Σ Ω_α(i) q̇^α
            e_dot = w_p.cross(e)                                       # ė_i = ω_p × e_i
            a = a_p + al_p.cross(d) + w_p.cross(w_p.cross(d))           # a_oi, the transport part
            if body.revolute:
                al = al_p + e_dot * x.qd[i] + e * x.qdd[i]              # α_i
            else:
                al = al_p
                a = a + e_dot * (2 * x.qd[i]) + e * x.qdd[i]           # Coriolis and sliding acceleration
            c = body.R @ body.com_local                                # c_i = r_i − o_i
            omega.append(w)
            alpha.append(al)
            a_o.append(a)
            a_C.append(a + al.cross(c) + w.cross(w.cross(c)))          # a_Ci

        # The Gibbs function S, one scalar for the robot, and the power of gravity on the accelerations W.
        S = backend.zero
        W = backend.zero
        active_force = [g * body.mass for body in bodies]             # F_R(i) = m_i g
        for i, body in enumerate(bodies):
            S = S + self.body_gibbs_function(backend, body, a_C[i], alpha[i], omega[i])
            if not backend.is_zero(body.mass):
                W = W + active_force[i].dot(a_C[i])
        rotors, friction = rotor_inertias(robot, backend), joint_friction(robot, backend, x.qd)
        half = backend.constant(1) / 2
        for gamma, inertia in rotors.items():                    # a rotor's acceleration energy ½ I_a (q̈^γ)²
            S = S + half * inertia * x.qdd[gamma] * x.qdd[gamma]
        W_f = backend.zero
        for gamma, drag in friction.items():                     # the friction's power on e_γ q̈^γ: −D_γ q̈^γ
            W_f = W_f - drag * x.qdd[gamma]

        # (10.40) the power of the cuts' reactions on the accelerations: F_c on a_P, M_c on α_i
        reactions = cut_reactions(robot, backend, bodies, x.q, x.lam)
        W_c = backend.zero
        a_P = []
        for cut in reactions:
            i = cut.body
            rho = cut.point - bodies[i].position                        # r_P − o_i
            acceleration = a_o[i] + alpha[i].cross(rho) + omega[i].cross(omega[i].cross(rho))
            a_P.append((i, acceleration))
            W_c = W_c + cut.force.dot(acceleration) + cut.moment.dot(alpha[i])

        # The Gibbs–Appell equations: ∂S/∂q̈^γ = Q_γ + τ_γ (+ Q^r_γ)
        dS_dqdd = backend.jacobian([S], x.qdd)[0]                       # ∂S/∂q̈^γ (diff by each q̈^γ, or casadi's AD)
        Q = backend.jacobian([W], x.qdd)[0]                             # Q_γ = ∂W/∂q̈^γ (10.10)
        residuals = [dS_dqdd[gamma] - Q[gamma] - x.tau[gamma] for gamma in range(n)]
        intermediates = {"omega(i)": omega, "alpha(i)": alpha, "a_o(i)": a_o, "a_C(i)": a_C, "S": S,
                         "F_R(i)": active_force, "W": W, "dS/dqdd": dS_dqdd, "Q": Q,
                         **joint_dynamics_intermediates(rotors, friction)}
        if friction:
            Q_f = backend.jacobian([W_f], x.qdd)[0]                  # Q^f_γ = ∂W_f/∂q̈^γ = −D_γ
            residuals = [residuals[gamma] - Q_f[gamma] for gamma in range(n)]
            intermediates.update({"W_f": W_f, "Q_f": Q_f})
        if reactions:
            Q_r = backend.jacobian([W_c], x.qdd)[0]                     # Q^r_γ = ∂W_c/∂q̈^γ = λ_ν ∂f^ν/∂q^γ
            residuals = [residuals[gamma] - Q_r[gamma] for gamma in range(n)]
            intermediates.update({"a_P (i, a_P)": a_P, "W_c": W_c, "Q_r": Q_r})

        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
                      generalized_forces=Q, intermediates=intermediates)

    def body_gibbs_function(self, backend: Backend, body: BodyFrame, a_C: Vec, alpha: Vec, omega: Vec):
        """The acceleration energy of one body, up to its terms free of ``q̈``:
        ``S_i = ½ (m_i a_Ci·a_Ci + α_i·J_Ci α_i + 2 α_i·(ω_i × J_Ci ω_i))``, the rotational part in the
        body's own axes (``J_Ci = R_i J_i R_iᵀ``, the constant ``J_i``); nothing for a massless body
        (mass and inertia structurally zero)."""
        half = backend.constant(1) / 2
        S_i = backend.zero
        if not backend.is_zero(body.mass):
            S_i = S_i + half * body.mass * a_C.dot(a_C)
        J = body.inertia_local
        if not all(backend.is_zero(entry) for row in J.rows for entry in row):
            alpha_b, omega_b = body.R.T @ alpha, body.R.T @ omega          # α_i, ω_i in body axes
            # ½ α·J α + ½ · 2 α·(ω × J ω)
            S_i = S_i + half * alpha_b.dot(J @ alpha_b) + alpha_b.dot(omega_b.cross(J @ omega_b))
        return S_i

    def steps(self, formed: Formed) -> list[Step]:
        """The outward accelerations, the Gibbs function ``S`` and the power of gravity ``W`` on the
        accelerations, their derivatives by ``q̈``; for a cut chain, the power of the cut's reaction (10.40)."""
        it = formed.intermediates
        steps = [
            Step("Angular velocities and accelerations", "(10.2)",
                 "Outward, in world axes: ω_i = Σ_α Ω_α(i) q̇^α and α_i = α_p + (ω_p × e_i) q̇^i + e_i q̈^i "
                 "(revolute).",
                 per_body(it["omega(i)"], "ω_{}", r"\vec\omega_{{{}}}")
                 + per_body(it["alpha(i)"], "α_{}", r"\vec\alpha_{{{}}}")),
            Step("Accelerations of the centres of mass", "(10.1)",
                 "a_Ci = a_oi + α_i × c_i + ω_i × (ω_i × c_i), with a_oi carried out from the base.",
                 per_body(it["a_C(i)"], "a_C{}", r"\vec a_{{C_{{{}}}}}")),
            Step("The Gibbs function", "",
                 "S = ½ Σ_i ( m_i a_Ci·a_Ci + α_i·J_Ci α_i + 2 α_i·(ω_i × J_Ci ω_i) ), the acceleration energy "
                 "without its terms free of q̈ (they drop out of ∂S/∂q̈).",
                 [Quantity("S", "S", it["S"])]),
            Step("Generalized forces of gravity", "(10.10)",
                 "W = Σ_i F_R(i)·a_Ci, the power of gravity on the accelerations; Q_γ = ∂W/∂q̈^γ = Σ_i F_R(i)·T_γ(i).",
                 per_coordinate(it["Q"], "Q_{}", r"Q_{{{}}}")),
            Step("The Gibbs–Appell equations", "→ (10.9)",
                 "∂S/∂q̈^γ = Q_γ + τ_γ; ∂S/∂q̈^γ is Σ a q̈ + ΣΣ Γ q̇ q̇ of the form (10.9).",
                 per_coordinate(it["dS/dqdd"], "∂S/∂q̈_{}", r"\frac{{\partial S}}{{\partial \ddot q_{{{}}}}}")),
        ]
        steps[-1:-1] = joint_dynamics_step(formed, "A rotor on joint γ adds ½ I_a (q̈^γ)² to S; the friction of "
                                           "joint γ, a pair of couples ∓D_γ e_γ (D_γ = f_v q̇^γ + f_c sgn q̇^γ), has "
                                           "the power W_f = −Σ D_γ q̈^γ on the joints' relative accelerations, and "
                                           "Q^f_γ = ∂W_f/∂q̈^γ = −D_γ.", "(10.10)")
        if not constrained(formed):
            return steps
        steps.insert(4, Step(
            "The power of the cut's reaction", "(10.40)",
            f"Where {describe_cuts(formed.robot)}, the cut's force F_c at the point P of body i and its couple M_c "
            "(the multipliers λ_ν) act on the acceleration a_P of P and on α_i: W_c = Σ_cuts ( F_c·a_P + M_c·α_i ) "
            "and Q^r_γ = ∂W_c/∂q̈^γ = λ_ν ∂f^ν/∂q^γ.",
            [Quantity("W_c", "W_c", it["W_c"])] + per_coordinate(it["Q_r"], "Q^r_{}", r"Q^{{r}}_{{{}}}")))
        steps[-1] = Step("The Gibbs–Appell equations, with the cut's reaction", "→ (10.40)",
                         "∂S/∂q̈^γ = Q_γ + τ_γ + Q^r_γ: the form (10.40).", steps[-1].quantities)
        return steps
