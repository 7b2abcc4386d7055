"""The CasADi peers: urdf2casadi and adam, the URDF-to-CasADi tools of the field.

Both read the robot's exported URDF (:func:`eombench.robots.export.to_urdf`, the
model every engine and method sees) and return ``casadi.Function`` objects built on
SX symbols; what is timed is the tool's work from the URDF text (written before the clock
starts) to those functions.
Evaluating them on eombench's own SX symbols and writing the residuals is not timed.

* ``urdf2casadi`` — ``URDFparser.get_inverse_dynamics_rnea(root, tip, gravity)``:
  Featherstone's recursive Newton–Euler, ``τ(q, q̇, q̈)``.  Residuals ``E = τ − τ_drive``.
* ``urdf2casadi_crba`` — ``get_inertia_matrix_crba``, ``get_coriolis_rnea`` and
  ``get_gravity_rnea``: ``M(q)`` by the composite-rigid-body algorithm, ``h = C(q, q̇) q̇``
  and ``g(q)`` by reduced Newton–Euler passes.  ``E = M q̈ + h + g − τ``.
  urdf2casadi's default ``func_opts`` ask casadi to compile every function just in
  time (``jit=True``); that is code generation, not formation, and is switched off
  here (``func_opts={}``), as for every other row.
* ``adam_casadi`` — adam-robotics' ``adam.casadi.KinDynComputations`` (its defaults,
  which include casadi's ``cse``): ``mass_matrix_fun``, ``bias_force_fun`` and
  ``gravity_term_fun``, floating-base quantities of size ``6 + n``; a fixed base is the
  base pose ``H = I`` and base velocity ``0``, and the joint rows and columns are taken
  (``M[6:, 6:]``, ``h[6:]``).  ``E = M q̈ + h − τ`` (adam's bias force ``h`` holds
  gravity; ``g`` is formed and timed too, as a user gets it).

urdf2casadi walks one chain from a root to a tip link; a branching robot is not
applicable.  adam takes trees.
"""

from __future__ import annotations

import time

import numpy as np

from eombench.methods.backends import get_backend
from eombench.methods.base import Formed
from eombench.methods.kinematics import coordinates
from eombench.robots.model import Robot

from . import Peer

BACKEND = "casadi"


def _urdf(robot: Robot) -> str:
    from eombench.robots.export import to_urdf

    return to_urdf(robot)


def _root_and_tip(robot: Robot) -> tuple[str, str]:
    """The URDF's root link and the link moved by the last joint of a serial robot."""
    root = robot.links[robot.joints[0].parent].name
    return root, robot.links[robot.joints[-1].child].name


def _symbols(robot: Robot):
    backend = get_backend(BACKEND)
    return backend, coordinates(backend, robot.dof)


def _column(ca, entries) -> "object":
    return ca.vertcat(*entries)


class _CasadiPeer(Peer):
    backends = (BACKEND,)

    def _formed(self, robot: Robot, backend, x, residuals, **intermediates) -> Formed:
        ca = backend._ca
        E = [ca.SX(residuals[g]) for g in range(robot.dof)]
        return Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=E,
                      intermediates=intermediates)


