"""The Drake peers: ``MultibodyPlant`` on ``symbolic::Expression``, as Drake's users form the dynamics.

``drake_symbolic`` reads the robot's exported URDF
(:func:`eombench.robots.export.to_urdf`, the model every engine and method sees)
with ``pydrake.multibody.parsing.Parser(plant).AddModelsFromString(text, "urdf")``
into a continuous ``MultibodyPlant(time_step=0.0)``, welds the URDF's root link to
the world (``plant.WeldFrames(plant.world_frame(), root.body_frame())``; a root link
named ``world`` is Drake's world body already and is not welded), sets the gravity
vector, ``Finalize()``\\s it — :func:`eombench.benchmarks.engines.drake_plant.plant_from_urdf`, the
plant the Drake reference engine evaluates too —, converts it with ``ToSymbolic()``
and, in a context whose positions and velocities are ``pydrake.symbolic.Variable``\\s, forms
by the route of Drake's own documentation of ``MultibodyPlant`` ("the equations of motion
``M(q) v̇ + C(q, v) v = τ_g(q) + τ_app``", with ``CalcInverseDynamics`` as the way to evaluate
their left side minus the applied forces):

* ``tau`` — ``CalcForceElementsContribution(context, forces)`` (gravity is a force element:
  ``UniformGravityFieldElement``) then ``CalcInverseDynamics(context, v̇, forces)``:
  ``τ = M v̇ + C v − τ_g``, one inward and one outward pass;
* ``mhg`` — ``M`` by ``CalcMassMatrix`` (Drake's composite-body algorithm; the other API,
  ``CalcMassMatrixViaInverseDynamics``, is documented as slower), ``h = C(q, v) v`` by
  ``CalcBiasTerm``, and ``g = −τ_g`` by the same two calls as ``tau`` in a context at rest
  (``v = 0``, ``v̇ = 0``): ``CalcInverseDynamics`` then returns ``−τ_g`` exactly.

``CalcGravityGeneralizedForces`` is what most users call for the gravity term (Russ Tedrake's
*Underactuated Robotics* builds its ``ManipulatorDynamics(plant, q, v)`` from
``CalcMassMatrixViaInverseDynamics``, ``CalcBiasTerm`` and ``CalcGravityGeneralizedForces``,
``underactuated/multibody.py``), but on ``Expression`` it is the trap of the API: measured with
Drake 1.51.1 on the KUKA iiwa it ran more than 100 s (332 s in the issue that found it) where the
inverse-dynamics route takes about a millisecond, while on the UR5 both take a millisecond.
Drake is reworking its gravity torques (drake#24521; drake PR #24571 adds a fast ``Jᵀ·F`` operator
and uses it for them, 2026), so the trap may close in a later version.  That route stands as a
second peer, ``drake_manipulator_dynamics`` (``mhg`` only), labelled as the common route and not in
the default selection: name it in ``--methods`` to see it.

That is what is timed: from the URDF text to those Drake ``Expression``\\s (the URDF
is exported before the clock starts; the import of pydrake is timed apart).  Drake
gives no Christoffel symbols, so it takes no ``canonical`` target.

Conventions, checked by the float reduction against the methods: for revolute and
prismatic joints Drake's ``q`` is eombench's joint coordinate (the rotation about, or
translation along, the URDF axis in the joint frame) and ``v = q̇``.  Drake orders its
coordinates by its own tree; coordinate ``i`` of eombench is
``GetJointByName(robot.joints[i].name).position_start()`` (and ``velocity_start()``)
of Drake (:func:`eombench.benchmarks.engines.drake_plant.coordinate_indices`).  A robot whose
joints do not each give Drake one position and one velocity is refused.

Outside the timed part the result is written on the sympy backend, in the symbols of
:mod:`eombench.methods.kinematics`: for ``tau`` the residuals ``E = τ − τ_drive``; for ``mhg``
``M``, ``h``, ``g`` (:class:`~eombench.methods.base.MHG`) and ``E = M q̈ + h + g − τ``.  Drake's
expressions are graphs: a subexpression that the algorithms reuse is one shared cell.
``pydrake.symbolic.to_sympy`` walks them as trees (``Expression.Unapply()`` on every path), which
costs the tree size, exponential in the chain length; :func:`to_sympy` here converts each shared
cell once.
"""

