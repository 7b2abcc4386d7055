"""Deliberately wrong derivation methods, for the tests of ``verify`` and of the registry.

Each wraps the Newton–Euler procedure (through the public contract only:
``Method()._form`` returns a :class:`~eombench.methods.base.Formed`) and breaks
it in one known place, so a test can say which entry must be reported.
"""

from __future__ import annotations

import dataclasses
import os
import time

from eombench.methods.base import FormationMethod, Formed
from eombench.methods.builtin.newton_euler import Method as NewtonEuler


def _at_rest(formed: Formed, expr):
    """``expr`` at ``q̇ = q̈ = τ = 0``."""
    x, backend = formed.coordinates, formed.backend
    return backend.substitute(expr, {s: backend.zero for s in [*x.qd, *x.qdd, *x.tau]})


class FlippedGravity(FormationMethod):
    """Newton–Euler with the sign of the gravity term of equation 0 flipped.

    ``E_0 − 2 E_0(q, 0, 0, 0)`` turns ``−Q_0`` into ``+Q_0`` and leaves ``a``
    and ``Γ`` alone: still form (10.9), every identity holds, only the
    comparison with another method or an engine can find it (in ``Q[0]``).
    """

    name = "flipped_gravity"
    title = "Newton–Euler with the gravity of equation 0 flipped (wrong on purpose)"
    equations = ("10.9",)

    def _form(self, robot, backend):
        formed = NewtonEuler()._form(robot, backend)
        E = list(formed.residuals)
        E[0] = E[0] - 2 * _at_rest(formed, E[0])
        return dataclasses.replace(formed, method=self.name, residuals=E)


class HeavierInOneEquation(FormationMethod):
    """Newton–Euler whose equation 0 is formed with the mass of the last body doubled.

    The other equations are right, so ``a`` is no longer symmetric and
    ``a[0,0]`` differs from every correct method.
    """

    name = "heavier_in_one_equation"
    title = "Newton–Euler with one body's mass doubled in equation 0 (wrong on purpose)"
    equations = ("10.9",)

    def _form(self, robot, backend):
        formed = NewtonEuler()._form(robot, backend)
        last = robot.joints[-1].child
        links = list(robot.links)
        links[last] = dataclasses.replace(links[last], mass=2 * links[last].mass)
        heavier = NewtonEuler()._form(dataclasses.replace(robot, links=tuple(links)), backend)
        E = [heavier.residuals[0], *formed.residuals[1:]]
        return dataclasses.replace(formed, method=self.name, residuals=E)


class NeverFinishes(FormationMethod):
    """A formation that runs away: ``verify`` must end it at its time limit."""

    name = "never_finishes"
    title = "Sleeps forever (a runaway formation)"

    def _form(self, robot, backend):
        while True:
            time.sleep(60)


class RaisesInFormation(FormationMethod):
    """A formation that fails with an exception."""

    name = "raises_in_formation"
    title = "Raises ValueError"

    def _form(self, robot, backend):
        raise ValueError("this procedure has no equation for a prismatic joint")


class DiesInFormation(FormationMethod):
    """A formation whose process dies without a word (as after a crash in native code)."""

    name = "dies_in_formation"
    title = "Ends its process"

    def _form(self, robot, backend):
        os._exit(3)


class NewtonEulerTwin(NewtonEuler):
    """A third-party plugin that takes a built-in method's name (the built-in must win)."""

    title = "An impostor of newton_euler"


class NoName(FormationMethod):
    """A plugin class that forgot its ``name``."""

    def _form(self, robot, backend):  # pragma: no cover - never formed
        raise AssertionError


NOT_A_METHOD = object()
"""An entry point may name this by mistake."""


class FlippedReaction(FormationMethod):
    """Newton–Euler with the multiplier term of equation 0 flipped (for constrained robots).

    ``E_0 + 2 λ·(∂E_0/∂λ)`` turns ``−λ_ν ∂f^ν/∂q^0`` into ``+λ_ν ∂f^ν/∂q^0``: still affine in λ with no
    λ·q̇ terms, and ``a``, ``Γ``, ``Q`` untouched — only the check of the multiplier terms against the
    harness's own ``∂f/∂q`` (10.40) can find it.
    """

    name = "flipped_reaction"
    title = "Newton–Euler with the cut's reaction flipped in equation 0 (deliberately wrong)"

    def _form(self, robot, backend):
        formed = NewtonEuler()._form(robot, backend)
        x = formed.coordinates
        E0 = formed.residuals[0]
        term = backend.zero
        for lam in x.lam:
            term = term + backend.diff(E0, lam) * lam
        residuals = [E0 - 2 * term] + list(formed.residuals[1:])
        return dataclasses.replace(formed, method=self.name, residuals=residuals)


class _JointDynamicsWrong(FormationMethod):
    """Newton–Euler whose residuals carry the joints' friction or armature wrongly, in one known way: the
    residuals of the rigid bodies (:meth:`Robot.rigid_bodies`) plus the rotors' ``I_a q̈^γ`` (unless
    :attr:`armature` is false) and each joint's friction ``D_γ`` as :meth:`_moved` puts it."""

    equations = ("10.9",)
    armature = True

    def _form(self, robot, backend):
        from eombench.methods.kinematics import joint_friction, rotor_inertias

        rigid = NewtonEuler()._form(robot.rigid_bodies(), backend)
        x = rigid.coordinates
        E = list(rigid.residuals)
        for gamma, inertia in (rotor_inertias(robot, backend) if self.armature else {}).items():
            E[gamma] = E[gamma] + inertia * x.qdd[gamma]
        for gamma, drag in joint_friction(robot, backend, x.qd).items():
            moved = self._moved(robot, gamma, drag)
            if moved is not None:
                E[moved[0]] = E[moved[0]] + moved[1]
        return dataclasses.replace(rigid, method=self.name, robot=robot, residuals=E)

    def _moved(self, robot, gamma: int, drag):
        """``(equation, term)`` of joint ``gamma``'s friction ``drag``, or ``None`` to leave it out."""
        return gamma, drag


class FrictionLeftOut(_JointDynamicsWrong):
    """The rotors' armature right, the joints' friction left out."""

    name = "friction_left_out"
    title = "Newton–Euler without the joints' friction (wrong on purpose)"

    def _moved(self, robot, gamma, drag):
        return None


class FrictionAgainst(_JointDynamicsWrong):
    """The joints' friction with the wrong sign (it drives the motion)."""

    name = "friction_against"
    title = "Newton–Euler with the joints' friction of the wrong sign (wrong on purpose)"

    def _moved(self, robot, gamma, drag):
        return gamma, -drag


class FrictionOnTheNextJoint(_JointDynamicsWrong):
    """Joint γ's friction put in the equation of coordinate γ + 1 (the last one's in the first)."""

    name = "friction_on_the_next_joint"
    title = "Newton–Euler with each joint's friction in the next equation (wrong on purpose)"

    def _moved(self, robot, gamma, drag):
        return (gamma + 1) % robot.dof, drag


class ArmatureLeftOut(_JointDynamicsWrong):
    """The joints' friction right, the rotors' armature left out: still form (10.9), only another method or an
    engine finds it (in ``a``)."""

    name = "armature_left_out"
    title = "Newton–Euler without the rotors' armature (wrong on purpose)"
    armature = False
