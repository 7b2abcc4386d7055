"""The Drake peer: ``MultibodyPlant`` on ``symbolic::Expression``, what a Drake user would pick.

``drake_symbolic`` reads the robot's exported URDF
(:func:`eombench.robots.export.to_urdf`, the model every engine and method sees)
with ``pydrake.multibody.parsing.Parser(plant).AddModelsFromString(text, "urdf")``
into a continuous ``MultibodyPlant(time_step=0.0)``, welds the URDF's root link to
the world (``plant.WeldFrames(plant.world_frame(), root.body_frame())``; a root link
named ``world`` is Drake's world body already and is not welded), sets the gravity
vector (``plant.mutable_gravity_field().set_gravity_vector(robot.gravity)``),
``Finalize()``\\s it — :func:`eombench.benchmarks.drake_plant.plant_from_urdf`, the
plant the Drake reference engine evaluates too —, converts it with ``ToSymbolic()``
and, in a context whose positions and velocities are ``pydrake.symbolic.Variable``\\s, forms

* ``M(q)`` — ``CalcMassMatrix`` (Drake's composite-body algorithm; the other API,
  ``CalcMassMatrixViaInverseDynamics``, is documented as slower);
* ``C(q, v) v`` — ``CalcBiasTerm``;
* ``τ_g(q)`` — ``CalcGravityGeneralizedForces``, with Drake's sign: its equations are
  ``M v̇ + C(q, v) v = τ_g(q) + τ``, so ``τ_g`` is on the right-hand side and eombench's
  gravity term is ``g = −τ_g``.

That is what is timed: from the URDF text to those Drake ``Expression``\\s (the URDF
is exported before the clock starts; the import of pydrake is timed apart).  Drake
gives no Christoffel symbols.

Conventions, checked by the float reduction against the methods: for revolute and
prismatic joints Drake's ``q`` is eombench's joint coordinate (the rotation about, or
translation along, the URDF axis in the joint frame) and ``v = q̇``.  Drake orders its
coordinates by its own tree; coordinate ``i`` of eombench is
``GetJointByName(robot.joints[i].name).position_start()`` (and ``velocity_start()``)
of Drake (:func:`eombench.benchmarks.drake_plant.coordinate_indices`).  A robot whose
joints do not each give Drake one position and one velocity is refused.

Outside the timed part the result is written as residuals
``E = M q̈ + C(q, q̇) q̇ − τ_g − τ`` (``E = M q̈ + h + g − τ`` with ``h = C q̇``,
``g = −τ_g``) on the sympy backend, in the symbols of
:mod:`eombench.methods.kinematics`.  Drake's expressions are graphs: a subexpression
that the algorithms reuse is one shared cell.  ``pydrake.symbolic.to_sympy`` walks
them as trees (``Expression.Unapply()`` on every path), which costs the tree size,
exponential in the chain length; :func:`to_sympy` here converts each shared cell once.
"""

from __future__ import annotations

import ctypes
import struct
import time
import warnings
from functools import lru_cache

import numpy as np
import sympy as sp

from eombench.methods.backends import get_backend
from eombench.methods.base import Formed
from eombench.methods.kinematics import coordinates
from eombench.robots.model import Robot

from ..drake_plant import coordinate_indices, plant_from_urdf, root_link, urdf_for_drake
from . import Peer

BACKEND = "drake"
RESIDUAL_BACKEND = "sympy"        # where the residuals are written for the check


# ---------------------------------------------------------------------------
# Drake Expression -> sympy, each shared cell once
# ---------------------------------------------------------------------------

_POINTER_OFFSET = object.__basicsize__
"""pybind11 keeps a wrapped C++ value behind a pointer right after the Python object header."""


def _cell_bits(e) -> int:
    """The 8 bytes of the C++ ``symbolic::Expression`` behind ``e``: Drake stores an
    expression as a NaN-boxed ``BoxedCell`` (the constant itself, or the tagged pointer
    to its shared, immutable cell), so two expressions with the same bits are the same
    cell.  Read through pybind11's instance layout; :func:`_cell_identity` checks it."""
    pointer = ctypes.c_void_p.from_address(id(e) + _POINTER_OFFSET).value
    return ctypes.c_uint64.from_address(pointer).value


