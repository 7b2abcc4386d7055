"""The bodies' inertial parameters: the standard parameters ``π`` of the regressor, and a robot that carries them as
symbols.

Every term of (10.9) is linear in each body's ten inertial parameters taken about the body frame's origin ``O_i``
(THEORY.md, "Linear in the inertial parameters"), in Pinocchio's order (``Inertia.toDynamicParameters``):

.. math::

    \\pi_i = (m,\\ m c_x,\\ m c_y,\\ m c_z,\\ I_{xx},\\ I_{xy},\\ I_{yy},\\ I_{xz},\\ I_{yz},\\ I_{zz}),
    \\qquad I = J_C + m\\,[c]_\\times [c]_\\times^T = J_C + m (|c|^2 \\mathbb 1 - c c^T),

with ``c`` the centre of mass ``C_i`` in the body's axes and ``J_C`` the inertia about it (the handout's ``J_Ci``,
body axes); ``I_xy`` is the entry ``(x, y)`` of the tensor ``I`` (not its negative, the product of inertia).
``τ = Y(q, q̇, q̈) π`` with ``π = (π_1, …, π_N)``: the regressor ``Y = ∂τ/∂π`` (``n × 10 N``).

The methods keep their own formulas, written (as the handout writes them) in ``m``, ``c`` and ``J_C``:
:func:`with_inertial_symbols` gives each body symbols for those (``m_k``, ``c_kx, c_ky, c_kz``, ``J_kxx … J_kzz``,
``k`` the body's number from 1), the geometry numeric.  What a method forms is then linear in
``π(m, c, J_C) = (m, m c, J_C + m [c]ₓ[c]ₓᵀ)`` — ``τ = Y_m m + Y_h m c + Y_I (J_C + m [c]ₓ[c]ₓᵀ)`` with ``Y``
free of the parameters — so ``Y`` is read off exactly, without any ``1/m``:

* ``Y_I = ∂τ/∂J_C`` (the term ``m [c]ₓ[c]ₓᵀ`` does not hold ``J_C``);
* ``Y_h = ∂τ/∂c`` at ``c = 0``, ``m = 1`` (the derivative of ``m [c]ₓ[c]ₓᵀ``, quadratic in ``c``, vanishes there);
* ``Y_m = ∂τ/∂m`` at ``c = 0``.

Which bodies carry parameters: every moving body with mass.  A massless link — the five links between a free
joint's six coordinates (:mod:`~eombench.robots.floating`), the links between the joints of one MJCF body, a URDF
link without ``<inertial>`` that carries a joint — is a frame between joints, exactly massless by the model
(:func:`~eombench.robots.model.validate` allows nothing else of a moving link without mass), and has no
parameters: its zeros are the model's, not unknowns.  The base of a fixed robot does not move.

The joints' own parameters (:class:`~eombench.robots.model.Joint`: armature, damping, friction) are linear in
(10.9) too — the armature ``I_a`` on ``a_γγ``, viscous ``f_v`` and dry ``f_c`` friction in ``Q_γ`` — and have their
columns after the bodies', as SymPyBotics and OpenSYMORO have them: ``Ia_γ`` with column ``q̈^γ``, ``fv_γ`` with
``q̇^γ``, ``fc_γ`` with ``sgn q̇^γ``, all on row ``γ`` (:data:`JOINT_PARAMETERS`), one block per joint that carries
any of them in the file, with a column for each kind it carries.  A robot whose joints carry none has the bodies'
columns alone (the rigid robots of the catalogue: ``Y`` is Pinocchio's ``computeJointTorqueRegressor``).  To
identify a joint's friction the file leaves out, give the joint a value (any nonzero one): the column is there,
its value the file's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import sympy as sp

from eombench.notation import index
from eombench.robots.model import Link, Robot, validate

PARAMETERS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
"""The ten standard parameters of a body, in Pinocchio's order (``Inertia.toDynamicParameters``)."""

TENSOR_ENTRIES = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
"""The entries ``(row, column)`` of a symmetric tensor in the order of :data:`PARAMETERS`' last six."""

AXES = "xyz"

