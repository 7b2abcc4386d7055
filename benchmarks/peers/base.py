"""The peer contract: what every peer is and does (:class:`Peer`), and how it says it cannot run.

Peers: the tools a user would pick today to get a robot's equations of motion.

Each peer is an ordinary method row of the store.  It forms, by the route its own experts take
(each peer module says which, and where its documentation, issues or examples say so), what the
cell's target asks (:mod:`eombench.benchmarks.results.schema`): ``M``, ``h = C(q, q̇) q̇`` and ``g`` for
``mhg``, the inverse dynamics ``τ(q, q̇, q̈)`` for ``tau`` — from the robot model eombench already
has (the exported URDF, or the DH table where the tool reads only DH), timed from that model to its
expressions; the import of the tool is timed apart (``import_s``).  Its result is then written —
outside the timed part — as residuals ``E(q, q̇, q̈, τ)`` of (10.9) in the symbols of
:mod:`eombench.methods.kinematics` (and, for ``mhg``, its ``M``, ``h``, ``g`` as :class:`MHG`), on
one of eombench's backends, so that it goes through the same reduction and check as the methods: a
peer with another sign, frame or gravity convention is caught and named.

A peer is data about the tool: its ``routes`` (target -> the API calls it makes), the backends its
results live on, the modules it needs, and its limits — static (``routes``, ``constrained``) or found
by a probe on a one-joint model where they are bound to the tool's version (:meth:`Peer.limitation`),
never by a robot's name.  No peer forms the Christoffel symbols, so none takes ``canonical``.

A peer whose tool is not installed is a row with status ``unavailable`` and the reason; one that
cannot take a robot or a target is a row with status ``not applicable`` and the reason.  Neither is a
failure of the run, and nor is a peer's error or disagreement: that is its row and a line in the
summary (``eombench bench --strict-peers`` makes them count).

A common route that is a trap (slow, where the expert route is fast) may stand as a second peer of
the same tool, labelled so (``default = False``: run when named in ``--methods``).
"""

from __future__ import annotations

import importlib
import importlib.util
import time

from eombench.benchmarks.results.schema import NO_PEER_FORMS, TERMS
from eombench.methods.base import FormationMethod, Formed
from eombench.robots.model import JOINT_DYNAMICS, Robot

_JOINT_DYNAMICS_WORDS = {"armature": "rotor inertia I_a", "damping": "viscous friction f_v q̇",
                         "friction": "dry friction f_c sgn q̇"}

UNAVAILABLE = "unavailable"
NOT_APPLICABLE = "not applicable"
PEER_ENGINES = ("drake",)
"""Backends that only peers run on (their own symbolic engine; the check converts their results)."""


class PeerUnavailable(RuntimeError):
    """The peer's tool cannot be imported here (the message says what is missing)."""


class NotApplicable(ValueError):
    """The peer cannot take this robot or target (the message says why)."""


