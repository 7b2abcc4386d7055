"""Peers: the tools a user would pick today to get a robot's equations of motion.

Each peer is an ordinary method row of the store.  It forms what that tool forms,
from the robot model eombench already has (the exported URDF, or the DH table where
the tool reads only DH), and is timed from that model to its expressions; the import
of the tool is timed apart (``import_s``).  Its result is then written — outside the
timed part — as residuals ``E(q, q̇, q̈, τ)`` of (10.9) in the symbols of
:mod:`eombench.methods.kinematics`, on one of eombench's backends, so that it goes
through the same reduction and equivalence check as the methods: a peer with another
sign, frame or gravity convention is caught and named.

What a peer forms is its ``terms``:

* ``"M, forcing"`` — ``sympy.physics.mechanics`` (:mod:`.mechanics`): ``E = M q̈ − F``;
* ``"M, h, g"`` — mass matrix, bias and gravity terms: ``E = M q̈ + h + g − τ``
  (``h = C(q, q̇) q̇``);
* ``"τ"`` — inverse dynamics: ``E = τ(q, q̇, q̈) − τ``.

None forms the Christoffel symbols, so no peer has the full canonical form.

A peer whose tool is not installed is a row with status ``unavailable`` and the
reason; a peer that cannot take a robot (``rtb_sympy`` without a DH table) is a row
with status ``not applicable``.  Neither is a failure of the run.
"""

from __future__ import annotations

import importlib
import time

from eombench.methods.base import Formed, FormationMethod
from eombench.robots.model import Robot

UNAVAILABLE = "unavailable"
NOT_APPLICABLE = "not applicable"
PEER_ENGINES = ("drake",)
"""Backends that only peers run on (their own symbolic engine; the check converts their results)."""


class PeerUnavailable(RuntimeError):
    """The peer's tool cannot be imported here (the message says what is missing)."""


class NotApplicable(ValueError):
    """The peer cannot take this robot (the message says why)."""


class Peer(FormationMethod):
    """Base of the peers.  A peer sets ``name``, ``title``, ``backends`` (where its result lives:
    the backend column of its rows), ``terms``, ``modules`` (what must import) and implements
    :meth:`_peer_form`, which returns ``(result, seconds)``, and :meth:`_residuals`."""

    peer = True
    backends: tuple[str, ...] = ()
    terms: str = ""
    modules: tuple[str, ...] = ()
    install: str = ""        # the package(s) to install, for the "unavailable" message
    constrained: bool = False
    """Does the tool form constrained systems (10.40)?  Otherwise a robot with constraints is not applicable."""

    @classmethod
    def unavailable(cls) -> str | None:
        """Why the peer's tool cannot be used here, or ``None``."""
        for module in cls.modules:
            try:
                importlib.import_module(module)
            except Exception as error:  # noqa: BLE001 - any import failure makes the peer unavailable
                hint = f"; install {cls.install}" if cls.install else ""
                return f"cannot import {module} ({type(error).__name__}: {error}){hint}"
        return None

    def applicable(self, robot: Robot) -> str | None:
        """Why the peer cannot take ``robot``, or ``None``."""
        if robot.constraints and not self.constrained:
            return "it forms open trees only, and this robot has constraints (closed loops or coupled joints)"
        return None

    def import_seconds(self) -> float:
        """Import the tool (timed apart from the formation); raise :class:`PeerUnavailable`."""
        start = time.perf_counter()
        reason = self.unavailable()
        if reason is not None:
            raise PeerUnavailable(f"{self.name}: {reason}")
        return time.perf_counter() - start

    def form(self, robot: Robot, backend=None) -> Formed:
        name = backend if isinstance(backend, str) or backend is None else backend.name
        name = name or self.backends[0]
        if name not in self.backends:
            raise ValueError(f"the peer '{self.name}' runs on {', '.join(self.backends)} only, not on {name}")
        reason = self.applicable(robot)
        if reason is not None:
            raise NotApplicable(f"{self.name} cannot take {robot.name}: {reason}")
        import_s = self.import_seconds()
        result, seconds = self._peer_form(robot)
        formed = self._residuals(robot, result)
        expected = robot.mobility if formed.reduced else robot.dof
        if len(formed.residuals) != expected:
            raise RuntimeError(f"peer '{self.name}' gave {len(formed.residuals)} equations for a robot "
                               f"with {expected} {'degrees of freedom' if formed.reduced else 'coordinates'}")
        formed.seconds, formed.import_seconds = seconds, import_s
        return formed

    def _form(self, robot: Robot, backend) -> Formed:      # FormationMethod's hook: peers go through form()
        raise NotImplementedError

    def _peer_form(self, robot: Robot):
        """The tool's own formation from the robot model: ``(what it formed, seconds)``."""
        raise NotImplementedError

    def _residuals(self, robot: Robot, result) -> Formed:
        """``result`` written as residuals of (10.9) (not timed)."""
        raise NotImplementedError


def _registry() -> dict[str, type[Peer]]:
    from . import casadi_peers, mechanics

    peers: dict[str, type[Peer]] = {}
    for module in (mechanics, casadi_peers):
        for cls in module.PEERS:
            peers[cls.name] = cls
    for optional in ("drake", "rtb"):                 # written apart; a missing file is no peer
        try:
            module = importlib.import_module(f"{__name__}.{optional}")
        except ImportError:
            continue
        for cls in module.PEERS:
            peers[cls.name] = cls
    return peers


PEERS: dict[str, type[Peer]] = _registry()


def get_peer(name: str) -> Peer:
    return PEERS[name]()


__all__ = ["NOT_APPLICABLE", "NotApplicable", "PEERS", "PEER_ENGINES", "Peer", "PeerUnavailable", "UNAVAILABLE",
           "get_peer"]