from __future__ import annotations

import ctypes
import struct
import time
import warnings
from functools import lru_cache

import numpy as np
import sympy as sp
from sympy.core.parameters import distribute

from eombench.benchmarks.engines.drake_plant import (
    coordinate_indices,
    drake_urdf,
    free_body_indices,
    plant_from_urdf,
    root_link,
)
from eombench.benchmarks.peers.base import Peer
from eombench.graph.dag import ADD, CONST, COS, MUL, POW, SIGN, SIN, SYM
from eombench.methods.backends import get_backend
from eombench.methods.base import MHG, Formed, mhg_residuals
from eombench.methods.kinematics import coordinates
from eombench.robots.floating import WORLD, velocity_map_entries
from eombench.robots.model import Robot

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
    # Drake is optional (the peers extra): its absence makes its rows unavailable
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


def to_drake(graph) -> list:
    """The outputs of an expression graph (:class:`~eombench.graph.dag.Graph`) as Drake ``Expression`` objects, each
    node built once (a sum or a product of ``n`` arguments by ``n − 1`` of Drake's operators): the floor of a Drake
    row (:mod:`eombench.benchmarks.runner.floor_cell`)."""
    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.symbolic import Expression, Variable, cos, if_then_else, pow, sin

    built: list = [None] * graph.size
    for k, (op, a, v) in enumerate(zip(graph.op, graph.args, graph.value)):
        if op == ADD or op == MUL:
            total = built[a[0]]
            for c in a[1:]:
                total = total + built[c] if op == ADD else total * built[c]
            built[k] = total
        elif op == SYM:
            built[k] = Expression(Variable(v))
        elif op == CONST:
            built[k] = Expression(float(v))
        elif op == POW:
            built[k] = pow(built[a[0]], float(v))
        elif op == SIN:
            built[k] = sin(built[a[0]])
        elif op == COS:
            built[k] = cos(built[a[0]])
        elif op == SIGN:                                      # Drake has no sign: sgn x = (x > 0) − (x < 0)
            x = built[a[0]]
            built[k] = if_then_else(x > 0, Expression(1.0), Expression(0.0)) - if_then_else(
                x < 0, Expression(1.0), Expression(0.0))
        else:  # pragma: no cover
            raise ValueError(f"unknown node type {op}")
    return [built[o] for o in graph.outputs]


