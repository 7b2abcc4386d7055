"""Lagrange's equations of the second kind, by symbolic differentiation of the energies.

The kinetic energy of the chain, from the velocity ``ṙ_i`` of each centre of
mass and the angular velocity ``ω_i = Σ_α Ω_α(i) q̇^α`` of each body
(``Ω_α(i)`` the unit axis ``e_α`` of a revolute joint ``α`` that moves body
``i``; ``J_Ci`` the central inertia in world axes),

.. math::

    T = \\frac12\\sum_i\\left(m_i\\,\\dot{\\vec r}_i\\cdot\\dot{\\vec r}_i
        + \\vec\\omega_i\\cdot J_{C_i}\\vec\\omega_i\\right)
      = \\frac12\\, a_{\\alpha\\beta}\\,\\dot q^\\alpha\\dot q^\\beta ,

and the potential of gravity ``Π = −Σ_i m_i g·r_i`` give the equations of
motion

.. math::

    E_\\gamma = \\frac{d}{dt}\\frac{\\partial T}{\\partial\\dot q^\\gamma}
        - \\frac{\\partial T}{\\partial q^\\gamma} + \\frac{\\partial \\Pi}{\\partial q^\\gamma}
        - \\tau_\\gamma = 0 , \\qquad \\gamma = 1, \\dots, n,

with the total time derivative along the motion,
``d/dt f(q, q̇) = Σ_α ∂f/∂q^α q̇^α + Σ_α ∂f/∂q̇^α q̈^α``.  Carried out, they
are form (10.9) with ``a_αγ`` of (10.8), the Christoffel symbols
``Γ_αβ,γ = ½(∂a_αγ/∂q^β + ∂a_βγ/∂q^α − ∂a_αβ/∂q^γ)`` (8.20) and
``Q_γ = −∂Π/∂q^γ``; but the method does not form ``a``, ``Γ``, ``Q``
itself: the harness reads them off the residuals.

Constraints (10.40).  For a robot whose tree coordinates are tied by
holonomic constraints ``f^ν(q) = 0`` (closed loops, coupled joints) the
Lagrangian gains the constraint equations with the multipliers ``λ_ν``,
``L* = T − Π + λ_ν f^ν``, whose derivative brings the cut's generalized
reaction ``λ_ν ∂f^ν/∂q^γ`` into the same residuals:

.. math::

    E_\\gamma = \\frac{d}{dt}\\frac{\\partial T}{\\partial\\dot q^\\gamma}
        - \\frac{\\partial T}{\\partial q^\\gamma} + \\frac{\\partial \\Pi}{\\partial q^\\gamma}
        - \\tau_\\gamma - \\frac{\\partial (\\lambda_\\nu f^\\nu)}{\\partial q^\\gamma} .

The method writes ``f`` from its own kinematics: the world positions of the
two points of a loop closure, the relative rotation of a weld's frames, the
coordinates of a coupling.

Rotors and joint friction.  A rotor on joint ``γ`` (armature ``I_a``) adds its kinetic energy
``½ I_a (q̇^γ)²`` to ``T``.  Friction has no potential: the viscous part enters through Rayleigh's dissipation
function ``ℛ = ½ Σ_γ f_v (q̇^γ)²`` (:func:`~eombench.methods.kinematics.dissipation_forces`), differentiated
like ``T``, and the dry part as its generalized force ``f_c sgn q̇^γ`` (the derivative of ``f_c |q̇^γ|``, written
out: the backends differentiate no absolute value), so that

.. math::

    E_\\gamma = \\frac{d}{dt}\\frac{\\partial T}{\\partial\\dot q^\\gamma}
        - \\frac{\\partial T}{\\partial q^\\gamma} + \\frac{\\partial \\Pi}{\\partial q^\\gamma}
        + \\frac{\\partial \\mathcal R}{\\partial\\dot q^\\gamma} + f_c \\operatorname{sgn}\\dot q^\\gamma
        - \\tau_\\gamma .

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> sorted(formed.intermediates)[:2]
['Pi', 'T']

References
----------
M. Lazarević, *Mehanika robota*, predavanja, handout 10 (form (10.9), its
coefficients (10.6), (10.8), (10.10)) and chapter 8 ((8.7), (8.20)).
B. Siciliano, L. Sciavicco, L. Villani, G. Oriolo, *Robotics: Modelling,
Planning and Control*, Springer 2009, §7.1 (Lagrange formulation).
"""

