"""The metric route: the metric tensor from the velocity coefficients, the Christoffel symbols by differentiating it.

The handout's thesis taken literally: every method ends in form (10.9), and
for automatic formation it only has to form the coordinates of the metric
tensor ``a_αγ``, the Christoffel symbols of the first kind ``Γ_αβ,γ`` and the
generalized forces ``Q_γ``.  This method forms each of them by its own
definition.  First the metric tensor from the bodies' velocity coefficients
``T_α(i) = ∂r_i/∂q^α`` and ``Ω_α(i)`` (the unit axis ``e_α`` of a revolute
joint ``α`` that moves body ``i``, zero otherwise), with ``b_α(i) = J_Ci Ω_α(i)``:

.. math::

    a_{\\alpha\\gamma} = \\sum_i \\left(m_i\\,\\vec T_{\\alpha(i)}\\cdot\\vec T_{\\gamma(i)}
        + \\vec\\Omega_{\\alpha(i)}\\cdot J_{C_i}\\vec\\Omega_{\\gamma(i)}\\right)               \\quad (10.8)

then the Christoffel symbols by differentiating ``a`` (no accelerations of the
bodies are formed: this is the route of chapter 8, not of (10.6)),

.. math::

    \\Gamma_{\\alpha\\beta,\\gamma} = \\frac12\\left(\\frac{\\partial a_{\\alpha\\gamma}}{\\partial q^\\beta}
        + \\frac{\\partial a_{\\beta\\gamma}}{\\partial q^\\alpha}
        - \\frac{\\partial a_{\\alpha\\beta}}{\\partial q^\\gamma}\\right)                     \\quad (8.20)

and the generalized forces of gravity from its potential ``Π = −Σ_i m_i g·r_i``,

.. math::

    Q_\\gamma = -\\frac{\\partial \\Pi}{\\partial q^\\gamma}, \\qquad
    \\sum_\\alpha a_{\\alpha\\gamma}\\ddot q^\\alpha
        + \\sum_\\alpha\\sum_\\beta \\Gamma_{\\alpha\\beta,\\gamma}\\dot q^\\alpha\\dot q^\\beta
        = Q_\\gamma + \\tau_\\gamma .                                                        \\quad (10.9)

Each distinct ``∂a_αβ/∂q^γ`` is formed once (``a`` is symmetric, so there are
at most ``n²(n + 1)/2``) and used in the three symbols it enters; the
coefficients of (8.20) are collected first, so that ``Γ_αβ,α = ½ ∂a_αα/∂q^β``
comes out without a term that cancels.  Many of the derivatives vanish, and
they are found from the tree, not by differentiating: the term of body ``i``
in ``a_αβ`` is made of dot products of ``T_α(i)``, ``T_β(i)``, ``Ω_α(i)``,
``Ω_β(i)`` and ``J_Ci``, which a rigid motion of body ``i`` together with the
axes ``α`` and ``β`` leaves unchanged.  A coordinate ``q^γ`` of a joint above
the upper of the joints ``α``, ``β``, or that joint itself, moves all of them
rigidly; one that does not move body ``i`` moves none of them.  So

.. math::

    \\frac{\\partial a_{\\alpha\\beta}}{\\partial q^\\gamma} = 0
    \\quad\\text{unless joint } \\gamma \\text{ lies strictly below the upper of } \\alpha, \\beta
    \\text{ and moves a body that both carry} ;

in particular ``a`` never changes with the first joint of a chain, whatever
its axis (``Q`` does, unless that axis is vertical: then ``∂Π/∂q^1`` comes out
zero by itself).  Bodies without mass (and without inertia) add nothing to
``a`` or ``Π`` and are left out of the sums.

Rotors and joint friction.  A rotor on joint ``γ`` (armature ``I_a``) turns with ``q̇^γ`` about the joint's
axis: its term of (10.8) is ``I_a`` on ``a_γγ``, a constant, so no derivative of ``a`` and no Christoffel symbol
changes.  Friction has no potential: its generalized forces come, as ``Q`` from ``Π``, from a function —
Rayleigh's dissipation function ``ℛ = ½ Σ_γ f_v (q̇^γ)²``, ``Q^f_γ = −∂ℛ/∂q̇^γ`` — and the dry part
``−f_c sgn q̇^γ`` (the derivative of ``f_c |q̇^γ|``, written out;
:func:`~eombench.methods.kinematics.dissipation_forces`).

Constraints (10.40).  For a robot whose tree coordinates are tied by
holonomic constraints ``f^ν(q) = 0``, the generalized reaction of the cuts is
formed as the handout writes it, by differentiating the constraint functions
themselves: the kept rows ``f^ν(q)`` written from the shared kinematics (the
points of a loop closure, the relative rotation of a weld, the coordinates of a
coupling; :func:`eombench.methods.kinematics.constraint_equations`), then
``∂f^ν/∂q^γ`` on the backend:

.. math::

    E_\\gamma = \\sum_\\alpha a_{\\alpha\\gamma}\\ddot q^\\alpha
        + \\sum_\\alpha\\sum_\\beta \\Gamma_{\\alpha\\beta,\\gamma}\\dot q^\\alpha\\dot q^\\beta
        - Q_\\gamma - \\tau_\\gamma - \\lambda_\\nu\\frac{\\partial f^\\nu}{\\partial q^\\gamma} .  \\quad (10.40)

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> formed.forms_canonical
True
>>> da = formed.intermediates["da/dq"]            # da[α][β][γ] = ∂a_αβ/∂q^γ
>>> all(formed.backend.is_zero(da[al][be][0]) for al in range(2) for be in range(2))   # a is free of q^1
True

References
----------
M. Lazarević, *Mehanika robota*, predavanja: chapter 8, the Christoffel
symbols of the first kind (8.20); handout 10, the metric tensor from the
velocity coefficients (10.8), form (10.9) and, with constraints, (10.40).
M. W. Spong, S. Hutchinson, M. Vidyasagar, *Robot Modeling and Control*,
Wiley 2006, chapter 7 (the Christoffel symbols ``c_ijk`` of the inertia matrix,
and the skew symmetry of ``Ḋ − 2C``).
"""

