"""D'Alembert's principle: active, reaction and inertial forces in equilibrium.

Each body ``V_i``, freed of its constraints, is in equilibrium under its active
forces, the reactions of its constraints and its inertial forces (handout
(10.11)–(10.13)).  Reduced to the centre of mass ``C_i``, the inertial forces
have the resultant and the moment

.. math::

    \\vec F^{in}_{R(i)} = -\\frac{d(m_i\\dot{\\vec r}_{C_i})}{dt} = -\\frac{d\\vec K_i}{dt}
        = -m_i\\ddot{\\vec r}_i ,                                                          \\quad (10.24)

    \\vec M^{in}_{C_iR(i)} = -\\frac{d\\vec L_{C_i}}{dt}
        = -\\left(J_{C_i}\\dot{\\vec\\omega}_i + \\vec\\omega_i\\times J_{C_i}\\vec\\omega_i\\right),

formed here as explicit vector expressions in ``q, q̇, q̈``: ``ṙ_i`` and ``r̈_i``
by differentiating the centre of mass ``r_i(q)`` along the motion, ``ω_i = Σ_α
Ω_α(i) q̇^α`` (``Ω_α(i)`` the unit axis ``e_α`` of a revolute joint ``α`` that
moves body ``i``) and ``ω̇_i`` its time derivative.  The equilibrium of body ``i``
is

.. math::

    \\sum_j \\vec F_{j(i)} + \\sum_k \\vec R_{k(i)} + \\vec F^{in}_{R(i)} = 0, \\qquad
    \\sum_j \\vec M_{C_i}(\\vec F_{j(i)}) + \\sum_k \\vec M_{C_i}(\\vec R_{k(i)})
        + \\vec M^{in}_{C_iR(i)} = 0 .                                              \\quad (10.25), (10.26)

Instead of eliminating the reactions body by body, the equilibrium systems are
given the virtual displacements the constraints allow,

.. math::

    \\delta\\vec r_i = \\sum_\\gamma \\vec T_{\\gamma(i)}\\,\\delta q^\\gamma, \\quad
    \\vec T_{\\gamma(i)} = \\frac{\\partial\\vec r_i}{\\partial q^\\gamma}, \\qquad
    \\delta\\vec\\theta_i = \\sum_\\gamma \\vec\\Omega_{\\gamma(i)}\\,\\delta q^\\gamma ,

on which the reactions of ideal constraints do no work (second line of
(10.10)).  What is left of the virtual work is, for every independent ``δq^γ``,

.. math::

    \\sum_i \\left[\\left(\\vec F_{R(i)} + \\vec F^{in}_{R(i)}\\right)\\cdot\\vec T_{\\gamma(i)}
        + \\left(\\vec M^a_{C_iR(i)} + \\vec M^{in}_{C_iR(i)}\\right)\\cdot\\vec\\Omega_{\\gamma(i)}\\right]
        + \\tau_\\gamma = 0 ,

with gravity as the active force (``F_R(i) = m_i g``, ``M^a_Ci = 0``) and the
drive ``τ_γ``.  Constraints (10.40): the reactions of the cuts are not ideal for the tree,
so their virtual work stays in the sum — the cut's force ``F_c`` on the
displacement ``δr_P = Σ_γ (∂r_P/∂q^γ) δq^γ`` of its point and its couple ``M_c``
on ``δθ_i``: ``+ Σ_cuts (F_c·∂r_P/∂q^γ + M_c·Ω_γ(i))``, which is
``λ_ν ∂f^ν/∂q^γ``.  The residual is the negative of that left-hand side, so that it
reads ``Σ a q̈ + ΣΣ Γ q̇ q̇ − Q − τ`` (10.9).

Rotors and joint friction.  A rotor on joint ``γ`` (armature ``I_a``, turning with ``q̇^γ`` about the joint's
axis) has the inertial couple ``−I_a q̈^γ e_γ``, whose virtual rotation is ``e_γ δq^γ``: it adds
``−I_a q̈^γ δq^γ``.  The friction of joint ``γ``, a pair of active couples (forces) ``∓D_γ e_γ`` on the body and
its carrier (``D_γ = f_v q̇^γ + f_c sgn q̇^γ``), does work on the joint's relative virtual displacement
``e_γ δq^γ`` alone: ``−D_γ δq^γ``.  The method forms no ``a``, ``Γ``,
``Q`` of its own: the harness reads them off the residuals.

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> len(formed.residuals), formed.forms_canonical
(2, False)

References
----------
M. Lazarević, *Mehanika robota*, predavanja, handout 10, §10.2, equations
(10.11)–(10.26).
C. Lanczos, *The Variational Principles of Mechanics*, 4th ed., Dover 1970,
chapter III (the principle of virtual work and d'Alembert's principle).
"""