JOINT_PARAMETERS = (("Ia", "armature"), ("fv", "damping"), ("fc", "friction"))
"""A joint's parameters in the regressor, in this order: the name's head and the :class:`~eombench.robots.model.Joint`
field — armature ``I_a`` (column ``q̈^γ``), viscous friction ``f_v`` (``q̇^γ``), dry friction ``f_c`` (``sgn q̇^γ``)."""


def parameter_name(kind: int, body: int) -> str:
    """The name of standard parameter ``kind`` (0..9, :data:`PARAMETERS`) of the 0-based ``body``, numbered from 1 as
    the handout numbers bodies: ``m_1``, ``mc_1x``, ``I_1xy`` (``I`` about the body's origin ``O_1``)."""
    k = index(body)
    if kind == 0:
        return f"m_{k}"
    if kind < 4:
        return f"mc_{k}{AXES[kind - 1]}"
    r, c = TENSOR_ENTRIES[kind - 4]
    return f"I_{k}{AXES[r]}{AXES[c]}"


def parameter_latex(kind: int, body: int) -> str:
    """:func:`parameter_name` in LaTeX: ``m_{1}``, ``mc_{1x}``, ``I_{1xy}``."""
    name = parameter_name(kind, body)
    head, _, tail = name.partition("_")
    return f"{head}_{{{tail}}}"


@dataclass(frozen=True)
class BodySymbols:
    """The symbols of body ``body`` (0-based) that the methods form on: its mass ``m``, its centre of mass ``c``
    (body axes) and its inertia ``J`` about the centre (the :data:`TENSOR_ENTRIES`, body axes)."""

    body: int
    m: sp.Symbol
    c: tuple[sp.Symbol, ...]
    J: tuple[sp.Symbol, ...]

    @classmethod
    def of(cls, body: int) -> BodySymbols:
        k = index(body)
        return cls(body, sp.Symbol(f"m_{k}", real=True), tuple(sp.Symbol(f"c_{k}{a}", real=True) for a in AXES),
                   tuple(sp.Symbol(f"J_{k}{AXES[r]}{AXES[c]}", real=True) for r, c in TENSOR_ENTRIES))

    @property
    def all(self) -> tuple[sp.Symbol, ...]:
        return (self.m, *self.c, *self.J)

    def tensor(self) -> tuple[tuple[sp.Symbol, ...], ...]:
        """``J`` as the symmetric 3×3 tensor of the model."""
        at = {}
        for (r, c), s in zip(TENSOR_ENTRIES, self.J):
            at[r, c] = at[c, r] = s
        return tuple(tuple(at[r, c] for c in range(3)) for r in range(3))


def standard_parameters(mass, com, inertia) -> tuple:
    """``π = (m, m c, J_C + m [c]ₓ[c]ₓᵀ)`` of one body in :data:`PARAMETERS`' order, for any scalars with ``+``, ``-``,
    ``*`` (floats, rationals, sympy, a backend's): ``mass``, ``com`` (3) and ``inertia`` (3×3, about the centre)."""
    m = mass
    cx, cy, cz = com
    J = inertia
    mcx, mcy, mcz = m * cx, m * cy, m * cz
    return (m, mcx, mcy, mcz,
            J[0][0] + (mcy * cy + mcz * cz), J[0][1] - mcx * cy, J[1][1] + (mcx * cx + mcz * cz),
            J[0][2] - mcx * cz, J[1][2] - mcy * cz, J[2][2] + (mcx * cx + mcy * cy))


def massless(link: Link) -> bool:
    """A link of exactly zero mass and inertia (a frame between joints: no parameters)."""
    return link.mass == 0 and all(x == 0 for row in link.inertia for x in row)


def parameter_bodies(robot: Robot) -> tuple[int, ...]:
    """The 0-based bodies that carry inertial parameters, in the robot's order: every moving body but the massless
    ones (the module docstring)."""
    return tuple(i for i in range(robot.dof) if not massless(robot.body_link(i)))


