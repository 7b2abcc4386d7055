"""The contract every derivation method fulfils: form (10.9).

Every classical method — the general laws of mechanics, d'Alembert's
principle, Lagrange's equations, Newton–Euler — ends in the same form (handout
(8.7)/(10.9)):

.. math::

    \\sum_{\\alpha} a_{\\alpha\\gamma}\\,\\ddot q^{\\alpha}
    + \\sum_{\\alpha}\\sum_{\\beta} \\Gamma_{\\alpha\\beta,\\gamma}\\,\\dot q^{\\alpha}\\dot q^{\\beta}
    = Q_\\gamma + \\tau_\\gamma, \\qquad \\gamma = 1, \\dots, n,

with the metric tensor ``a`` (10.8), the Christoffel symbols of the first kind
``Γ`` (10.6) and the generalized forces ``Q`` (10.10) of the active forces
(gravity); ``τ_γ`` are the joint drives.  The methods differ only in how they
form ``a``, ``Γ`` and ``Q``.

A method states its own route to (10.9) and nothing else: it returns
:class:`Formed`, the equations as residuals

.. math:: E_\\gamma(q, \\dot q, \\ddot q, \\tau) = 0,

and, where its procedure forms them directly, its own ``a``, ``Γ``, ``Q``.  The
harness (:mod:`eombench.benchmarks.harness.reduction`) then checks, for every method in
the same way, that ``E`` has form (10.9), reads ``a``, ``Γ``, ``Q`` off it, and
compares those with what the method claims.
"""

from __future__ import annotations

import abc
import time
from collections.abc import Callable, Iterator, Mapping, MutableMapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from eombench.methods.algebra import Backend
from eombench.methods.backends import BACKENDS, get_backend
from eombench.methods.kinematics import Coordinates
from eombench.methods.steps import Step
from eombench.robots.inertial import with_inertial_symbols
from eombench.robots.model import Robot


class NotFormedError(RuntimeError):
    """Asked for a result of a formation that has not run."""


@dataclass
class Formed:
    """What a method formed for one robot on one backend (read-only by convention).

    Attributes
    ----------
    residuals
        ``E_γ(q, q̇, q̈, τ)``, one per coordinate, such that the equations of
        motion are ``E = 0``.  Convention: ``E_γ = Σ a q̈ + ΣΣ Γ q̇ q̇ − Q_γ − τ_γ``.  ``None`` from an own
        route to ``M``, ``h``, ``g`` of a robot without constraints: :func:`mhg_residuals` writes them.
    metric_tensor
        ``a[α][γ]`` (10.8), if the method forms it itself, else ``None``.
    christoffel
        ``Γ[α][β][γ] = Γ_αβ,γ`` (10.6), if formed, else ``None``.  Only its
        symmetric part in ``(α, β)`` is meaningful.
    generalized_forces
        ``Q[γ]`` (10.10) of the active forces other than the drives, if formed.
    coriolis
        The method's own route to ``C[γ][α] = Σ_β Γ_αβ,γ q̇^β`` — the Christoffel symbols (10.6) contracted
        with ``q̇``, the matrix of ``M q̈ + C q̇ + g = τ`` — if it has one that does not form ``Γ`` (``n²``
        entries, not ``n³``): a function of no arguments, called on first use of :attr:`coriolis_matrix`, so that
        a target that does not need ``C`` does not pay for it.  The harness checks it against the reduction and
        generates the Coriolis matrix from it.
    intermediates
        The method's own quantities, named in the handout's symbols, for the
        teaching demonstration (e.g. ``"T_alpha(i)"``, ``"F_in(i)"``): a dict, or :class:`Intermediates` that
        writes them out when they are first read (so that a benchmark target does not pay for what only the
        teaching pages show).
    seconds
        Wall-clock time of the formation.
    """

    method: str
    robot: Robot
    backend: Backend
    coordinates: Coordinates
    residuals: list | None
    metric_tensor: list | None = None
    christoffel: list | None = None
    generalized_forces: list | None = None
    coriolis: Callable[[], list] | None = field(default=None, repr=False)
    intermediates: Mapping[str, Any] = field(default_factory=dict)
    seconds: float = float("nan")
    mhg: MHG | None = None
    """``M``, ``h``, ``g`` as the method (or tool) formed them, where its own procedure forms those terms itself
    (the composite rigid bodies always; Newton–Euler asked for the ``mhg`` target; a peer of that target); else
    ``None``, and the harness reads them off the equations.  The harness checks them against that read-off."""
    regressor: Regressor | None = None
    """The regressor ``Y = ∂τ/∂π`` of the bodies' standard parameters (:mod:`eombench.robots.inertial`) as the
    method formed it by a route of its own (Newton–Euler's per-body regressors, asked for the ``regressor``
    target); else ``None``, and the harness reads it off the equations."""

    @property
    def forms_canonical(self) -> bool:
        """Did the method form ``a``, ``Γ`` and ``Q`` itself?"""
        return None not in (self.metric_tensor, self.christoffel, self.generalized_forces)

    @cached_property
    def coriolis_matrix(self) -> list | None:
        """``C[γ][α]`` by the method's own route (:attr:`coriolis`), formed once; ``None`` if it has none."""
        if self.coriolis is None:
            return None
        with self.backend.formation_context():
            return self.coriolis()

    @property
    def own_terms(self) -> tuple[str, ...]:
        """Which of ``a``, ``Γ``, ``Q`` and ``C = Γ q̇`` the method formed itself (the harness checks each against
        the reduction of the residuals, and uses it where it needs that term)."""
        return tuple(name for name, value in (("a", self.metric_tensor), ("Γ", self.christoffel),
                                              ("Q", self.generalized_forces), ("C", self.coriolis))
                     if value is not None)