class Urdf2casadiRNEA(_CasadiPeer):
    name = "urdf2casadi"
    title = "urdf2casadi recursive Newton–Euler τ(q, q̇, q̈) (peer; CasADi SX)"
    terms = "τ"
    modules = ("urdf2casadi.urdfparser",)
    install = "urdf2casadi"

    def applicable(self, robot: Robot) -> str | None:
        if (reason := super().applicable(robot)) is not None:
            return reason
        if not robot.is_serial:
            return "urdf2casadi forms one chain from a root to a tip link; this robot branches"
        return None

    def _parser(self, urdf: str):
        from urdf2casadi.urdfparser import URDFparser

        parser = URDFparser(func_opts={})            # no just-in-time compilation (module docstring)
        parser.from_string(urdf)
        return parser

    def _peer_form(self, robot: Robot):
        urdf = _urdf(robot)                          # the model, written before the clock starts
        start = time.perf_counter()
        parser = self._parser(urdf)
        root, tip = _root_and_tip(robot)
        tau = parser.get_inverse_dynamics_rnea(root, tip, gravity=list(map(float, robot.gravity)))
        return {"tau": tau}, time.perf_counter() - start

    def _residuals(self, robot: Robot, result) -> Formed:
        backend, x = _symbols(robot)
        ca = backend._ca
        tau = result["tau"](_column(ca, x.q), _column(ca, x.qd), _column(ca, x.qdd))
        return self._formed(robot, backend, x, [tau[g] - x.tau[g] for g in range(robot.dof)], tau=tau)


class Urdf2casadiCRBA(Urdf2casadiRNEA):
    name = "urdf2casadi_crba"
    title = "urdf2casadi M(q) by CRBA, C(q, q̇) q̇ and g(q) by reduced Newton–Euler (peer; CasADi SX)"
    terms = "M, h, g"

    def _peer_form(self, robot: Robot):
        urdf = _urdf(robot)
        start = time.perf_counter()
        parser = self._parser(urdf)
        root, tip = _root_and_tip(robot)
        M = parser.get_inertia_matrix_crba(root, tip)
        h = parser.get_coriolis_rnea(root, tip)
        g = parser.get_gravity_rnea(root, tip, gravity=list(map(float, robot.gravity)))
        return {"M": M, "h": h, "g": g}, time.perf_counter() - start

    def _residuals(self, robot: Robot, result) -> Formed:
        backend, x = _symbols(robot)
        ca = backend._ca
        q, qd, qdd = _column(ca, x.q), _column(ca, x.qd), _column(ca, x.qdd)
        M, h, g = result["M"](q), result["h"](q, qd), result["g"](q)
        E = ca.mtimes(M, qdd) + h + g
        return self._formed(robot, backend, x, [E[k] - x.tau[k] for k in range(robot.dof)],
                            mass_matrix=M, bias=h, gravity=g)


class AdamCasadi(_CasadiPeer):
    name = "adam_casadi"
    title = "adam-robotics KinDynComputations (CasADi): M, bias force h, gravity term (peer; CasADi SX)"
    terms = "M, h, g"
    modules = ("adam.casadi",)
    install = "adam-robotics[casadi]"

    def _peer_form(self, robot: Robot):
        from adam.casadi import KinDynComputations

        gravity = np.array([*map(float, robot.gravity), 0.0, 0.0, 0.0])
        urdf = _urdf(robot)
        start = time.perf_counter()
        kindyn = KinDynComputations(urdf, [j.name for j in robot.joints], gravity=gravity)
        functions = {"M": kindyn.mass_matrix_fun(), "h": kindyn.bias_force_fun(), "g": kindyn.gravity_term_fun()}
        return functions, time.perf_counter() - start

    def _residuals(self, robot: Robot, result) -> Formed:
        backend, x = _symbols(robot)
        ca = backend._ca
        n = robot.dof
        H, v = ca.SX.eye(4), ca.SX.zeros(6)          # a fixed base: identity pose, no base motion
        q, qd, qdd = _column(ca, x.q), _column(ca, x.qd), _column(ca, x.qdd)
        M = result["M"](H, q)[6:, 6:]
        h = result["h"](H, q, v, qd)[6:]
        g = result["g"](H, q)[6:]
        E = ca.mtimes(M, qdd) + h
        if M.shape != (n, n):
            raise RuntimeError(f"adam formed a {M.shape} joint mass matrix for {n} joints")
        return self._formed(robot, backend, x, [E[k] - x.tau[k] for k in range(n)], mass_matrix=M, bias=h,
                            gravity=g)


PEERS = [Urdf2casadiRNEA, Urdf2casadiCRBA, AdamCasadi]