from __future__ import annotations

from eombench.methods.algebra import Backend, Vec
from eombench.methods.base import FormationMethod, Formed
from eombench.methods.kinematics import (
    angular_velocity,
    angular_velocity_coefficients,
    constraint_equations,
    coordinates,
    dissipation_forces,
    forward_kinematics,
    gravity,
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
    rows_text,
)
from eombench.robots.model import Robot


class Method(FormationMethod):
    name = "lagrange"
    title = "Lagrange's equations of the second kind (kinetic and potential energy)"
    equations = ("8.7", "10.9", "10.40")
    handout_order = 3

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        n = robot.dof
        x = coordinates(backend, n, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        zero = Vec((backend.zero,) * 3)
        g = gravity(robot, backend)
        half = backend.constant(1) / 2

        Omega = angular_velocity_coefficients(robot, bodies)   # the Ω_α(i) ≠ 0
        r_dot, omega = [], []
        T = backend.zero                                        # kinetic energy
        Pi = backend.zero                                       # potential energy of gravity
        for i, body in enumerate(bodies):
            v = body.com.map(lambda e: backend.time_derivative(e, x.q, x.qd))   # ṙ_i
            w = angular_velocity(Omega[i], x.qd, zero)        # ω_i = Σ Ω_α(i) q̇^α
            T = T + half * (body.mass * v.dot(v) + w.dot(body.inertia @ w))
            Pi = Pi - body.mass * g.dot(body.com)
            r_dot.append(v)
            omega.append(w)
        rotors = rotor_inertias(robot, backend)
        for gamma, inertia in rotors.items():                # a rotor's kinetic energy ½ I_a (q̇^γ)²
            T = T + half * inertia * x.qd[gamma] * x.qd[gamma]

        dT_dqd = [backend.diff(T, x.qd[gamma]) for gamma in range(n)]                        # ∂T/∂q̇^γ
        ddt_dT_dqd = [backend.time_derivative(p, x.q, x.qd, x.qdd) for p in dT_dqd]         # d/dt ∂T/∂q̇^γ
        dT_dq = [backend.diff(T, x.q[gamma]) for gamma in range(n)]                          # ∂T/∂q^γ
        dPi_dq = [backend.diff(Pi, x.q[gamma]) for gamma in range(n)]                        # ∂Π/∂q^γ = −Q_γ

        # (10.40) λ_ν f^ν in the Lagrangian: its derivative is the cut's generalized reaction
        f = constraint_equations(robot, backend, bodies, x.q)
        lam_f = backend.zero
        for lam, f_nu in zip(x.lam, f):
            lam_f = lam_f + lam * f_nu
        reaction = [backend.diff(lam_f, x.q[gamma]) if f else backend.zero for gamma in range(n)]   # λ_ν ∂f^ν/∂q^γ

        # friction: ∂ℛ/∂q̇^γ of Rayleigh's dissipation function (viscous), and f_c sgn q̇^γ (dry)
        R, friction = dissipation_forces(robot, backend, x.qd)
        residuals = [ddt_dT_dqd[gamma] - dT_dq[gamma] + dPi_dq[gamma] - x.tau[gamma] - reaction[gamma]
                     for gamma in range(n)]
        for gamma, drag in friction.items():
            residuals[gamma] = residuals[gamma] + drag

        intermediates = {"r_dot(i)": r_dot, "omega(i)": omega, "T": T, "Pi": Pi, "dT_dqd": dT_dqd,
                         "d/dt dT_dqd": ddt_dT_dqd, "dT_dq": dT_dq, "dPi_dq": dPi_dq}
        if f:
            intermediates.update({"f": f, "lambda f": lam_f, "d(lambda f)/dq": reaction})
        intermediates.update(joint_dynamics_intermediates(rotors, friction))
        if R is not None:
            intermediates["R"] = R
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
                      intermediates=intermediates)

    def steps(self, formed: Formed) -> list[Step]:
        """``ṙ_i`` and ``ω_i``, the energies ``T`` and ``Π``, the derivatives of Lagrange's equations; for a cut
        chain, ``f^ν`` and the derivative of ``λ_ν f^ν`` (10.40)."""
        it, n = formed.intermediates, formed.robot.dof
        steps = [
            Step("Velocities", "", "ṙ_i of the centres of mass and ω_i of the bodies.",
                 per_body(it["r_dot(i)"], "ṙ_{}", r"\dot{{\vec r}}_{{{}}}")
                 + per_body(it["omega(i)"], "ω_{}", r"\vec\omega_{{{}}}")),
            Step("Kinetic and potential energy", "",
                 "T = ½ Σ_i ( m_i ṙ_i·ṙ_i + ω_i·J_Ci ω_i ) = ½ a_αβ q̇^α q̇^β and Π = −Σ_i m_i g·r_i.",
                 [Quantity("T", "T", it["T"]), Quantity("Π", r"\Pi", it["Pi"])]),
            Step("Derivatives of T", "", "∂T/∂q̇^γ, its time derivative d/dt ∂T/∂q̇^γ, and ∂T/∂q^γ.",
                 per_coordinate(it["dT_dqd"], "∂T/∂q̇_{}", r"\frac{{\partial T}}{{\partial \dot q_{{{}}}}}")
                 + per_coordinate(it["d/dt dT_dqd"], "d/dt ∂T/∂q̇_{}",
                                  r"\frac{{d}}{{dt}}\frac{{\partial T}}{{\partial \dot q_{{{}}}}}")
                 + per_coordinate(it["dT_dq"], "∂T/∂q_{}", r"\frac{{\partial T}}{{\partial q_{{{}}}}}")),
            Step("Generalized forces of gravity", "(8.38)", "Q_γ = −∂Π/∂q^γ.",
                 per_coordinate(it["dPi_dq"], "∂Π/∂q_{}", r"\frac{{\partial \Pi}}{{\partial q_{{{}}}}}")),
        ]
        steps += joint_dynamics_step(formed, "A rotor on joint γ adds ½ I_a (q̇^γ)² to T; friction has no "
                                     "potential: Rayleigh's dissipation function ℛ = ½ Σ f_v (q̇^γ)² gives ∂ℛ/∂q̇^γ = "
                                     "f_v q̇^γ and the dry part f_c sgn q̇^γ (the derivative of f_c |q̇^γ|); the sum "
                                     "D_γ joins the left side.", "(8.7), (10.10)")
        if not constrained(formed):
            return steps + [Step("Lagrange's equations of the second kind", "→ (8.7)",
                                 "d/dt ∂T/∂q̇^γ − ∂T/∂q^γ + ∂Π/∂q^γ = τ_γ, which is the form (8.7) = (10.9).", [])]
        multiplier = Step(
            "Constraint equations and the multiplier term", "(10.40)",
            f"Where {describe_cuts(formed.robot)}: the constraint equations f^ν(q) = 0 ({rows_text(formed.robot)}) "
            "from the method's own kinematics; the Lagrangian gains λ_ν f^ν, L* = T − Π + λ_ν f^ν, and its "
            "derivative ∂(λ_ν f^ν)/∂q^γ = λ_ν ∂f^ν/∂q^γ is the cut's generalized reaction.",
            per_coordinate(it["f"], "f^{}", r"f^{{{}}}")
            + [Quantity("λ_ν f^ν", r"\lambda_\nu f^\nu", it["lambda f"])]
            + per_coordinate(it["d(lambda f)/dq"][:n], "∂(λ_ν f^ν)/∂q_{}",
                             r"\frac{{\partial (\lambda_\nu f^\nu)}}{{\partial q_{{{}}}}}"))
        return steps + [multiplier, Step(
            "Lagrange's equations of the second kind, with multipliers", "→ (10.40)",
            "d/dt ∂T/∂q̇^γ − ∂T/∂q^γ + ∂Π/∂q^γ = τ_γ + ∂(λ_ν f^ν)/∂q^γ, which is the form (10.40).", [])]