def mhg_residuals(formed: Formed) -> list:
    """(10.9) written from the method's own ``M``, ``h``, ``g``: ``E_γ = Σ_α M_γα q̈^α + h_γ + g_γ − τ_γ``.

    A method's own route to the ``mhg`` target forms ``M``, ``h`` and ``g`` and nothing else; its residuals — the
    form every check reads — are then this sum, which adds no term the method formed, so :meth:`FormationMethod.form`
    writes it after the clock (``Formed.residuals`` ``None``), as the harness writes every peer's ``M``, ``h``, ``g``
    as residuals untimed.  Only for a robot without constraints: a constrained robot's residuals carry the
    multipliers' terms (10.40), which are the method's to form."""
    M, h, g = formed.mhg.M, formed.mhg.h, formed.mhg.g
    x, b = formed.coordinates, formed.backend
    n = len(h)
    out = []
    for gamma in range(n):
        terms = [M[gamma][alpha] * x.qdd[alpha] for alpha in range(n) if not b.is_zero(M[gamma][alpha])]
        out.append(sum(terms, h[gamma] + g[gamma]) - x.tau[gamma])
    return out


class Intermediates(MutableMapping):
    """A method's intermediate quantities written out when first read: ``build()`` gives the dict.

    Some quantities a method forms on its way are in a form of its own (the composite bodies' structural zeros,
    say) and need writing out as backend expressions to be shown; that is the teaching pages' work, not the
    formation's, so it waits until a step reads them.  Anything set before is kept beside what ``build`` gives."""

    def __init__(self, build: Callable[[], dict]):
        self._build, self._data, self._set = build, None, {}

    def _items(self) -> dict:
        if self._data is None:
            self._data = {**self._build(), **self._set}
            self._build = None
        return self._data

    def __getitem__(self, key):
        return self._items()[key]

    def __setitem__(self, key, value) -> None:
        (self._set if self._data is None else self._data)[key] = value

    def __delitem__(self, key) -> None:
        del self._items()[key]

    def __iter__(self) -> Iterator:
        return iter(self._items())

    def __len__(self) -> int:
        return len(self._items())


@dataclass(frozen=True)
class MHG:
    """The terms of ``M(q) q̈ + h(q, q̇) + g(q) = τ`` as backend expressions: ``M[γ][α]``, ``h[γ] = Σ_α C_γα q̇^α``
    ``= ΣΣ Γ_αβ,γ q̇^α q̇^β`` and ``g[γ] = −Q_γ`` (10.9) — for a constrained robot those of its tree."""

    M: list
    h: list
    g: list


@dataclass(frozen=True)
class Regressor:
    """The regressor of ``τ = Y(q, q̇, q̈) π`` as backend expressions: ``Y[γ][j] = ∂τ_γ/∂π_j``, one column per standard
    parameter of :func:`~eombench.robots.inertial.inertial_parameters` (ten per body with mass, Pinocchio's order),
    free of the parameters — for a constrained robot that of its tree (``λ = 0``)."""

    Y: list


