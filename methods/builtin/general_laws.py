"""General laws of mechanics: the momentum and angular-momentum theorems, projected.

For each body ``V_i`` the momentum theorem and the angular-momentum theorem
about its centre of mass ``C_i`` (handout (10.1), (10.2)) are written with the
coefficient vectors of the body's motion,

.. math::

    \\frac{d\\vec K_i}{dt} = m_i\\Big(\\sum_\\alpha \\vec T_{\\alpha(i)}\\ddot q^\\alpha
        + \\sum_\\alpha\\sum_\\beta \\vec\\Gamma_{\\alpha\\beta(i)}\\dot q^\\alpha\\dot q^\\beta\\Big)
        = \\vec F_{R(i)} + \\vec R_{R(i)}                                                   \\quad (10.1)

    \\frac{d\\vec L_{C_i}}{dt} = \\sum_\\alpha \\vec b_{\\alpha(i)}\\ddot q^\\alpha
        + \\sum_\\alpha\\sum_\\beta \\vec d_{\\alpha\\beta(i)}\\dot q^\\alpha\\dot q^\\beta
        = \\vec M^a_{C_iR(i)} + \\vec M^r_{C_iR(i)}                                           \\quad (10.2)

with, for the centre of mass ``r_i(q)``, the angular-velocity coefficients
``Ω_α(i)`` (``ω_i = Σ_α Ω_α(i) q̇^α``: the unit axis ``e_α`` of a revolute joint
``α`` that moves body ``i``, zero otherwise) and the central inertia ``J_Ci``:

.. math::

    \\vec T_{\\alpha(i)} = \\frac{\\partial \\vec r_i}{\\partial q^\\alpha}, \\quad
    \\vec\\Gamma_{\\alpha\\beta(i)} = \\frac{\\partial \\vec T_{\\alpha(i)}}{\\partial q^\\beta}, \\quad
    \\vec b_{\\alpha(i)} = J_{C_i}\\vec\\Omega_{\\alpha(i)}, \\quad
    \\vec d_{\\alpha\\beta(i)} = J_{C_i}\\frac{\\partial\\vec\\Omega_{\\alpha(i)}}{\\partial q^\\beta}
        + \\vec\\Omega_{\\alpha(i)}\\times J_{C_i}\\vec\\Omega_{\\beta(i)} .

Dotting (10.1) with ``T_γ(i)`` and (10.2) with ``Ω_γ(i)`` and summing over the
bodies (10.3) gives form (10.9) with the coefficients read off as sums:

.. math::

    a_{\\alpha\\gamma} = \\sum_i \\left(m_i\\vec T_{\\alpha(i)}\\cdot\\vec T_{\\gamma(i)}
        + \\vec b_{\\alpha(i)}\\cdot\\vec\\Omega_{\\gamma(i)}\\right)                           \\quad (10.8)

    \\Gamma_{\\alpha\\beta,\\gamma} = \\sum_i \\left(m_i\\vec\\Gamma_{\\alpha\\beta(i)}\\cdot\\vec T_{\\gamma(i)}
        + \\vec d_{\\alpha\\beta(i)}\\cdot\\vec\\Omega_{\\gamma(i)}\\right)                     \\quad (10.6)

    Q_\\gamma = \\sum_i \\left(\\vec F_{R(i)}\\cdot\\vec T_{\\gamma(i)}
        + \\vec M^a_{C_iR(i)}\\cdot\\vec\\Omega_{\\gamma(i)}\\right)                           \\quad (10.10)

The reactions drop out because the constraints are ideal (second line of
(10.10)).  The active forces are gravity, ``F_R(i) = m_i g``, ``M^a_Ci = 0``;
the drives ``τ_γ`` add to ``Q_γ``.  The method forms ``a``, ``Γ`` and ``Q``
itself and writes the residuals of (10.9) from them.

Constraints (10.40).  Where the tree's coordinates are tied by constraints,
the reactions of the cuts are not ideal for the tree: the cut's force
``F_c`` at the point ``P`` of body ``i`` and its couple ``M_c`` (a weld; a
coupling's drive) reduce to the centre of mass as ``F_c`` and
``M_c + (r_P − r_i) × F_c``, and are projected like the active forces,

.. math::

    Q^r_\\gamma = \\sum_{\\text{cuts}} \\left(\\vec F_c\\cdot\\vec T_{\\gamma(i)}
        + \\left(\\vec M_c + (\\vec r_P - \\vec r_i)\\times\\vec F_c\\right)\\cdot
        \\vec\\Omega_{\\gamma(i)}\\right) = \\lambda_\\nu \\frac{\\partial f^\\nu}{\\partial q^\\gamma} ,

with ``F_c``, ``M_c`` linear in the multipliers ``λ_ν``
(:func:`~eombench.methods.kinematics.cut_reactions`).

Rotors and joint friction.  A rotor on joint ``γ`` (armature ``I_a``) is one more body, turning with
``q̇^γ`` about the joint's axis: its angular-velocity coefficient is ``e_γ`` for coordinate ``γ`` alone (the
engines' model of a reflected inertia: no carrier's rotation, no gyroscopic term), so its term of (10.8) is
``Ω_γ·I_a Ω_γ = I_a`` on ``a_γγ``, and of (10.6) nothing.  The friction of joint ``γ`` is a pair of active
couples (forces, for a slide) ``∓D_γ e_γ`` on the body and its carrier, ``D_γ = f_v q̇^γ + f_c sgn q̇^γ``;
projected as (10.10) on ``Ω_γ(i)`` (``T_γ(i)``) of the two bodies, only the joint's relative coefficient
``Ω_γ(body) − Ω_γ(carrier) = δ_γ e_γ`` survives, and ``e_γ·e_γ = 1``: ``Q^f_γ = −D_γ``, a non-potential
generalized force (:func:`~eombench.methods.kinematics.joint_friction`).

Only the coordinates that move a body enter its coefficients, so every sum
runs over those (``T_α(i) = Ω_α(i) = 0`` for a joint ``α`` that does not carry
body ``i``).

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> len(formed.metric_tensor), formed.forms_canonical
(2, True)

References
----------
M. Lazarević, *Mehanika robota*, predavanja, handout 10, §10.1, equations
(10.1)–(10.10).
"""