def to_sympy(expressions, variables: dict):
    """The Drake ``Expression``\\s as sympy expressions, each shared cell converted once.

    ``variables`` maps ``Variable.get_id()`` to the sympy symbol.  Only ``+``, ``*``,
    ``/``, powers, square roots, ``sin`` and ``cos`` are converted (what an expression
    graph of eombench holds; a rigid-body model of revolute and prismatic joints forms
    nothing else).  Iterative (no recursion limit).  If this build's cell identity
    cannot be read (:func:`_cell_identity`), ``pydrake.symbolic.to_sympy`` converts
    every path.
    """
    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.symbolic import Expression

    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.symbolic import ExpressionKind as K

    identity = _cell_identity()
    if identity is None:
        import pydrake.symbolic  # Drake is optional (the peers extra): its absence makes its rows unavailable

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
    floating = True
    """A floating robot's trunk is joined to the world by Drake's ``RpyFloatingJoint`` (the roll-pitch-yaw
    positions are eombench's Z-Y-X angles; its velocities are ``(ω, v)`` in the world's axes), the joint Drake
    offers for Euler-angle coordinates; its terms are brought to the rates of the six coordinates through
    ``v = T q̇`` after the timed part."""

    name = "drake_symbolic"
    title = ("Drake MultibodyPlant<Expression>: CalcInverseDynamics with the force elements; "
             "CalcMassMatrix, CalcBiasTerm (peer)")
    backends = (BACKEND,)
    routes = {"mhg": "CalcMassMatrix, CalcBiasTerm; g = CalcInverseDynamics(at rest, CalcForceElementsContribution)",
              "tau": "CalcForceElementsContribution + CalcInverseDynamics(context, v̇, forces)"}
    modules = ("pydrake.multibody.plant", "pydrake.multibody.parsing", "pydrake.symbolic")
    install = "drake"

    def _peer_form(self, robot: Robot, target: str):
        import pydrake.multibody.parsing  # noqa: F401 - imported before the clock starts
        import pydrake.multibody.plant  # noqa: F401

        # Drake is optional (the peers extra): its absence makes its rows unavailable
        from pydrake.symbolic import Expression, Variable

        root = root_link(robot)
        urdf = drake_urdf(robot)          # without the fixed root's mass, which Drake warns of; a floating trunk
        n = robot.dof
        free = robot.base.coordinates if robot.floating else 0
        start = time.perf_counter()
        plant = plant_from_urdf(urdf, root, self._gravity(robot), weld=not robot.floating,
                                rpy_joint=robot.base.name if robot.floating else None)
        symbolic = plant.ToSymbolic()
        q_index, v_index = coordinate_indices(robot, symbolic)
        q, v, vd = [None] * n, [None] * n, [None] * n
        for i in range(free, n):
            q[q_index[i - free]] = Variable(f"q{i + 1}")
            v[v_index[i - free]] = Variable(f"dq{i + 1}")
            vd[v_index[i - free]] = Variable(f"ddq{i + 1}")
        if robot.floating:          # the RpyFloatingJoint's own (roll, pitch, yaw, x, y, z) and (ω, v)
            q_start, v_start, _ = free_body_indices(robot, symbolic)
            for k, label in enumerate(("roll", "pitch", "yaw", "x", "y", "z")):
                q[q_start + k] = Variable(f"free_{label}")
            for k, label in enumerate(("wx", "wy", "wz", "vx", "vy", "vz")):
                v[v_start + k], vd[v_start + k] = Variable(f"free_{label}"), Variable(f"free_d{label}")
            q_index, v_index = [q_start + k for k in (3, 4, 5, 2, 1, 0)] + q_index, \
                [v_start + k for k in (3, 4, 5, 0, 1, 2)] + v_index
        positions = np.array([Expression(x) for x in q])
        context = symbolic.CreateDefaultContext()
        symbolic.SetPositions(context, positions)
        symbolic.SetVelocities(context, np.array([Expression(x) for x in v]))
        result = {"q": q, "v": v, "vd": vd, "q_index": q_index, "v_index": v_index}
        result.update(self._terms(symbolic, context, positions, vd, target))
        seconds = time.perf_counter() - start
        return result, seconds

    def _terms(self, plant, context, positions, vd, target: str) -> dict:
        """The Drake calls of the route to ``target`` (module docstring)."""
        # Drake is optional (the peers extra): its absence makes its rows unavailable
        from pydrake.symbolic import Expression

        if target == "tau":
            return {"tau": _inverse_dynamics(plant, context, np.array([Expression(a) for a in vd]))}
        at_rest = plant.CreateDefaultContext()              # v = 0 (the default state), q symbolic
        plant.SetPositions(at_rest, positions)
        zero = np.array([Expression(0.0)] * plant.num_velocities())
        return {"M": plant.CalcMassMatrix(context), "h": plant.CalcBiasTerm(context),
                "g": _inverse_dynamics(plant, at_rest, zero)}

    def _gravity(self, robot: Robot) -> np.ndarray:
        return np.array([float(c) for c in robot.gravity])

    def _residuals(self, robot: Robot, result, target: str) -> Formed:
        backend = get_backend(RESIDUAL_BACKEND)
        n = robot.dof
        x = coordinates(backend, n)
        qi, vi = result["q_index"], result["v_index"]
        variables = {}
        for i in range(n):
            variables[result["q"][qi[i]].get_id()] = x.q[i]
            variables[result["v"][vi[i]].get_id()] = x.qd[i]
            variables[result["vd"][vi[i]].get_id()] = x.qdd[i]
        T = sp.eye(n)
        if robot.floating:
            # Drake's free-joint velocities v = T q̇ (ω and v in the world's axes, :func:`velocity_map_entries`) and
            # accelerations T q̈ + Ṫ q̇ in the six coordinates; its terms come back as Tᵀ τ, Tᵀ M T, Tᵀ (M Ṫ q̇ + h).
            free = robot.base.coordinates
            S, dS = velocity_map_entries(x.q[:free], x.qd[:free], linear=WORLD, angular=WORLD, cos=sp.cos, sin=sp.sin)
            T[:free, :free] = sp.Matrix(S)
            dT = sp.zeros(n, n)
            dT[:free, :free] = sp.Matrix(dS)
            v, a = T * sp.Matrix(x.qd), T * sp.Matrix(x.qdd) + dT * sp.Matrix(x.qd)
            for i in range(free):
                variables[result["v"][vi[i]].get_id()], variables[result["vd"][vi[i]].get_id()] = v[i], a[i]
        start = time.perf_counter()
        with distribute(False):
            if target == "tau" and robot.floating:
                tau = list(T.T * sp.Matrix(to_sympy([result["tau"][vi[r]] for r in range(n)], variables)))
                formed = Formed(method=self.name, robot=robot, backend=backend, coordinates=x,
                                residuals=[t - d for t, d in zip(tau, x.tau)], intermediates={"tau": tau})
            elif target == "tau":
                tau = to_sympy([result["tau"][vi[r]] for r in range(n)], variables)
                formed = Formed(method=self.name, robot=robot, backend=backend, coordinates=x,
                                residuals=[t - d for t, d in zip(tau, x.tau)], intermediates={"tau": tau})
            else:
                M, h, g = result["M"], result["h"], result["g"]
                drake = [M[vi[r], vi[c]] for r in range(n) for c in range(n)] + [h[vi[r]] for r in range(n)] \
                    + [g[vi[r]] for r in range(n)]
                converted = to_sympy(drake, variables)
                terms = MHG([converted[r * n:(r + 1) * n] for r in range(n)], converted[n * n:n * n + n],
                            converted[n * n + n:])
                if robot.floating:
                    M_d = sp.Matrix(terms.M)
                    M = T.T * M_d * T
                    h = T.T * (M_d * (dT * sp.Matrix(x.qd)) + sp.Matrix(terms.h))
                    terms = MHG(M.tolist(), list(h), list(T.T * sp.Matrix(terms.g)))
                formed = Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=None,
                                mhg=terms)
                formed.residuals = mhg_residuals(formed)          # (10.9) of the tool's M, h, g
        formed.intermediates["conversion_seconds"] = time.perf_counter() - start
        return formed