class FormationMethod(abc.ABC):
    """Base of every derivation plugin.

    A plugin module defines ``class Method(FormationMethod)`` with ``name``,
    ``title``, ``equations`` (the handout's equation numbers it implements),
    :meth:`_form` and, for ``eombench explain`` and the teaching page, its
    :meth:`steps` (and ``handout_order``).  Callers use :meth:`form`.
    """

    name: str = ""
    title: str = ""
    equations: tuple[str, ...] = ()
    own_routes: tuple[str, ...] = ()
    """The targets whose terms the method forms by a route of its own rather than the harness's read-off of its
    equations (``"mhg"``: ``M``, ``h``, ``g`` in :attr:`Formed.mhg`; ``"regressor"``: ``Y`` in
    :attr:`Formed.regressor`), by :meth:`_form_for` or in :meth:`_form`."""
    backends: tuple[str, ...] = tuple(BACKENDS)
    """The backends it forms on: every one (a method is written against :mod:`~eombench.methods.algebra`); a peer
    names its tool's own."""
    handout_order: float | None = None
    """Where the teaching page (``eombench demo``) puts the method by default, in the handout's order (the
    general laws 1, d'Alembert 2, Lagrange 3, Newton–Euler 4); ``None``: shown only when asked for
    (``demo --methods``)."""

    def form(self, robot: Robot, backend: Backend | str = "sympy", target: str = "canonical") -> Formed:
        """Form the equations of motion of ``robot`` on ``backend``.

        ``target`` names the terms the caller will read: ``canonical`` (``a``, ``Γ``, ``Q``), ``mhg`` (``M``,
        ``h``, ``g``), ``tau`` (the inverse dynamics) or ``regressor`` (``Y = ∂τ/∂π``).  A method with its own route
        to a target's terms (:meth:`_form_for`) forms them by it; every other formation is :meth:`_form`'s.  The
        ``regressor`` target forms on the robot with its bodies' inertial parameters as symbols
        (:func:`~eombench.robots.inertial.with_inertial_symbols`: ``m``, ``c``, ``J_C`` per body, the geometry
        numeric), whatever robot is given: ``formed.robot`` is that robot."""

        backend = get_backend(backend)
        if target == "regressor":
            robot = with_inertial_symbols(robot)
        start = time.perf_counter()
        with backend.formation_context():
            formed = self._form_for(robot, backend, target) if target in self.own_routes else None
            if formed is None:
                formed = self._form(robot, backend)
        formed.seconds = time.perf_counter() - start
        if formed.residuals is None:                # an own route to M, h, g left (10.9) to the harness
            with backend.formation_context():
                formed.residuals = mhg_residuals(formed)
        if len(formed.residuals) != robot.dof:
            raise RuntimeError(f"method '{self.name}' formed {len(formed.residuals)} equations for a robot "
                               f"with {robot.dof} coordinates")
        return formed

    @abc.abstractmethod
    def _form(self, robot: Robot, backend: Backend) -> Formed:
        """The method's own procedure (see the module docstring for the target)."""

    def _form_for(self, robot: Robot, backend: Backend, target: str) -> Formed | None:
        """The method's own route to the terms of ``target``, one of :attr:`own_routes` (``mhg``:
        :attr:`Formed.mhg` with its equations; ``regressor``: :attr:`Formed.regressor` with its equations, on the
        robot with inertial symbols), or ``None`` where :meth:`_form` forms them already."""
        return None

    def steps(self, formed: Formed) -> list[Step]:
        """The method's own derivation of ``formed`` (formed on sympy, for a parametric robot), step by step in
        the handout's order: each :class:`~eombench.methods.steps.Step` has its title, the handout's equation
        numbers, one sentence and the quantities it shows, read off ``formed`` (its ``intermediates``, and its
        ``a``, ``Γ``, ``Q`` where it forms them).  ``eombench explain`` and the teaching page print them,
        simplified, and end with the form (10.9) the harness reads off the equations; a method without
        steps shows that form alone."""
        return []

    def describe(self) -> dict:
        return {"name": self.name, "title": self.title, "equations": list(self.equations),
                "own_routes": list(self.own_routes), "backends": list(self.backends)}

    def __repr__(self) -> str:
        return f"<method {self.name}: {self.title}>"