from __future__ import annotations

from eombench.methods.algebra import Backend, Vec
from eombench.methods.base import FormationMethod, Formed
from eombench.methods.kinematics import (
    angular_velocity,
    angular_velocity_coefficients,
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
    per_body,
    per_coordinate,
    unique,
    vector,
)
from eombench.robots.model import Robot


class Method(FormationMethod):
    name = "dalembert"
    title = "D'Alembert's principle (inertial forces, virtual displacements)"
    equations = ("10.10", "10.11", "10.13", "10.24", "10.25", "10.26", "10.9", "10.40")
    handout_order = 2                         # §10.2

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        n = robot.dof
        x = coordinates(backend, n, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        zero = Vec((backend.zero,) * 3)
        g = gravity(robot, backend)
        moves = [moved_by(robot, i) for i in range(n)]                          # the γ with T_γ(i) ≠ 0
        Omega = angular_velocity_coefficients(robot, bodies)                     # the Ω_γ(i) ≠ 0

        def rate(v: Vec, accelerations=None) -> Vec:
            """d/dt along the motion (with q̈ when ``v`` depends on q̇)."""
            return v.map(lambda e: backend.time_derivative(e, x.q, x.qd, accelerations))

        r_dot, r_ddot, omega, omega_dot = [], [], [], []
        F_a, F_in, M_in = [], [], []
        delta_r = [[zero] * n for _ in range(n)]       # T_γ(i), the coefficient of δq^γ in δr_i
        delta_theta = [[zero] * n for _ in range(n)]   # Ω_γ(i), the coefficient of δq^γ in δθ_i
        for i, body in enumerate(bodies):
            J, m = body.inertia, body.mass
            # (10.24) F^in = −dK_i/dt = −m_i r̈_i
            v = rate(body.com)                                  # ṙ_i
            acceleration = rate(v, x.qdd)                       # r̈_i
            inertial_force = -(acceleration * m)                # F^in_R(i)
            # M^in = −dL_Ci/dt = −(J_Ci ω̇_i + ω_i × J_Ci ω_i)
            w = angular_velocity(Omega[i], x.qd, zero)          # ω_i = Σ Ω_α(i) q̇^α
            w_dot = rate(w, x.qdd)                              # ω̇_i
            inertial_couple = -(J @ w_dot + w.cross(J @ w))     # M^in_Ci R(i)
            # virtual displacements δr_i = Σ T_γ(i) δq^γ, δθ_i = Σ Ω_γ(i) δq^γ
            for gamma in moves[i]:
                delta_r[i][gamma] = body.com.map(lambda e: backend.diff(e, x.q[gamma]))   # T_γ(i) = ∂r_i/∂q^γ
            for gamma, e in Omega[i].items():
                delta_theta[i][gamma] = e                       # Ω_γ(i) = e_γ
            r_dot.append(v)
            r_ddot.append(acceleration)
            omega.append(w)
            omega_dot.append(w_dot)
            F_a.append(g * m)                                   # F_R(i) = m_i g (10.16); M^a_Ci = 0 (10.17)
            F_in.append(inertial_force)
            M_in.append(inertial_couple)

        # Virtual work of active and inertial forces per δq^γ; the reactions do none (10.10).
        virtual_work = []
        for gamma in range(n):
            total = backend.zero
            for i in range(n):
                if gamma in moves[i]:
                    total = total + (F_a[i] + F_in[i]).dot(delta_r[i][gamma])
                if gamma in Omega[i]:
                    total = total + M_in[i].dot(delta_theta[i][gamma])
            virtual_work.append(total)

        # the rotors' inertial couples −I_a q̈^γ e_γ and the joints' friction −D_γ e_γ, on the joint's e_γ δq^γ
        rotors, friction = rotor_inertias(robot, backend), joint_friction(robot, backend, x.qd)
        for gamma, inertia in rotors.items():
            virtual_work[gamma] = virtual_work[gamma] - inertia * x.qdd[gamma]
        for gamma, drag in friction.items():
            virtual_work[gamma] = virtual_work[gamma] - drag

        # (10.40) virtual work of the cuts' reactions: F_c on δr_P = ∂r_P/∂q^γ δq^γ, M_c on δθ_i = Ω_γ(i) δq^γ
        reactions = cut_reactions(robot, backend, bodies, x.q, x.lam)
        for cut in reactions:
            for gamma in moves[cut.body]:
                delta_P = cut.point.map(lambda e: backend.diff(e, x.q[gamma]))        # ∂r_P/∂q^γ
                work = cut.force.dot(delta_P)
                if gamma in Omega[cut.body]:
                    work = work + cut.moment.dot(delta_theta[cut.body][gamma])
                virtual_work[gamma] = virtual_work[gamma] + work

        return Formed(
            method=self.name, robot=robot, backend=backend, coordinates=x,
            residuals=[-virtual_work[gamma] - x.tau[gamma] for gamma in range(n)],
            intermediates={"r_dot(i)": r_dot, "r_ddot(i)": r_ddot, "omega(i)": omega, "omega_dot(i)": omega_dot,
                           "F_R(i)": F_a, "F_in(i)": F_in, "M_in(i)": M_in,
                           "delta_r(i)": delta_r, "delta_theta(i)": delta_theta, "virtual_work": virtual_work,
                           **joint_dynamics_intermediates(rotors, friction),
                           **({"cut reactions": reactions} if reactions else {})},
        )

    def steps(self, formed: Formed) -> list[Step]:
        """(10.11)–(10.26): the accelerations, the inertial forces and couples, the active forces, the virtual
        displacements and the virtual work per δq^γ; for a cut chain, the virtual work of the cut's reaction."""
        it, n = formed.intermediates, formed.robot.dof
        delta_r, delta_theta = it["delta_r(i)"], it["delta_theta(i)"]
        steps = [
            Step("Accelerations of the centres of mass", "", "r̈_i, the second time derivative of r_i(q).",
                 per_body(it["r_ddot(i)"], "r̈_{}", r"\ddot{{\vec r}}_{{{}}}")),
            Step("Angular velocities and accelerations", "", "ω_i = Σ_α Ω_α(i) q̇^α and ω̇_i.",
                 per_body(it["omega(i)"], "ω_{}", r"\vec\omega_{{{}}}")
                 + per_body(it["omega_dot(i)"], "ω̇_{}", r"\dot{{\vec\omega}}_{{{}}}")),
            Step("Inertial forces", "(10.20), (10.24)", "F^in(i) = −dK_i/dt = −m_i r̈_i.",
                 per_body(it["F_in(i)"], "F^in({})", r"\vec F^{{in}}_{{({})}}")),
            Step("Inertial couples", "(10.21), (10.26)", "M^in(i) = −dL_Ci/dt = −( J_Ci ω̇_i + ω_i × J_Ci ω_i ).",
                 per_body(it["M_in(i)"], "M^in({})", r"\vec M^{{in}}_{{C_{}}}")),
            Step("Active forces", "(10.16), (10.17)", "F_R(i) = m_i g; no active moment about C_i.",
                 per_body(it["F_R(i)"], "F_R({})", r"\vec F_{{R({})}}")),
            Step("Virtual displacements", "(10.3)",
                 "δr_i = Σ_γ T_γ(i) δq^γ and δθ_i = Σ_γ Ω_γ(i) δq^γ; the reactions do no virtual work.",
                 [Quantity(f"T_{g + 1}({i + 1})", rf"\vec T_{{{g + 1}({i + 1})}}", vector(delta_r[i][g]))
                  for i in range(n) for g in range(n) if nonzero(delta_r[i][g])]
                 + [Quantity(f"Ω_{g + 1}({i + 1})", rf"\vec\Omega_{{{g + 1}({i + 1})}}", vector(delta_theta[i][g]))
                    for i in range(n) for g in range(n) if nonzero(delta_theta[i][g])]),
            Step("Virtual work per δq^γ", "(10.13), (10.25), (10.26), (10.10)",
                 "Active, reaction and inertial forces are in equilibrium (10.13); their virtual work on δr_i, δθ_i "
                 "is δA_γ = Σ_i ( (F_R(i) + F^in(i))·T_γ(i) + M^in(i)·Ω_γ(i) ) per δq^γ (the reactions do none, "
                 "(10.10)), so δA_γ + τ_γ = 0 for every γ.",
                 per_coordinate(it["virtual_work"], "δA_{}", r"\delta A_{{{}}}")),
        ]
        steps[-1:-1] = joint_dynamics_step(formed, "A rotor on joint γ (armature I_a) has the inertial couple "
                                           "−I_a q̈^γ e_γ, the joint's friction the pair of couples ∓D_γ e_γ on the "
                                           "body and its carrier (D_γ = f_v q̇^γ + f_c sgn q̇^γ); on the joint's own "
                                           "virtual rotation e_γ δq^γ they do −(I_a q̈^γ + D_γ) δq^γ, which δA_γ "
                                           "includes.", "(10.13), (10.10)")
        if constrained(formed):
            last = steps[-1]
            last.text = ("Active, reaction and inertial forces are in equilibrium (10.13); their virtual work on "
                         "δr_i, δθ_i is δA_γ = Σ_i ( (F_R(i) + F^in(i))·T_γ(i) + M^in(i)·Ω_γ(i) ) + δA^c_γ per δq^γ "
                         "(the tree's reactions do none, (10.10); the cut's do, (10.40)), so δA_γ + τ_γ = 0 for "
                         "every γ.")
            last.equations += ", (10.40)"
            steps.insert(len(steps) - 1, self._cut_step(formed))
        return steps

    @staticmethod
    def _cut_step(formed: Formed) -> Step:
        it, x, robot = formed.intermediates, formed.coordinates, formed.robot
        quantities, used = [], set()
        for cut in it["cut reactions"]:
            i = cut.body
            tag = unique(f"{i + 1}", used)
            quantities.append(Quantity(f"F_c({tag})", rf"\vec F_{{c({tag})}}", vector(cut.force)))
            if nonzero(cut.moment):
                quantities.append(Quantity(f"M_c({tag})", rf"\vec M_{{c({tag})}}", vector(cut.moment)))
            point = vector(cut.point)
            for g in moved_by(robot, i):
                dP = point.diff(x.q[g])
                if nonzero(dP):
                    quantities.append(Quantity(f"∂r_P({tag})/∂q_{g + 1}",
                                               rf"\frac{{\partial \vec r_{{P({tag})}}}}{{\partial q_{{{g + 1}}}}}", dP))
        quantities += [Quantity(f"δA^c_{g + 1}", rf"\delta A^{{c}}_{{{g + 1}}}", multiplier_part(v, x.lam))
                       for g, v in enumerate(it["virtual_work"])]
        return Step("Virtual work of the cut's reaction", "(10.40)",
                    f"Where {describe_cuts(robot)}, the tree's reactions still do no virtual work, the cut's do: its "
                    "force F_c at the point P of body i (the multipliers λ_ν, world axes; the opposite force on the "
                    "other body) on δr_P = Σ_γ ∂r_P/∂q^γ δq^γ, and a couple M_c on δθ_i, give per δq^γ "
                    "δA^c_γ = Σ_cuts ( F_c·∂r_P/∂q^γ + M_c·Ω_γ(i) ) = λ_ν ∂f^ν/∂q^γ.", quantities)