@lru_cache(maxsize=1)
def _cell_identity():
    """:func:`_cell_bits` if it reads what Drake stores on this build, else ``None``:
    a constant must read as its IEEE bits, the same cell reached twice must read the same,
    and distinct cells differently."""
    from pydrake.symbolic import Expression, Variable

    try:
        if Expression.__basicsize__ < _POINTER_OFFSET + ctypes.sizeof(ctypes.c_void_p):
            return None
        if _cell_bits(Expression(2.5)) != struct.unpack("<Q", struct.pack("<d", 2.5))[0]:
            return None
        x, y = Variable("x"), Variable("y")
        e = x * y + x
        first, second = e.Unapply()[1][1:], e.Unapply()[1][1:]
        same = [_cell_bits(a) == _cell_bits(b) for a, b in zip(first, second)]
        if not all(same) or _cell_bits(first[0]) == _cell_bits(first[1]):
            return None
        if any((_cell_bits(a) >> 52) & 0x7FF != 0x7FF for a in first):     # a cell is boxed as a NaN
            return None
    except Exception:  # noqa: BLE001 - any surprise means: do not trust the layout
        return None
    return _cell_bits


def _number(value: float):
    value = float(value)
    return sp.Integer(int(value)) if value.is_integer() else sp.Float(value)


def to_sympy(expressions, variables: dict):
    """The Drake ``Expression``\\s as sympy expressions, each shared cell converted once.

    ``variables`` maps ``Variable.get_id()`` to the sympy symbol.  Only ``+``, ``*``,
    ``/``, powers, square roots, ``sin`` and ``cos`` are converted (what an expression
    graph of eombench holds; a rigid-body model of revolute and prismatic joints forms
    nothing else).  Iterative (no recursion limit).  If this build's cell identity
    cannot be read (:func:`_cell_identity`), ``pydrake.symbolic.to_sympy`` converts
    every path.
    """
    from pydrake.symbolic import Expression, ExpressionKind as K

    identity = _cell_identity()
    if identity is None:
        import pydrake.symbolic

        warnings.warn("cannot read the identity of Drake's expression cells on this build; converting "
                      "with pydrake.symbolic.to_sympy (a tree walk, exponential in the chain length)",
                      RuntimeWarning, stacklevel=2)
        return [pydrake.symbolic.to_sympy(e, memo=dict(variables)) for e in expressions]

    unary = {K.Sin: sp.sin, K.Cos: sp.cos, K.Sqrt: sp.sqrt}
    memo: dict[int, object] = {}
    expanded: dict[int, list] = {}
    alive: list = []             # every keyed Expression stays alive, so no address is reused

    def leaf(e, kind):
        if kind == K.Constant:
            return _number(e.Unapply()[1][0])
        if kind == K.Var:
            v = e.Unapply()[1][0]
            try:
                return variables[v.get_id()]
            except KeyError:
                raise ValueError(f"Drake variable {v.get_name()} is not one of the coordinates") from None
        return None

    def build(kind, args):
        if kind == K.Add:
            return sp.Add(*args)
        if kind == K.Mul:
            return sp.Mul(*args)
        if kind == K.Div:
            return sp.Mul(args[0], sp.Pow(args[1], -1))
        if kind == K.Pow:
            return sp.Pow(args[0], args[1])
        if kind in unary:
            return unary[kind](args[0])
        raise ValueError(f"cannot convert the Drake expression kind {kind} (eombench's graphs hold "
                         "+ - * /, powers, sin and cos)")

    def convert(a):
        if not isinstance(a, Expression):             # the float constant of an Add or a Mul
            return _number(a)
        kind = a.get_kind()
        value = leaf(a, kind)
        return value if value is not None else memo[identity(a)]

    out = []
    for root in expressions:
        if not isinstance(root, Expression):
            root = Expression(root)
        alive.append(root)
        stack = [root]
        while stack:
            e = stack[-1]
            kind = e.get_kind()
            if kind in (K.Constant, K.Var):
                stack.pop()
                continue
            key = identity(e)
            if key in memo:
                stack.pop()
                continue
            args = expanded.get(key)
            if args is None:                         # first visit: its arguments first
                args = e.Unapply()[1]
                expanded[key] = args
                alive.append((e, args))
                for a in args:
                    if isinstance(a, Expression) and a.get_kind() not in (K.Constant, K.Var) \
                            and identity(a) not in memo:
                        stack.append(a)
                continue
            memo[key] = build(kind, [convert(a) for a in args])
            del expanded[key]
            stack.pop()
        out.append(convert(root))
    return out