def _inverse_dynamics(plant, context, vd):
    """``CalcInverseDynamics(context, v̇, forces)`` with the plant's force elements (gravity) as ``forces``:
    ``M v̇ + C v − τ_g``."""
    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.multibody.tree import MultibodyForces_

    # Drake is optional (the peers extra): its absence makes its rows unavailable
    from pydrake.symbolic import Expression

    forces = MultibodyForces_[Expression](plant)
    plant.CalcForceElementsContribution(context, forces)
    return plant.CalcInverseDynamics(context, vd, forces)


class DrakeManipulatorDynamics(DrakeSymbolic):
    name = "drake_manipulator_dynamics"
    title = ("Drake MultibodyPlant<Expression> by the common route, Underactuated's ManipulatorDynamics: "
             "CalcMassMatrixViaInverseDynamics, CalcBiasTerm, CalcGravityGeneralizedForces (peer; slow trap, opt-in)")
    routes = {"mhg": "CalcMassMatrixViaInverseDynamics, CalcBiasTerm, g = −CalcGravityGeneralizedForces "
                     "(the common route; its gravity call is slow on Expression)"}
    default = False

    def _terms(self, plant, context, positions, vd, target: str) -> dict:
        return {"M": plant.CalcMassMatrixViaInverseDynamics(context), "h": plant.CalcBiasTerm(context),
                "g": np.array([-e for e in plant.CalcGravityGeneralizedForces(context)], dtype=object)}


PEERS = [DrakeSymbolic, DrakeManipulatorDynamics]