@dataclass(frozen=True)
class ParameterBlock:
    """The parameters of one body (``kind`` ``"body"``, ten in :data:`PARAMETERS`' order) or of one joint (``kind``
    ``"joint"``: those of :data:`JOINT_PARAMETERS` it carries, ``fields`` their Joint fields): its 0-based index and
    their names (:func:`parameter_name`, :func:`joint_parameter_name`)."""

    kind: str
    index: int
    names: tuple[str, ...]
    fields: tuple[str, ...] = ()


def joint_parameter_name(head: str, joint: int) -> str:
    """``Ia_1``, ``fv_2``, ``fc_3``: parameter ``head`` (:data:`JOINT_PARAMETERS`) of the 0-based ``joint``, from 1."""
    return f"{head}_{index(joint)}"


def joint_symbol(head: str, joint: int) -> sp.Symbol:
    """The symbol of a joint's parameter on the robot of :func:`with_inertial_symbols` (its name's)."""
    return sp.Symbol(joint_parameter_name(head, joint), real=True)


def joint_column(field: str, qd, qdd, sign):
    """The coefficient of a joint's parameter ``field`` (a :data:`JOINT_PARAMETERS` field) in its own row ``γ`` of
    ``Y``, for any scalars ``q̇^γ``, ``q̈^γ`` and their ``sign``: ``q̈^γ`` (armature), ``q̇^γ`` (damping),
    ``sgn q̇^γ`` (friction)."""
    if field == "armature":
        return qdd
    return qd if field == "damping" else sign(qd)


def joint_blocks(robot: Robot) -> tuple[ParameterBlock, ...]:
    """One block per joint that carries armature, damping or friction (nonzero: a number, or a symbol of a
    parametric robot), with the kinds it carries in :data:`JOINT_PARAMETERS`' order."""
    out = []
    for k, joint in enumerate(robot.joints):
        kinds = [(head, name) for head, name in JOINT_PARAMETERS if getattr(joint, name) != 0]
        if kinds:
            out.append(ParameterBlock("joint", k, tuple(joint_parameter_name(h, k) for h, _ in kinds),
                                      tuple(name for _, name in kinds)))
    return tuple(out)


@dataclass(frozen=True)
class InertialParameters:
    """The standard parameters ``π`` of a robot: which bodies carry them, their names, the file's values, and the
    robot with its bodies' ``m``, ``c``, ``J_C`` as symbols (:func:`with_inertial_symbols`)."""

    robot: Robot
    """The robot with numbers, as read."""
    blocks: tuple[ParameterBlock, ...]

    @property
    def bodies(self) -> tuple[int, ...]:
        return tuple(b.index for b in self.blocks if b.kind == "body")

    @property
    def joints(self) -> tuple[ParameterBlock, ...]:
        """The joints' blocks (:func:`joint_blocks`), after the bodies'."""
        return tuple(b for b in self.blocks if b.kind == "joint")

    @property
    def names(self) -> tuple[str, ...]:
        """The name of every column of ``Y``, in order: ten per body, then the joints' (:func:`joint_blocks`)."""
        return tuple(name for b in self.blocks for name in b.names)

    @property
    def count(self) -> int:
        return len(self.names)

    @cached_property
    def values(self) -> np.ndarray:
        """``π`` of the file, float64."""
        return np.array([float(v) for v in self._values(self.robot)], dtype=float)

    def exact_values(self) -> list:
        """``π`` of the exactly rigid rational robot (:meth:`~eombench.robots.model.Robot.exact`), as sympy
        rationals."""
        return self._values(self.robot.exact())

    def _values(self, robot: Robot) -> list:
        out = []
        for i in self.bodies:
            link = robot.body_link(i)
            out += standard_parameters(link.mass, link.com, link.inertia)
        for block in self.joints:
            out += [getattr(robot.joints[block.index], name) for name in block.fields]
        return out

    def joint_columns(self, q, qd, qdd) -> np.ndarray:
        """The joints' columns of ``Y`` at one float state (``n × J``): ``q̈^γ``, ``q̇^γ``, ``sgn q̇^γ`` on row ``γ``
        — what a rigid-body regressor (Pinocchio's) lacks of ``τ = Y π`` for a robot whose joints carry them."""
        qd, qdd = np.asarray(qd, float), np.asarray(qdd, float)
        out = np.zeros((self.robot.dof, sum(len(b.fields) for b in self.joints)))
        j = 0
        for block in self.joints:
            for name in block.fields:
                out[block.index, j] = joint_column(name, qd[block.index], qdd[block.index], np.sign)
                j += 1
        return out

    @cached_property
    def symbolic(self) -> Robot:
        """The robot with symbols ``m_k``, ``c_kx…``, ``J_kxx…`` for its bodies' mass, centre of mass and central
        inertia, the file's numbers as their defaults (:attr:`~eombench.robots.model.Robot.parameters`)."""
        return with_inertial_symbols(self.robot)

    def symbols(self) -> list[BodySymbols]:
        return [BodySymbols.of(i) for i in self.bodies]