from __future__ import annotations

from fractions import Fraction

from eombench.methods.algebra import Backend, Vec
from eombench.methods.base import FormationMethod, Formed
from eombench.methods.kinematics import (
    angular_velocity_coefficients,
    constraint_equations,
    coordinates,
    dissipation_forces,
    forward_kinematics,
    gravity,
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
    per_coordinate,
    rows_text,
    vector,
)
from eombench.robots.model import Robot


class Method(FormationMethod):
    name = "metric"
    title = "The metric route: a from the velocity coefficients, Γ by differentiating a, Q from the potential"
    equations = ("8.20", "10.8", "10.9", "10.40")

    @staticmethod
    def christoffel_terms(alpha: int, beta: int, gamma: int) -> tuple:
        """(8.20) as data: the derivatives ``((k, l), m)``, i.e. ``∂a_kl/∂q^m``, that make ``2 Γ_αβ,γ``, and
        their signs."""
        return ((((alpha, gamma), beta), 1), (((beta, gamma), alpha), 1), (((alpha, beta), gamma), -1))

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        n = robot.dof
        x = coordinates(backend, n, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        zero = Vec((backend.zero,) * 3)
        moves = [set(moved_by(robot, i)) for i in range(n)]            # the α that move body i

        # Which bodies enter the sums: those with mass (translation), those with inertia (rotation).
        massive = [not backend.is_zero(body.mass) for body in bodies]
        spinning = [not all(backend.is_zero(e) for row in body.inertia_local.rows for e in row) for body in bodies]

        def partial(v: Vec, coordinate) -> Vec:
            return v.map(lambda e: backend.diff(e, coordinate))

        # Velocity coefficients: T_α(i) = ∂r_i/∂q^α, Ω_α(i) = e_α, b_α(i) = J_Ci Ω_α(i) (T and b formed
        # only where they enter (10.8): T of the bodies with mass, b of those with inertia)
        T = [[zero] * n for _ in range(n)]
        Omega = [[zero] * n for _ in range(n)]
        b = [[zero] * n for _ in range(n)]
        axes = angular_velocity_coefficients(robot, bodies)
        for i, body in enumerate(bodies):
            if massive[i]:
                for alpha in moves[i]:
                    T[i][alpha] = partial(body.com, x.q[alpha])
            for alpha, e in axes[i].items():
                Omega[i][alpha] = e
                if spinning[i]:
                    b[i][alpha] = body.inertia @ e

        # (10.8) the metric tensor, symmetric: a_αγ = a_γα; only the bodies both joints carry
        a = [[backend.zero] * n for _ in range(n)]
        for alpha in range(n):
            for gamma in range(alpha, n):
                total = backend.zero
                for i in range(n):
                    if alpha in moves[i] and gamma in moves[i]:
                        if massive[i]:
                            total = total + bodies[i].mass * T[i][alpha].dot(T[i][gamma])
                        if spinning[i] and alpha in axes[i] and gamma in axes[i]:
                            total = total + Omega[i][alpha].dot(b[i][gamma])
                a[alpha][gamma] = a[gamma][alpha] = total
        rotors = rotor_inertias(robot, backend)                   # (10.8) a rotor on joint γ: I_a on a_γγ
        for gamma, inertia in rotors.items():
            a[gamma][gamma] = a[gamma][gamma] + inertia

        # ∂a_αβ/∂q^γ, each distinct one once (α ≤ β), and only where q^γ can change a_αβ: joint γ strictly
        # below the upper of α, β, moving a body that both carry (a rigid motion leaves each term unchanged).
        def can_change(alpha: int, beta: int, gamma: int) -> bool:
            if backend.is_zero(a[alpha][beta]):
                return False
            upper = alpha if alpha in moves[beta] else beta
            return gamma not in moves[upper] and any(
                {alpha, beta, gamma} <= moves[i] for i in range(n) if massive[i] or spinning[i])

        da = [[[backend.zero] * n for _ in range(n)] for _ in range(n)]     # da[α][β][γ] = ∂a_αβ/∂q^γ
        for gamma in range(n):
            pairs = [(al, be) for al in range(n) for be in range(al, n) if can_change(al, be, gamma)]
            column = backend.jacobian([a[al][be] for al, be in pairs], [x.q[gamma]])
            for (al, be), (derivative,) in zip(pairs, column):
                da[al][be][gamma] = da[be][al][gamma] = derivative

        # (8.20) Γ_αβ,γ = ½(∂a_αγ/∂q^β + ∂a_βγ/∂q^α − ∂a_αβ/∂q^γ), symmetric in α, β; the three
        # derivatives collected by which one they are, so that equal ones add and opposite ones cancel
        christoffel = [[[backend.zero] * n for _ in range(n)] for _ in range(n)]
        for alpha in range(n):
            for beta in range(alpha, n):
                for gamma in range(n):
                    weights: dict[tuple, Fraction] = {}
                    for ((k, l), m), sign in self.christoffel_terms(alpha, beta, gamma):
                        key = (min(k, l), max(k, l), m)
                        weights[key] = weights.get(key, Fraction(0)) + Fraction(sign, 2)
                    by_weight: dict[Fraction, object] = {}         # |weight| -> signed sum of its derivatives
                    for (k, l, m), w in weights.items():
                        derivative = da[k][l][m]
                        if w != 0 and not backend.is_zero(derivative):
                            partial_sum = by_weight.get(abs(w), backend.zero)
                            by_weight[abs(w)] = partial_sum + derivative if w > 0 else partial_sum - derivative
                    total = backend.zero
                    for w, partial_sum in by_weight.items():
                        total = total + (partial_sum if w == 1 else
                                         backend.constant(w.numerator) / w.denominator * partial_sum)
                    christoffel[alpha][beta][gamma] = christoffel[beta][alpha][gamma] = total

        # Q_γ = −∂Π/∂q^γ, the potential of gravity Π = −Σ_i m_i g·r_i
        g = gravity(robot, backend)
        Pi = backend.zero
        for i, body in enumerate(bodies):
            if massive[i]:
                Pi = Pi - body.mass * g.dot(body.com)
        dPi_dq = backend.jacobian([Pi], x.q)[0]
        Q = [-d for d in dPi_dq]

        # (10.40) the generalized reaction of the cuts, λ_ν ∂f^ν/∂q^γ, from the constraint functions f^ν(q)
        f = constraint_equations(robot, backend, bodies, x.q)
        df_dq = backend.jacobian(f, x.q) if f else []                        # df_dq[ν][γ] = ∂f^ν/∂q^γ
        reaction = [backend.zero] * n
        for lam, row in zip(x.lam, df_dq):
            for gamma, derivative in enumerate(row):
                if not backend.is_zero(derivative):
                    reaction[gamma] = reaction[gamma] + lam * derivative

        # Q^f_γ = −∂ℛ/∂q̇^γ − f_c sgn q̇^γ: the friction, from Rayleigh's dissipation function and the dry part
        R, friction = dissipation_forces(robot, backend, x.qd)

        # (10.9) Σ_α a_αγ q̈^α + Σ_α Γ_αα,γ (q̇^α)² + 2 Σ_{α<β} Γ_αβ,γ q̇^α q̇^β − Q_γ − τ_γ (− Q^f_γ)
        # (− λ_ν ∂f^ν/∂q^γ)
        residuals = []
        for gamma in range(n):
            total = backend.zero
            for alpha in range(n):
                if not backend.is_zero(a[alpha][gamma]):
                    total = total + a[alpha][gamma] * x.qdd[alpha]
            for alpha in range(n):
                for beta in range(alpha, n):
                    symbol = christoffel[alpha][beta][gamma]
                    if not backend.is_zero(symbol):
                        rates = x.qd[alpha] * x.qd[beta]
                        total = total + (symbol * rates if alpha == beta else symbol * (2 * rates))
            total = total - Q[gamma] - x.tau[gamma]
            if gamma in friction:
                total = total + friction[gamma]
            residuals.append(total - reaction[gamma] if f else total)

        intermediates = {"T_alpha(i)": T, "Omega_alpha(i)": Omega, "b_alpha(i)": b, "a": a, "da/dq": da,
                         "Pi": Pi, "dPi/dq": dPi_dq}
        if f:
            intermediates.update({"f": f, "df/dq": df_dq, "lambda df/dq": reaction})
        intermediates.update(joint_dynamics_intermediates(rotors, friction))
        if R is not None:
            intermediates["R"] = R
        return Formed(
            method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
            metric_tensor=a, christoffel=christoffel, generalized_forces=Q, intermediates=intermediates,
        )

    def steps(self, formed: Formed) -> list[Step]:
        """The velocity coefficients, the metric tensor (10.8), its derivatives, the Christoffel symbols (8.20) and
        the generalized forces from the potential; for a cut chain, ``f^ν`` and ``λ_ν ∂f^ν/∂q^γ`` (10.40)."""
        it, n = formed.intermediates, formed.robot.dof
        T, Omega, da = it["T_alpha(i)"], it["Omega_alpha(i)"], it["da/dq"]
        pairs = [(i, a) for i in range(n) for a in range(n)]
        steps = [
            Step("Velocity coefficients", "(10.1), (10.2)",
                 "T_α(i) = ∂r_i/∂q^α of the centres of mass and Ω_α(i) = e_α of the bodies.",
                 [Quantity(f"T_{a + 1}({i + 1})", rf"\vec T_{{{a + 1}({i + 1})}}", vector(T[i][a]))
                  for i, a in pairs if nonzero(T[i][a])]
                 + [Quantity(f"Ω_{a + 1}({i + 1})", rf"\vec\Omega_{{{a + 1}({i + 1})}}", vector(Omega[i][a]))
                    for i, a in pairs if nonzero(Omega[i][a])]),
            Step("Metric tensor", "(10.8)", "a_αγ = Σ_i ( m_i T_α(i)·T_γ(i) + Ω_α(i)·J_Ci Ω_γ(i) ).",
                 [Quantity("a", "a", matrix(formed.metric_tensor))]),
            Step("Derivatives of the metric tensor", "(8.20)",
                 "∂a_αβ/∂q^γ, one matrix per coordinate γ (zero where q^γ moves every body both joints carry "
                 "rigidly).",
                 [Quantity(f"∂a/∂q_{g + 1}", rf"\frac{{\partial a}}{{\partial q_{{{g + 1}}}}}",
                           matrix(n, n, lambda al, be, g=g: da[al][be][g])) for g in range(n)]),
            Step("Christoffel symbols of the first kind", "(8.20)",
                 "Γ_αβ,γ = ½ ( ∂a_αγ/∂q^β + ∂a_βγ/∂q^α − ∂a_αβ/∂q^γ ), one matrix [Γ_αβ,γ]_αβ per γ.",
                 [Quantity(f"[Γ_αβ,{g + 1}]", rf"\left[\Gamma_{{\alpha\beta,{g + 1}}}\right]",
                           matrix(n, n, lambda al, be, g=g: formed.christoffel[al][be][g])) for g in range(n)]),
            Step("Generalized forces", "(10.10)", "Π = −Σ_i m_i g·r_i and Q_γ = −∂Π/∂q^γ.",
                 [Quantity("Π", r"\Pi", it["Pi"]), Quantity("Q", "Q", matrix(formed.generalized_forces))]),
        ]
        steps += joint_dynamics_step(formed, "A rotor on joint γ adds the constant I_a to a_γγ (10.8), so no "
                                     "derivative of a changes; friction has no potential: Q^f_γ = −∂ℛ/∂q̇^γ − f_c sgn "
                                     "q̇^γ, with Rayleigh's ℛ = ½ Σ f_v (q̇^γ)²; D_γ = −Q^f_γ joins the left side.",
                                     "(10.8), (10.10)")
        if constrained(formed):
            steps.append(Step(
                "Constraint equations and the multiplier term", "(10.40)",
                f"Where {describe_cuts(formed.robot)}: f^ν(q) = 0 ({rows_text(formed.robot)}) from the bodies' frames, "
                "differentiated: the cut's generalized reaction is λ_ν ∂f^ν/∂q^γ.",
                per_coordinate(it["f"], "f^{}", r"f^{{{}}}")
                + per_coordinate(it["lambda df/dq"], "λ_ν ∂f^ν/∂q_{}",
                                 r"\lambda_\nu \frac{{\partial f^\nu}}{{\partial q_{{{}}}}}")))
        return steps