from __future__ import annotations

from eombench.methods.algebra import Backend, Vec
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
    matrix,
    nonzero,
    per_body,
    per_coordinate,
    vector,
    zero_vector,
)
from eombench.robots.model import Robot


class Method(FormationMethod):
    name = "general_laws"
    title = "General laws of mechanics (momentum and angular-momentum theorems, projected on T and Ω)"
    equations = ("10.1", "10.2", "10.3", "10.6", "10.8", "10.9", "10.10", "10.40")
    handout_order = 1                         # §10.1: the general laws come first in the handout

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        n = robot.dof
        x = coordinates(backend, n, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        zero = Vec((backend.zero,) * 3)
        moves = [moved_by(robot, i) for i in range(n)]          # the α with T_α(i), Ω_α(i) ≠ 0
        carried = [{i for i in range(n) if alpha in moves[i]} for alpha in range(n)]   # bodies moved by α

        def partial(v: Vec, coordinate) -> Vec:
            return v.map(lambda e: backend.diff(e, coordinate))

        # ∂Ω_α/∂q^β = ∂e_α/∂q^β, the same for every body joint α carries.  The axis e_α is
        # fixed in the parent of body α, so only the revolute joints that move that parent turn it.
        axis_derivative = {(alpha, beta): partial(bodies[alpha].axis, x.q[beta])
                           for alpha in range(n) if bodies[alpha].revolute
                           for beta in moves[alpha][:-1] if bodies[beta].revolute}

        T = [[zero] * n for _ in range(n)]                       # T_α(i)
        Omega = [[zero] * n for _ in range(n)]                   # Ω_α(i)
        b = [[zero] * n for _ in range(n)]                       # b_α(i)
        Gamma = [[[zero] * n for _ in range(n)] for _ in range(n)]   # Γ_αβ(i)
        d = [[[zero] * n for _ in range(n)] for _ in range(n)]       # d_αβ(i)
        for i, body in enumerate(bodies):
            J = body.inertia
            rotating = [alpha for alpha in moves[i] if bodies[alpha].revolute]
            for alpha in moves[i]:
                T[i][alpha] = partial(body.com, x.q[alpha])      # T_α(i) = ∂r_i/∂q^α
            for alpha in rotating:
                Omega[i][alpha] = bodies[alpha].axis             # Ω_α(i) = e_α
                b[i][alpha] = J @ Omega[i][alpha]                # b_α(i) = J_Ci Ω_α(i)
            for k, alpha in enumerate(moves[i]):
                for beta in moves[i][k:]:                        # Γ_αβ(i) = ∂²r_i/∂q^α∂q^β = Γ_βα(i)
                    Gamma[i][alpha][beta] = Gamma[i][beta][alpha] = partial(T[i][alpha], x.q[beta])
            for alpha in rotating:                               # d_αβ(i)
                for beta in moves[i]:
                    term = Omega[i][alpha].cross(b[i][beta]) if bodies[beta].revolute else zero
                    if (alpha, beta) in axis_derivative:
                        term = J @ axis_derivative[alpha, beta] + term
                    d[i][alpha][beta] = term

        # (10.8) metric tensor, symmetric: a_αγ = a_γα
        a = [[backend.zero] * n for _ in range(n)]
        for alpha in range(n):
            for gamma in range(alpha, n):
                total = backend.zero
                for i in sorted(carried[alpha] & carried[gamma]):
                    total = total + bodies[i].mass * T[i][alpha].dot(T[i][gamma]) + b[i][alpha].dot(Omega[i][gamma])
                a[alpha][gamma] = a[gamma][alpha] = total
        rotors = rotor_inertias(robot, backend)                  # (10.8) a rotor on joint γ: Ω_γ·I_a Ω_γ = I_a
        for gamma, inertia in rotors.items():
            a[gamma][gamma] = a[gamma][gamma] + inertia

        # (10.6) Christoffel symbols of the first kind Γ_αβ,γ: the translational sum
        # Σ m_i Γ_αβ(i)·T_γ(i) is symmetric in α, β; the rotational Σ d_αβ(i)·Ω_γ(i) is not.
        christoffel = [[[backend.zero] * n for _ in range(n)] for _ in range(n)]
        for alpha in range(n):
            for beta in range(alpha, n):
                for gamma in range(n):
                    moving = sorted(carried[alpha] & carried[beta] & carried[gamma])
                    translational = backend.zero
                    for i in moving:
                        translational = translational + bodies[i].mass * Gamma[i][alpha][beta].dot(T[i][gamma])
                    for first, second in ((alpha, beta), (beta, alpha))[:1 if alpha == beta else 2]:
                        total = translational
                        for i in moving:
                            total = total + d[i][first][second].dot(Omega[i][gamma])
                        christoffel[first][second][gamma] = total

        # (10.10) generalized forces of gravity: F_R(i) = m_i g, M^a_Ci = 0
        g = gravity(robot, backend)
        active_force = [g * body.mass for body in bodies]        # F_R(i)
        Q = []
        for gamma in range(n):
            total = backend.zero
            for i in sorted(carried[gamma]):
                total = total + active_force[i].dot(T[i][gamma])
            Q.append(total)

        # (10.40) generalized reactions of the cuts: F_c and M_c + (r_P − r_i) × F_c projected on T_γ(i), Ω_γ(i)
        reactions = cut_reactions(robot, backend, bodies, x.q, x.lam)
        Q_r = [backend.zero] * n
        for cut in reactions:
            i = cut.body
            couple = cut.moment + (cut.point - bodies[i].com).cross(cut.force)     # reduced to C_i
            for gamma in moves[i]:
                Q_r[gamma] = Q_r[gamma] + cut.force.dot(T[i][gamma])
                if bodies[gamma].revolute:
                    Q_r[gamma] = Q_r[gamma] + couple.dot(Omega[i][gamma])

        # (10.10) the joints' friction, a pair of couples across joint γ: Q^f_γ = −D_γ
        friction = joint_friction(robot, backend, x.qd)

        # (10.9) Σ_α a_αγ q̈^α + Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β − Q_γ − τ_γ (− Q^f_γ) (− Q^r_γ, (10.40))
        residuals = []
        for gamma in range(n):
            total = backend.zero
            for alpha in range(n):
                if not backend.is_zero(a[alpha][gamma]):
                    total = total + a[alpha][gamma] * x.qdd[alpha]
            for alpha in range(n):
                for beta in range(n):
                    if not backend.is_zero(christoffel[alpha][beta][gamma]):
                        total = total + christoffel[alpha][beta][gamma] * x.qd[alpha] * x.qd[beta]
            if gamma in friction:
                total = total + friction[gamma]
            residuals.append(total - Q[gamma] - x.tau[gamma] - Q_r[gamma] if reactions else
                             total - Q[gamma] - x.tau[gamma])

        return Formed(
            method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
            metric_tensor=a, christoffel=christoffel, generalized_forces=Q,
            intermediates={"T_alpha(i)": T, "Omega_alpha(i)": Omega, "Gamma_alphabeta(i)": Gamma,
                           "b_alpha(i)": b, "d_alphabeta(i)": d, "F_R(i)": active_force,
                           **joint_dynamics_intermediates(rotors, friction),
                           **({"Q_r": Q_r, "cut reactions": reactions, "r_C(i)": [body.com for body in bodies]}
                              if reactions else {})},
        )

    def steps(self, formed: Formed) -> list[Step]:
        """(10.1)–(10.10) in the handout's order: per body ``T_α(i)``, ``Ω_α(i)``, ``Γ_αβ(i)``, ``b_α(i)``,
        ``d_αβ(i)`` and ``F_R(i)``, the projections (10.3), then ``a`` (10.8), ``Γ`` (10.6), ``Q`` (10.10);
        for a cut chain, the cut's reaction projected like the active forces (10.40)."""
        it, n = formed.intermediates, formed.robot.dof
        T, Omega, Gamma, b, d = (it[k] for k in ("T_alpha(i)", "Omega_alpha(i)", "Gamma_alphabeta(i)", "b_alpha(i)",
                                                 "d_alphabeta(i)"))
        bodies = [(i, a) for i in range(n) for a in range(n)]
        steps = [
            Step("Base vectors of the centres of mass", "(10.1)",
                 "T_α(i) = ∂r_i/∂q^α for every coordinate α that moves body i (zero otherwise).",
                 [Quantity(f"T_{a + 1}({i + 1})", rf"\vec T_{{{a + 1}({i + 1})}}", vector(T[i][a]))
                  for i, a in bodies if nonzero(T[i][a])]),
            Step("Angular-velocity coefficients", "(10.2)",
                 "Ω_α(i): the unit axis e_α of each revolute joint α that moves body i, so ω_i = Σ_α Ω_α(i) q̇^α.",
                 [Quantity(f"Ω_{a + 1}({i + 1})", rf"\vec\Omega_{{{a + 1}({i + 1})}}", vector(Omega[i][a]))
                  for i, a in bodies if nonzero(Omega[i][a])]),
            Step("Second derivatives of the centres of mass", "(10.1)",
                 "Γ_αβ(i) = ∂T_α(i)/∂q^β, so that r̈_i = Σ T_α(i) q̈^α + ΣΣ Γ_αβ(i) q̇^α q̇^β.",
                 [Quantity(f"Γ_{a + 1}{c + 1}({i + 1})", rf"\vec\Gamma_{{{a + 1}{c + 1}({i + 1})}}",
                           vector(Gamma[i][a][c]))
                  for i, a in bodies for c in range(a, n) if nonzero(Gamma[i][a][c])]),
            Step("Angular-momentum coefficients", "(10.2), (10.7)",
                 "b_α(i) = J_Ci Ω_α(i), so that L_Ci = Σ b_α(i) q̇^α; d_αβ(i) = J_Ci ∂Ω_α(i)/∂q^β + Ω_α(i) × J_Ci "
                 "Ω_β(i), so that dL_Ci/dt = Σ b_α(i) q̈^α + ΣΣ d_αβ(i) q̇^α q̇^β.",
                 [Quantity(f"b_{a + 1}({i + 1})", rf"\vec b_{{{a + 1}({i + 1})}}", vector(b[i][a]))
                  for i, a in bodies if nonzero(b[i][a])]
                 + [Quantity(f"d_{a + 1}{c + 1}({i + 1})", rf"\vec d_{{{a + 1}{c + 1}({i + 1})}}", vector(d[i][a][c]))
                    for i, a in bodies for c in range(n) if nonzero(d[i][a][c])]),
            Step("Active forces", "(10.10)", "Gravity: F_R(i) = m_i g, and no active moment about C_i.",
                 per_body(it["F_R(i)"], "F_R({})", r"\vec F_{{R({})}}")),
            Step("Projections", "(10.3)",
                 "Dot the momentum theorem (10.1) of body i with T_γ(i), the angular-momentum theorem (10.2) with "
                 "Ω_γ(i), and sum over the bodies: the reactions drop out (ideal constraints), and the coefficients "
                 "of q̈^α, q̇^α q̇^β and the free term are the sums below.", []),
            Step("Metric tensor", "(10.8)", "a_αγ = Σ_i ( m_i T_α(i)·T_γ(i) + b_α(i)·Ω_γ(i) ).",
                 [Quantity("a", "a", matrix(formed.metric_tensor).T)]),
            Step("Christoffel symbols of the first kind", "(10.6)",
                 "Γ_αβ,γ = Σ_i ( m_i Γ_αβ(i)·T_γ(i) + d_αβ(i)·Ω_γ(i) ), one matrix [Γ_αβ,γ]_αβ per γ.",
                 [Quantity(f"[Γ_αβ,{g + 1}]", rf"\left[\Gamma_{{\alpha\beta,{g + 1}}}\right]",
                           matrix(n, n, lambda a, c: formed.christoffel[a][c][g])) for g in range(n)]),
            Step("Generalized forces", "(10.10)", "Q_γ = Σ_i ( F_R(i)·T_γ(i) + M^a_Ci·Ω_γ(i) ).",
                 [Quantity("Q", "Q", matrix(formed.generalized_forces))]),
        ]
        steps += joint_dynamics_step(formed, "A rotor on joint γ turns with q̇^γ about e_γ: its term of (10.8) is "
                                     "Ω_γ·I_a Ω_γ = I_a on a_γγ (none in (10.6)). The friction of joint γ is a pair "
                                     "of couples ∓D_γ e_γ on the body and its carrier, D_γ = f_v q̇^γ + f_c sgn q̇^γ; "
                                     "projected by (10.10), only Ω_γ(body) − Ω_γ(carrier) = e_γ survives: "
                                     "Q^f_γ = −D_γ.")
        if constrained(formed):
            steps[5].text = steps[5].text.replace("(ideal constraints)", "(ideal constraints) — the tree's; the "
                                                  "cut's reaction does not drop out, see the last step")
            steps.append(self._cut_step(formed))
        return steps

    @staticmethod
    def _cut_step(formed: Formed) -> Step:
        it, n = formed.intermediates, formed.robot.dof
        force, couple = {}, {}
        for cut in it["cut reactions"]:
            i, F = cut.body, vector(cut.force)
            C = vector(cut.moment) + (vector(cut.point) - vector(it["r_C(i)"][i])).cross(F)
            force[i] = force.get(i, zero_vector()) + F
            couple[i] = couple.get(i, zero_vector()) + C
        quantities = []
        for i in sorted(force):
            quantities.append(Quantity(f"F_c({i + 1})", rf"\vec F_{{c({i + 1})}}", force[i]))
            if nonzero(couple[i]):
                quantities.append(Quantity(f"M^c_C{i + 1}", rf"\vec M^{{c}}_{{C_{{{i + 1}}}}}", couple[i]))
        quantities += per_coordinate(it.get("Q_r", [0] * n), "Q^r_{}", r"Q^{{r}}_{{{}}}")
        return Step("Reaction of the cut", "(10.40)",
                    f"Where {describe_cuts(formed.robot)}, the cut's reaction is not ideal for the tree: its force F_c "
                    "(the multipliers λ_ν, world axes; opposite on the other body) and its couple M_c reduce to the "
                    "centre of mass C_i as F_c and M^c_Ci = M_c + (r_P − r_i) × F_c, and are projected like the "
                    "active forces: Q^r_γ = Σ_cuts ( F_c·T_γ(i) + M^c_Ci·Ω_γ(i) ) = λ_ν ∂f^ν/∂q^γ.", quantities)