def inertial_parameters(robot: Robot) -> InertialParameters:
    """The standard parameters of ``robot`` (its numbers: a parametric robot at its defaults)."""
    numeric = robot.numeric() if robot.is_parametric else robot
    blocks = tuple(ParameterBlock("body", i, tuple(parameter_name(k, i) for k in range(len(PARAMETERS))))
                   for i in parameter_bodies(numeric))
    return InertialParameters(numeric, blocks + joint_blocks(numeric))


def carries_inertial_symbols(robot: Robot) -> bool:
    """Whether every body of ``robot`` with mass carries the symbols of :func:`with_inertial_symbols` (and one at
    least does), and every joint's armature, damping and friction that is not zero its symbol."""
    bodies = parameter_bodies(robot)
    if not bodies:
        return False
    for block in joint_blocks(robot):
        joint = robot.joints[block.index]
        if any(getattr(joint, name) != joint_symbol(head, block.index)
               for head, name in JOINT_PARAMETERS if name in block.fields):
            return False
    for i in bodies:
        link, symbols = robot.body_link(i), BodySymbols.of(i)
        if not (link.mass == symbols.m and tuple(link.com) == symbols.c and tuple(map(tuple, link.inertia))
                == symbols.tensor()):
            return False
    return True


def with_inertial_symbols(robot: Robot) -> Robot:
    """``robot`` with symbols for each body's mass ``m_k``, centre of mass ``c_kx, c_ky, c_kz`` and inertia about the
    centre ``J_kxx … J_kzz`` (body axes; ``k`` from 1), and for each joint's armature, damping and friction it
    carries ``Ia_k``, ``fv_k``, ``fc_k``, the file's numbers as the symbols' defaults; massless bodies
    and the geometry stay as they are (a parametric robot's geometry at its defaults).  A robot that carries them
    already is returned as it is."""
    if carries_inertial_symbols(robot):
        return robot
    numeric = robot.numeric() if robot.is_parametric else robot
    links = list(numeric.links)
    defaults: dict = {}
    for i in parameter_bodies(numeric):
        child = numeric.joints[i].child
        link, symbols = links[child], BodySymbols.of(i)
        defaults[symbols.m] = float(link.mass)
        defaults.update({s: float(v) for s, v in zip(symbols.c, link.com)})
        defaults.update({s: float(link.inertia[r][c]) for s, (r, c) in zip(symbols.J, TENSOR_ENTRIES)})
        links[child] = replace(link, mass=symbols.m, com=symbols.c, inertia=symbols.tensor())
    joints = list(numeric.joints)
    for block in joint_blocks(numeric):
        joint, changes = joints[block.index], {}
        for head, name in JOINT_PARAMETERS:
            if name in block.fields:
                defaults[joint_symbol(head, block.index)] = float(getattr(joint, name))
                changes[name] = joint_symbol(head, block.index)
        joints[block.index] = replace(joint, **changes)
    return validate(replace(numeric, links=tuple(links), joints=tuple(joints), parameters=defaults))


__all__ = ["JOINT_PARAMETERS", "PARAMETERS", "TENSOR_ENTRIES", "BodySymbols", "InertialParameters", "ParameterBlock",
           "carries_inertial_symbols", "inertial_parameters", "joint_blocks", "joint_column", "joint_parameter_name",
           "joint_symbol", "massless", "parameter_bodies", "parameter_latex", "parameter_name", "standard_parameters",
           "with_inertial_symbols"]
