"""What a method's explanation is made of: :class:`Step` and :class:`Quantity`, and the words for a robot's cuts.

A method declares its own derivation in :meth:`FormationMethod.steps
<eombench.methods.base.FormationMethod.steps>`: the steps in the handout's
order, each with its title, the handout's equation numbers, one sentence and the
quantities it shows, read off the method's :class:`~eombench.methods.base.Formed`
(formed on sympy, for a parametric robot: ``eombench explain`` and the teaching
page simplify and print them, whatever the method's name).  The helpers here are
the ones the built-in methods share: a quantity per body, the multiplier part of a
term, and the sentences that say where a closed chain is cut
(:func:`describe_cuts`) and what each multiplier ``λ_ν`` is
(:func:`describe_multipliers`).  Indices in labels are 1-based, as in the handout.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import sympy as sp

from eombench.robots.constraints import JointCoupling, LoopClosure, row_labels


@dataclass
class Quantity:
    """One named quantity: ``label`` for text, ``latex`` for formulas, ``value`` a sympy expression or Matrix."""

    label: str
    latex: str
    value: object


@dataclass
class Step:
    """One step of a derivation: ``equations`` are the handout's numbers, e.g. ``"(10.8)"``."""

    title: str
    equations: str
    text: str
    quantities: list[Quantity] = field(default_factory=list)


def vector(v) -> sp.Matrix:
    """A 3-vector of the formation (a backend ``Vec`` on sympy) as a sympy column."""
    return sp.Matrix([sp.sympify(c) for c in v])


def matrix(*args) -> sp.Matrix:
    """A matrix of the explanation, as ``sympy.Matrix`` takes it (rows, or ``n, m, f(i, j)``): a method's steps
    build their tables here, so the method file itself imports no computer-algebra system."""
    return sp.Matrix(*args)


def zero_vector() -> sp.Matrix:
    return sp.zeros(3, 1)


def nonzero(v) -> bool:
    return any(sp.sympify(c) != 0 for c in v)


def per_body(values, label: str, latex: str) -> list[Quantity]:
    """One quantity per body ``i`` (1-based in ``label`` and ``latex``, e.g. ``"ω_{}"``, ``r"\\vec\\omega_{{{}}}"``)."""
    return [Quantity(label.format(i + 1), latex.format(i + 1), vector(v)) for i, v in enumerate(values)]


def per_coordinate(values, label: str, latex: str) -> list[Quantity]:
    """One quantity per coordinate ``γ`` (1-based), e.g. ``τ_γ``."""
    return [Quantity(label.format(g + 1), latex.format(g + 1), v) for g, v in enumerate(values)]


def constrained(formed) -> bool:
    """Was ``formed`` formed with multipliers, i.e. in form (10.40)?"""
    return bool(formed.coordinates.lam)


def multiplier_part(value, lam):
    """The part of ``value`` (affine in ``λ``) that the multipliers bring: ``Σ_ν λ_ν ∂value/∂λ_ν``."""
    value = sp.sympify(value)
    return sp.Add(*[lam_nu * sp.diff(value, lam_nu) for lam_nu in lam])


def unique(label: str, used: set) -> str:
    """``label``, primed until it is not in ``used`` (two cuts on one body: ``F_c(2)``, ``F_c(2′)``)."""
    while label in used:
        label += "′"
    used.add(label)
    return label


JOINT_DYNAMICS_KEYS = ("I_a (γ)", "D (γ)")
"""The intermediates a method keeps of what the joints add (:func:`~eombench.methods.kinematics.rotor_inertias`,
:func:`~eombench.methods.kinematics.joint_friction`): ``{γ: I_a}`` and ``{γ: D_γ}``, each only where non-zero."""


def joint_dynamics_intermediates(rotors: dict, friction: dict) -> dict:
    """What a method keeps for its :func:`joint_dynamics_step` (nothing for a robot without either)."""
    return {key: value for key, value in zip(JOINT_DYNAMICS_KEYS, (rotors, friction)) if value}


def joint_dynamics_step(formed, text: str, equations: str = "(10.8), (10.10)") -> list[Step]:
    """The step that shows the rotors' ``I_a`` and the joints' friction ``D_γ = f_v q̇^γ + f_c sgn q̇^γ`` as the
    method took them (``text``: its own sentence of how), or no step for a robot without them."""
    rotors, friction = (formed.intermediates.get(key, {}) for key in JOINT_DYNAMICS_KEYS)
    if not rotors and not friction:
        return []
    quantities = ([Quantity(f"I_a{g + 1}", rf"I_{{a,{g + 1}}}", v) for g, v in sorted(rotors.items())]
                  + [Quantity(f"D_{g + 1}", rf"D_{{{g + 1}}}", v) for g, v in sorted(friction.items())])
    return [Step("Rotors and joint friction", equations, text, quantities)]


# ---------------------------------------------------------------------------
# Display symbols: q_1, q̇_1, q̈_1, τ_1, m_1 …
# ---------------------------------------------------------------------------