class Peer(FormationMethod):
    """Base of the peers.  A peer sets ``name``, ``title``, ``backends`` (where its result lives: the backend
    column of its rows), ``routes`` (target -> its route, in words), ``modules`` (what must import) and
    implements :meth:`_peer_form`, which returns ``(result, seconds)``, and :meth:`_residuals`; it may
    refine :meth:`limitation`."""

    peer = True
    backends: tuple[str, ...] = ()
    routes: dict[str, str] = {}
    """The targets the peer forms and, for each, the calls of its tool that form it."""
    no_route: dict[str, str] = {}
    """For a target the tool has no route to, why (else the reason common to every peer, or a plain one)."""
    default = True
    """In the default ``--methods`` of ``eombench bench`` (a trap route, shown on request, is not)."""
    modules: tuple[str, ...] = ()
    install: str = ""        # the package(s) to install, for the "unavailable" message
    constrained: bool = False
    """Does the tool form constrained systems (10.40)?  Otherwise a robot with constraints is not applicable."""
    floating: bool = False
    """Does the tool form a floating base (its own free joint, brought to eombench's coordinates through
    ``v = S(q) q̇``, or eombench's six free-joint coordinates as joints of its own)?  Otherwise a floating robot is
    not applicable, with :attr:`fixed_base_only` as the reason."""
    fixed_base_only: str = "it forms fixed-base robots only, and this robot's base floats"
    joint_dynamics: tuple[str, ...] = ()
    """What the tool forms of what the joints add to the rigid bodies (``armature``, ``damping``, ``friction``:
    :data:`~eombench.robots.model.JOINT_DYNAMICS`); a robot whose joints carry anything else is not applicable —
    the peer's equations would be another robot's (the rigid bodies'), and a comparison would not be like with
    like."""

    def __init__(self) -> None:
        self._import_s: float | None = None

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

    @classmethod
    def not_installed(cls) -> str | None:
        """Why the peer's tool is not installed here, or ``None``: each of its :attr:`modules`' top-level packages is
        looked up (``importlib.util.find_spec``) and none imported — what ``eombench methods`` lists, in
        milliseconds, where importing the tools takes seconds (roboticstoolbox 1.3 s, adam 0.4 s, Drake 0.2 s here).
        A tool that is installed but fails to import is found by :meth:`unavailable`, when a cell runs it."""
        for module in cls.modules:
            top = module.split(".")[0]
            try:
                found = importlib.util.find_spec(top) is not None
            except (ImportError, ValueError):          # a broken entry on sys.path: not found
                found = False
            if not found:
                hint = f"; install {cls.install}" if cls.install else ""
                return f"no package {top} is installed{hint}"
        return None

    @classmethod
    def terms(cls, target: str) -> str | None:
        """What the peer forms for ``target`` (the target's terms), or ``None`` if it has no route to it."""
        return TERMS[target] if target in cls.routes else None

    @classmethod
    def static_reason(cls, target: str, robot: Robot | None = None) -> str | None:
        """Why the peer cannot take ``target`` (or ``robot``), known without its tool; else ``None``."""
        if target not in cls.routes:
            return (cls.no_route.get(target) or NO_PEER_FORMS.get(target)
                    or f"{cls.name} has no route to {TERMS[target]}")
        if robot is not None and robot.constraints and not cls.constrained:
            return "it forms open trees only, and this robot has constraints (closed loops or coupled joints)"
        if robot is not None and robot.floating and not cls.floating:
            return cls.fixed_base_only
        missing = [key for key in JOINT_DYNAMICS if key not in cls.joint_dynamics and robot is not None
                   and robot.has_joint_dynamics(key)]
        if missing:
            return (f"it forms the rigid bodies, and this robot's joints carry {', '.join(missing)} "
                    f"({', '.join(_JOINT_DYNAMICS_WORDS[key] for key in missing)})")
        return None

    def limitation(self, robot: Robot, target: str) -> str | None:
        """Why the tool, here and in its installed version, cannot take ``robot`` for ``target`` (a probe,
        with the tool imported), or ``None``."""
        return None

    def applicable(self, robot: Robot, target: str) -> str | None:
        """Why the peer cannot take ``robot`` for ``target``, or ``None``."""
        return self.static_reason(target, robot) or self.limitation(robot, target)

    def import_seconds(self) -> float:
        """Import the tool (timed apart from the formation); raise :class:`PeerUnavailable`."""
        start = time.perf_counter()
        reason = self.unavailable()
        if reason is not None:
            raise PeerUnavailable(f"{self.name}: {reason}")
        return time.perf_counter() - start

    def check_applicable(self, robot: Robot, target: str) -> None:
        """Import the tool (once, timed apart) and refuse what it cannot take: :class:`PeerUnavailable`,
        :class:`NotApplicable`.  Not part of the formation's time."""
        reason = self.static_reason(target, robot)
        if reason is None:
            if self._import_s is None:
                self._import_s = self.import_seconds()
            reason = self.limitation(robot, target)
        if reason is not None:
            raise NotApplicable(f"{self.name} cannot form {TERMS[target]} of {robot.name}: {reason}")

    def default_target(self) -> str:
        return "mhg" if "mhg" in self.routes else next(iter(self.routes))

    def form(self, robot: Robot, backend=None, target: str | None = None) -> Formed:
        name = backend if isinstance(backend, str) or backend is None else backend.name
        name = name or self.backends[0]
        if name not in self.backends:
            raise ValueError(f"the peer '{self.name}' runs on {', '.join(self.backends)} only, not on {name}")
        target = target or self.default_target()
        self.check_applicable(robot, target)
        result, seconds = self._peer_form(robot, target)
        formed = self._residuals(robot, result, target)
        if len(formed.residuals) != robot.dof:
            raise RuntimeError(f"peer '{self.name}' gave {len(formed.residuals)} equations for a robot "
                               f"with {robot.dof} coordinates")
        _check_terms(self.name, formed, robot.dof, target)
        formed.seconds, formed.import_seconds = seconds, self._import_s
        return formed

    def _form(self, robot: Robot, backend) -> Formed:      # FormationMethod's hook: peers go through form()
        raise NotImplementedError

    def _peer_form(self, robot: Robot, target: str):
        """The tool's own formation of ``target``'s terms from the robot model: ``(what it formed, seconds)``."""
        raise NotImplementedError

    def _residuals(self, robot: Robot, result, target: str) -> Formed:
        """``result`` written as residuals of (10.9) (and, for ``mhg``, as :class:`MHG`); not timed."""
        raise NotImplementedError

    def describe(self) -> dict:
        return {**super().describe(), "routes": dict(self.routes), "default": self.default}


def _check_terms(name: str, formed: Formed, n: int, target: str) -> None:
    """A peer hands over exactly its target's terms: ``M``, ``h``, ``g`` of shapes (n, n), (n,), (n,) for
    ``mhg``, none of them for ``tau`` (its residuals are ``τ − τ_drive``)."""
    if target == "mhg":
        terms = formed.mhg
        if terms is None or len(terms.M) != n or any(len(r) != n for r in terms.M) or len(terms.h) != n \
                or len(terms.g) != n:
            raise RuntimeError(f"peer '{name}' did not hand over M ({n}×{n}), h and g ({n} each) for the mhg target")
    elif formed.mhg is not None:
        raise RuntimeError(f"peer '{name}' formed M, h, g for the {target} target, which asks for {TERMS[target]}")


__all__ = ["NOT_APPLICABLE", "NotApplicable", "PEER_ENGINES", "Peer", "PeerUnavailable", "UNAVAILABLE"]