# ---------------------------------------------------------------------------
# The peer
# ---------------------------------------------------------------------------


class DrakeSymbolic(Peer):
    name = "drake_symbolic"
    title = "Drake MultibodyPlant<Expression>: CalcMassMatrix, CalcBiasTerm, CalcGravityGeneralizedForces (peer)"
    backends = (BACKEND,)
    terms = "M, h, g"
    modules = ("pydrake.multibody.plant", "pydrake.multibody.parsing", "pydrake.symbolic")
    install = "drake"

    def _peer_form(self, robot: Robot):
        import pydrake.multibody.parsing  # noqa: F401 - imported before the clock starts
        import pydrake.multibody.plant  # noqa: F401
        from pydrake.symbolic import Expression, Variable

        from eombench.robots.export import to_urdf

        root = root_link(robot)
        urdf = urdf_for_drake(to_urdf(robot), root)      # without the fixed root's mass, which Drake warns of
        start = time.perf_counter()
        plant = plant_from_urdf(urdf, root, self._gravity(robot))
        symbolic = plant.ToSymbolic()
        context = symbolic.CreateDefaultContext()
        q_index, v_index = coordinate_indices(robot, symbolic)
        n = robot.dof
        q, v = [None] * n, [None] * n
        for i in range(n):
            q[q_index[i]] = Variable(f"q{i + 1}")
            v[v_index[i]] = Variable(f"dq{i + 1}")
        symbolic.SetPositions(context, np.array([Expression(x) for x in q]))
        symbolic.SetVelocities(context, np.array([Expression(x) for x in v]))
        M = symbolic.CalcMassMatrix(context)
        Cv = symbolic.CalcBiasTerm(context)
        tau_g = symbolic.CalcGravityGeneralizedForces(context)
        seconds = time.perf_counter() - start
        return {"M": M, "Cv": Cv, "tau_g": tau_g, "q": q, "v": v, "q_index": q_index, "v_index": v_index}, seconds

    def _gravity(self, robot: Robot) -> np.ndarray:
        return np.array([float(c) for c in robot.gravity])

    def _residuals(self, robot: Robot, result) -> Formed:
        from sympy.core.parameters import distribute

        backend = get_backend(RESIDUAL_BACKEND)
        n = robot.dof
        x = coordinates(backend, n)
        qi, vi = result["q_index"], result["v_index"]
        variables = {}
        for i in range(n):
            variables[result["q"][qi[i]].get_id()] = x.q[i]
            variables[result["v"][vi[i]].get_id()] = x.qd[i]
        M, Cv, tau_g = result["M"], result["Cv"], result["tau_g"]
        drake = [M[vi[r], vi[c]] for r in range(n) for c in range(n)] + [Cv[vi[r]] for r in range(n)] \
            + [tau_g[vi[r]] for r in range(n)]
        start = time.perf_counter()
        with distribute(False):
            converted = to_sympy(drake, variables)
            mass = [converted[r * n:(r + 1) * n] for r in range(n)]
            bias = converted[n * n:n * n + n]
            gravity = [-t for t in converted[n * n + n:]]          # g = −τ_g (module docstring)
            E = [sp.Add(*(mass[r][c] * x.qdd[c] for c in range(n)), bias[r], gravity[r], -x.tau[r])
                 for r in range(n)]
        conversion = time.perf_counter() - start
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=E,
                      intermediates={"mass_matrix": mass, "bias": bias, "gravity": gravity,
                                     "conversion_seconds": conversion})


PEERS = [DrakeSymbolic]