_COORDINATE = re.compile(r"^(ddq|dq|q|tau|lam)(\d+)$")
_INDEXED = re.compile(r"^([A-Za-z]+)(\d+)$")
_DISPLAY_PREFIX = {"q": "q", "dq": "qdot", "ddq": "qddot", "tau": "tau", "lam": "lambda"}


def display_name(name: str) -> str:
    m = _COORDINATE.match(name)
    if m:
        return f"{_DISPLAY_PREFIX[m.group(1)]}_{m.group(2)}"
    m = _INDEXED.match(name)
    return f"{m.group(1)}_{m.group(2)}" if m else name


def for_display(value):
    """``value`` with the coordinate and parameter symbols renamed for printing (``dq1`` → ``qdot_1``)."""
    value = sp.sympify(value)
    mapping = {s: sp.Symbol(display_name(s.name), real=True) for s in value.free_symbols}
    return value.xreplace(mapping)


# ---------------------------------------------------------------------------
# The cuts (10.40): where the chain is cut, and what the multipliers stand for
# ---------------------------------------------------------------------------


def link_name(robot, link: int) -> str:
    """Link ``link`` by the joint that moves it ("the coupler"), or "the fixed base"."""
    if link == 0:
        return "the fixed base"
    for j in robot.joints:
        if j.child == link:
            return f"the {j.name}"
    return f"link '{robot.links[link].name}'"


def _point(v) -> str:
    return "(" + ", ".join(sp.sstr(for_display(x)) for x in v) + ")"


def _possessive(name: str) -> str:
    return name + "'s"


def rows_text(robot) -> str:
    """The kept rows, numbered as the multipliers: ``ν = 1 (loop.x), ν = 2 (loop.z)``."""
    return ", ".join(f"ν = {k} ({label})" for k, label in enumerate(row_labels(robot), start=1))


def describe_cuts(robot) -> str:
    """One sentence per constraint: where the chain is cut (or which joints are coupled), and its rows."""

    out, nu = [], 0
    for c in robot.constraints:
        rows = [f"f^{nu + k + 1}" for k in range(len(c.rows))]
        names = ", ".join(f"{c.name}.{c.row_names[r]}" if c.row_names[r] else c.name for r in c.rows)
        nu += len(c.rows)
        if isinstance(c, JointCoupling):
            lead, follow = robot.joints[c.leader].name, robot.joints[c.joint].name
            out.append(f"the coupling '{c.name}' makes joint '{follow}' follow joint '{lead}' "
                       f"(q_{c.joint + 1} = p(q_{c.leader + 1}), row {names}: {', '.join(rows)})")
            continue
        one, two = link_name(robot, c.body1), link_name(robot, c.body2)
        what = "loop closure" if isinstance(c, LoopClosure) else "weld"
        other = ("the point " + _point(c.point2) + " of the world" if c.body2 == 0
                 else _possessive(two) + " point " + _point(c.point2))
        out.append(f"the {what} '{c.name}' holds {_possessive(one)} point P = {_point(c.point1)} on {other}"
                   f" (rows {names}: {', '.join(rows)} = 0)")
    return "; ".join(out)


def describe_multipliers(robot) -> list[dict]:
    """For each multiplier ``λ_ν`` (row label, in order): what it is, from the constraint data
    (:func:`eombench.methods.kinematics.cut_reactions`: a loop closure's ``λ`` is the force the cut
    applies to body 1 at its point, in world axes)."""

    out, nu = [], 0
    for c in robot.constraints:
        for r in c.rows:
            nu += 1
            label = f"{c.name}.{c.row_names[r]}" if c.row_names[r] else c.name
            if isinstance(c, JointCoupling):
                follow, lead = robot.joints[c.joint], robot.joints[c.leader]
                kind = "torque about its axis" if follow.is_revolute else "force along its axis"
                text = (f"the drive ({kind}) that the coupling adds across joint '{follow.name}' to hold "
                        f"q_{c.joint + 1} = p(q_{c.leader + 1}); joint '{lead.name}' gets −λ_{nu} p′(q_{c.leader + 1})")
            else:
                one, two = link_name(robot, c.body1), link_name(robot, c.body2)
                axis = c.row_names[r]
                where = ("at the cut point P, " + _possessive(one) + f" point {_point(c.point1)}"
                         if isinstance(c, LoopClosure) else "at the weld frame's origin P")
                if axis in ("x", "y", "z"):
                    text = (f"the {axis}-component (world axes) of the force that {two} exerts on {one} {where}; "
                            f"{one} exerts the opposite force on {two}")
                else:
                    text = (f"the {axis[1]}-component of the couple μ that {two} exerts on {one} across the weld "
                            f"(μ = F_1 Bᵀ λ in world axes, = F_1 λ where the weld is closed); {one} exerts −μ on {two}")
            out.append({"label": label, "symbol": f"λ_{nu}", "index": nu, "text": text})
    return out


__all__ = ["JOINT_DYNAMICS_KEYS", "Quantity", "Step", "constrained", "describe_cuts", "describe_multipliers",
           "display_name", "for_display", "joint_dynamics_intermediates", "joint_dynamics_step", "link_name", "matrix",
           "multiplier_part", "nonzero", "per_body", "per_coordinate", "rows_text", "unique", "vector", "zero_vector"]
