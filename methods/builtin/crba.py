"""Composite rigid bodies: the metric tensor from the subtrees' inertias, the rest by Newton–Euler at q̈ = 0.

Walker and Orin's method 3 in Featherstone's spatial form (``HandC``).  The
metric tensor (10.8) is not summed body by body: for a pair ``γ ≤ α`` on one
path to the base, every body below joint ``α`` moves rigidly with it when only
``q̇^α`` is non-zero, so

.. math::

    a_{\\alpha\\gamma} = S_\\gamma^T\\, {}^{\\gamma}X_{\\alpha}^{*}\\, I^c_\\alpha S_\\alpha ,
    \\qquad I^c_i = I_i + \\sum_{k \\in \\text{children}(i)} {}^{i}X_k^{*}\\, I^c_k\\, {}^{k}X_i ,

with ``I^c_i`` the inertia of the composite body: the subtree of body ``i``
frozen into one rigid body.  Inertias are spatial, kept as their ten
parameters in the body's own frame, about its origin: the mass ``m``, the first
moment ``h = m c`` and the rotational inertia ``Ī = J_C + m [c]ₓ[c]ₓᵀ``
(Featherstone's ``mcI`` form; no division by a composite mass, so massless
bodies are no special case).  Seen from the parent (``R`` body → parent, ``p``
the body origin in the parent) they become

.. math::

    m' = m, \\quad h' = R h + m p, \\quad
    \\bar I' = R\\bar I R^T + 2(p\\cdot u)\\,\\mathbb 1 - (u p^T + p u^T),
    \\quad u = R h + \\tfrac{m}{2} p .

The column ``F = I^c_α S_α`` is the spatial force that drives the composite
body ``α`` at unit ``q̈^α`` — ``(Ī z, z × h)`` for a revolute axis ``z``,
``(h × z, m z)`` for a prismatic one — and it climbs to the base one joint at
a time, ``f ← R f``, ``n ← R n + p × f``, projected on each joint's own axis on
the way (``a = z·n`` revolute, ``z·f`` prismatic).  Only the coordinates on a
body's path to the base couple: every other ``a_αγ`` is a structural zero, and
only the upper triangle is formed (``a_γα`` is the same expression).

The rest of (10.9), ``C(q, q̇) q̇ + g(q) = ΣΣ Γ_αβ,γ q̇^α q̇^β − Q_γ``, is the
inverse dynamics at ``q̈ = 0``: Newton–Euler in body coordinates, gravity as the
acceleration ``−g`` of the base, each body's force and moment about its origin from
its centre of mass ``c`` and central inertia ``J_C`` (Luh, Walker & Paul; a file's
``J_C`` is mostly diagonal, where ``Ī`` about the origin is full),

.. math::

    f_i = m\\,(\\dot v_i + \\dot\\omega_i\\times c + \\omega_i\\times(\\omega_i\\times c)), \\qquad
    n_i = J_C\\dot\\omega_i + \\omega_i\\times J_C\\omega_i + c\\times f_i ,

summed inward like the columns (into a body at the base only its joint's share:
nothing climbs further).  The residuals are

.. math::

    E_\\gamma = \\sum_\\alpha a_{\\alpha\\gamma}\\,\\ddot q^\\alpha + b_\\gamma(q, \\dot q) - \\tau_\\gamma ,

and the generalized forces of gravity (10.10) come from the composite bodies
too: ``Q_γ = z·(h^c_γ × g_γ)`` (revolute) or ``z·(m^c_γ g_γ)`` (prismatic),
with ``g_γ`` the gravity vector in body ``γ``'s axes.  The method forms ``a``
and ``Q``, not ``Γ``: the harness reads ``Γ`` off the residuals.

Asked for ``M``, ``h``, ``g`` (the ``mhg`` target), the method gives its own, as
Drake's ``CalcMassMatrix``, ``CalcBiasTerm`` and gravity terms are formed:
``M = aᵀ``, ``h = C(q, q̇) q̇`` by the same pass without gravity, ``g = −Q``; its
equations are then ``Σ a q̈ + h − Q − τ = 0``.

Where the paths to the base are long (mean length above :data:`WORLD_AXES_DEPTH`) the column
``F`` is moved once to world axes about the world origin and projected there on each joint
of its path, ``a_αγ = S_γ·F``, ``S_γ = (u_γ, o_γ × u_γ)`` — one transform per body instead of
one per pair; the same ``a``.

The Coriolis matrix ``C_γα = Σ_β Γ_αβ,γ q̇^β`` of (10.6) — what code generation needs besides
``a`` and ``Q`` — is formed on demand from the composite bodies too, not by differentiating
the bias: ``C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k)`` with ``B_k = ½(İ_k + (I_k v_k)×̄*)`` (Echeandia &
Wensing's factorization, the Christoffel-consistent one), which in world axes about the world
origin, where subtree sums are plain sums, reads

.. math::

    C_{\\gamma\\alpha} = S_\\gamma\\cdot F_\\alpha \\ (\\gamma \\preceq \\alpha), \\qquad
    C_{\\gamma\\alpha} = \\dot S_\\alpha\\cdot I^c_\\gamma S_\\gamma
        + S_\\alpha\\cdot\\tfrac12(\\dot I^c_\\gamma S_\\gamma - S_\\gamma\\times^* H^c_\\gamma)
        \\ (\\alpha \\prec \\gamma),

    F_\\alpha = I^c_\\alpha \\dot S_\\alpha + \\tfrac12(\\dot I^c_\\alpha S_\\alpha + S_\\alpha \\times^* H^c_\\alpha),
    \\quad \\dot S_j = v_{\\lambda(j)} \\times S_j ,

with ``İ^c`` the rate of the subtree's inertia (``ḣ = m ċ``, ``Ī̇ = [ω]ₓJ − J[ω]ₓ + 2(ċ·h)1 − ċhᵀ − hċᵀ``
per body) and ``H^c`` its momentum.  The harness checks it exactly against ``Γ`` of the reduction.

Constraints (10.40): the cut's force ``F_c`` at the point ``P`` of body ``i``
and its couple ``M_c`` (world axes, linear in ``λ``) are external loads,
``f^e_i = R_iᵀ F_c`` and ``n^e_i = R_iᵀ(M_c + (r_P − o_i) × F_c)`` about the body
origin, carried to the base by the inward pass, so that ``E`` carries ``−λ_ν ∂f^ν/∂q^γ``.

Rotors and joint friction.  A rotor on joint ``γ`` (armature ``I_a``) turns with ``q̇^γ`` about the joint's
axis alone: its spatial inertia seen along ``S_γ`` is ``I_a``, so it adds ``I_a`` to ``a_γγ`` and to nothing off
the diagonal (it carries no subtree).  The friction of joint ``γ`` is a torque (force) ``D_γ = f_v q̇^γ +
f_c sgn q̇^γ`` across the joint, which the drive overcomes besides the bias of the bodies: ``E_γ`` gains ``D_γ``,
and in the ``mhg`` target ``h = C q̇ + D``.

Cost: one inertia transform per body, one force transform per pair (body,
ancestor) and one projection per pair — ``O(n d)`` for a tree of depth ``d`` —
all in body axes, where each placement is a constant offset and one joint
rotation.  Products with the model's exact zeros are never built
(:class:`~eombench.methods.sparse.Sparse`), so a joint about ``z`` or a link along ``x`` costs what it
would cost by hand.

Examples
--------
>>> from eombench.robots.catalogue import get_robot
>>> formed = Method().form(get_robot("double_pendulum"))
>>> len(formed.metric_tensor), formed.christoffel is None, len(formed.generalized_forces)
(2, True, 2)

References
----------
M. W. Walker, D. E. Orin, "Efficient dynamic computer simulation of robotic
mechanisms", J. Dyn. Sys. Meas. Control 104 (1982) 205–211, method 3.
R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer 2008, §6.2,
Table 6.2 (the algorithm; spatial_v2's ``HandC.m``); §2.13 (the rigid-body inertia from
``m``, ``c``, ``Ī_C``; spatial_v2's ``mcI.m``).
S. Echeandia, P. M. Wensing, "Numerical methods to compute the Coriolis matrix and Christoffel symbols
for rigid-body systems", J. Comput. Nonlinear Dynam. 16 (2021) 091004 (Pinocchio's
``computeCoriolisMatrix``).
J. Y. S. Luh, M. W. Walker, R. P. C. Paul, "On-line computational scheme for
mechanical manipulators", J. Dyn. Sys. Meas. Control 102 (1980) 69–76.
M. Lazarević, *Mehanika robota*, predavanja, handout 10, (10.8)–(10.10), (10.40).
"""

from __future__ import annotations

from dataclasses import dataclass

from eombench.methods.algebra import Backend, Vec
from eombench.methods.base import MHG, FormationMethod, Formed, Intermediates
from eombench.methods.kinematics import (
    BodyFrame,
    Coordinates,
    coordinates,
    cut_reactions,
    forward_kinematics,
    gravity,
    joint_friction,
    rotor_inertias,
)
from eombench.methods.sparse import Placement, Sparse, body_centre, symmetric
from eombench.methods.steps import (
    Quantity,
    Step,
    constrained,
    describe_cuts,
    joint_dynamics_intermediates,
    joint_dynamics_step,
    matrix,
    per_coordinate,
    unique,
    vector,
)
from eombench.robots.model import Robot


@dataclass(frozen=True)
class Inertia:
    """A rigid body's spatial inertia in one frame, about its origin: mass ``m``, first moment
    ``h = m c`` and rotational inertia ``Ī`` (symmetric; one expression per pair of entries)."""

    mass: object
    first_moment: tuple
    rotational: tuple

    def is_zero(self) -> bool:
        return Sparse.is_zero(self.mass, self.first_moment, self.rotational)


def body_inertia(s: Sparse, b: BodyFrame) -> Inertia:
    """Body ``i``'s own inertia in its frame about its origin, :func:`about_origin` folded in the model's own
    numbers (floats, exact rationals or parameters) before they become backend constants: ten constants per body
    instead of some twenty backend operations on constants."""
    link = b.link
    m, c, J = link.mass, link.com, link.inertia
    h = (m * c[0], m * c[1], m * c[2])
    ch = c[0] * h[0] + c[1] * h[1] + c[2] * h[2]
    number = s.number
    return Inertia(number(m), (number(h[0]), number(h[1]), number(h[2])),
                   symmetric(lambda k, l: number(J[k][l] + (ch if k == l else 0) - c[k] * h[l])))


def about_origin(s: Sparse, m, c: tuple, J: tuple) -> Inertia:
    """The inertia of mass ``m`` at ``c`` with ``J_C`` about its centre, about the origin of ``c``'s frame: ``m``,
    ``h = m c``, ``Ī = J_C + m [c]ₓ[c]ₓᵀ = J_C + (c·h) 1 − c hᵀ``."""
    h = s.scale(c, m)
    ch = s.dot(c, h)
    return Inertia(m, h, symmetric(lambda k, l: s.sub(s.add(J[k][l], ch if k == l else None), s.mul(c[k], h[l]))))


def combined(s: Sparse, x: Inertia, y: Inertia) -> Inertia:
    """The inertia of two bodies joined rigidly (both in one frame, about one origin)."""
    I, J = x.rotational, y.rotational
    add = s.add
    return Inertia(add(x.mass, y.mass), s.plus(x.first_moment, y.first_moment),
                   symmetric(lambda k, l: add(I[k][l], J[k][l])))


def in_parent(s: Sparse, inertia: Inertia, placement: Placement) -> Inertia:
    """The inertia seen from the parent's frame:
    ``Ī' = R Ī Rᵀ + 2 (p·u) 1 − (u pᵀ + p uᵀ)`` with ``u = R h + (m/2) p``, and ``h' = R h + m p``."""
    R, p, m, I = placement.R, placement.p, inertia.mass, inertia.rotational
    RI = tuple(s.apply_T(I, row) for row in R)                      # rows of R Ī (Ī symmetric)
    dot, mul, add, sub = s.dot, s.mul, s.add, s.sub
    rotated = symmetric(lambda k, l: dot(RI[k], R[l]))
    shift = s.scale(s.scale(p, s.half), m)                           # (m/2) p
    u = s.plus(s.apply(R, inertia.first_moment), shift)
    pu2 = [mul(mul(s.two, p[k]), u[k]) for k in range(3)]            # 2 p_k u_k (2 p_k a constant, if p is)

    def entry(k, l):
        if k == l:                                                   # 2 (p·u) − 2 p_k u_k
            j, o = (k + 1) % 3, (k + 2) % 3
            return add(rotated[k][k], pu2[j], pu2[o])
        return sub(rotated[k][l], add(mul(u[k], p[l]), mul(p[k], u[l])))

    return Inertia(m, s.plus(u, shift), symmetric(entry))


def column(s: Sparse, inertia: Inertia, placement: Placement) -> tuple[Vec, Vec]:
    """``I S``: the spatial force ``(n, f)`` about the origin, for a unit acceleration of joint ``i``:
    ``(Ī z, z × h)`` revolute, ``(h × z, m z)`` prismatic."""
    z, h = placement.z, inertia.first_moment
    if placement.revolute:
        return s.apply(inertia.rotational, z), s.cross(z, h)
    return s.cross(h, z), s.scale(z, inertia.mass)


def to_parent(s: Sparse, placement: Placement, n: Vec, f: Vec) -> tuple[Vec, Vec]:
    """A spatial force about body ``i``'s origin, in its axes, moved to its parent:
    ``f ← R f``, ``n ← R n + p × R f``."""
    f_parent = s.apply(placement.R, f)
    return s.plus(s.apply(placement.R, n), s.cross(placement.p, f_parent)), f_parent


def along(s: Sparse, placement: Placement, n: Vec, f: Vec):
    """``Sᵀ`` of a spatial force: ``z·n`` for a revolute joint, ``z·f`` for a prismatic one."""
    return s.dot(placement.z, n if placement.revolute else f)


class IntoBase:
    """``S_bᵀ`` of a spatial force of body ``i`` moved into its parent ``b``, a body at the base, without the rest of
    the move: ``z_b·(R n + p × R f) = (Rᵀ z_b)·n + (Rᵀ (z_b × p))·f`` (``b`` revolute) or ``(Rᵀ z_b)·f``
    (prismatic).  Nothing climbs beyond ``b``, so of the moved force only its share of joint ``b`` is used; the two
    vectors are formed once per body ``i`` (for a joint about a coordinate axis ``Rᵀ z_b`` is a row of ``R``, and
    ``z_b × p`` is zero for a link along the axis: the share is then one component of ``n``, with no operation)."""

    def __init__(self, s: Sparse, placements: list[Placement]):
        self.s, self.placements, self._vectors = s, placements, {}

    def __call__(self, j: Placement, n, f):
        s, base = self.s, self.placements[j.parent]
        vectors = self._vectors.get(j.index)
        if vectors is None:
            moment = s.apply_T(j.R, base.z)
            vectors = self._vectors[j.index] = (moment, s.apply_T(j.R, s.cross(base.z, j.p))) if base.revolute \
                else (None, moment)
        u, w = vectors
        return s.dot(w, f) if u is None else s.add(s.dot(u, n), s.dot(w, f))


def composite_inertias(s: Sparse, placements: list[Placement], own: list[Inertia]) -> list[Inertia]:
    """``I^c_i = I_i + Σ_children X* I^c_k X``, accumulated inward in each parent's frame (children follow
    their parents in the robot's order); a massless subtree adds nothing."""
    composite = list(own)
    for j in reversed(placements):
        if j.parent is not None and not composite[j.index].is_zero():
            composite[j.parent] = combined(s, composite[j.parent], in_parent(s, composite[j.index], j))
    return composite


def metric_tensor(s: Sparse, placements: list[Placement], composite: list[Inertia],
                  world: tuple[list[BodyFrame], list[tuple[Vec, Vec]]] | None = None) -> tuple[list, list]:
    """(10.8) ``a_αγ = S_γᵀ X* I^c_α S_α``: each column ``I^c_α S_α`` climbs to the base, projected on every
    joint of its path; the upper triangle only (``a[γ][α]`` is the object ``a[α][γ]``), ``None`` off the paths.

    With ``world`` (the bodies and their :func:`world_axes`) the column is moved once to world axes about the
    world origin instead (``f ← R_α f``, ``n ← R_α n + o_α × f``) and projected there on the world axes ``S_γ``
    of its path, ``a_αγ = S_γ·(I^c_α S_α)``: one transform per body and one 6-vector product per pair instead of
    one transform per pair."""
    nq = len(placements)
    a = [[None] * nq for _ in range(nq)]
    columns = []
    into_base = IntoBase(s, placements)
    for alpha in placements:
        n, f = column(s, composite[alpha.index], alpha)
        columns.append((n, f))
        a[alpha.index][alpha.index] = along(s, alpha, n, f)
        if world is not None and alpha.parent is not None and not s.is_zero(n, f):
            bodies, axes = world
            R = s.mat(bodies[alpha.index].R)
            f_w = s.apply(R, f)
            F = (s.plus(s.apply(R, n), s.cross(s.vec(bodies[alpha.index].position), f_w)), f_w)
        j = alpha
        while j.parent is not None and not s.is_zero(n, f):         # a massless subtree couples to nothing
            up = placements[j.parent]
            if world is None and up.parent is None:                 # into a body at the base: its share alone
                a[alpha.index][up.index] = a[up.index][alpha.index] = into_base(j, n, f)
                break
            if world is None:
                n, f = to_parent(s, j, n, f)
            j = up
            a[alpha.index][j.index] = a[j.index][alpha.index] = \
                along(s, j, n, f) if world is None else power(s, axes[j.index], F)
    return a, columns


WORLD_AXES_DEPTH = 5
"""Above this mean length of the paths to the base the columns of ``a`` are projected in world axes
(:func:`metric_tensor` with ``world``), at or below it they climb.  Climbing costs a force
transform (about 40 operations) per pair, the world projection one transform per body and a 6-vector product
(about 11) per pair.  Operations of ``M`` after CSE, climbing / world, casadi: puma560 400 / 601, iiwa 755 / 988
(mean path 4), chain:10 3,802 / 3,321 (5.5), chain:15 7,529 / 5,433 (8), chain:30 25,780 / 13,143 (15.5)."""


def path_lengths(placements: list[Placement]) -> int:
    """``Σ_j`` (joints on the path of ``j`` to the base, ``j`` included): the pairs of ``a`` that can be non-zero."""
    depth: list[int] = []
    for j in placements:
        depth.append(1 if j.parent is None else depth[j.parent] + 1)
    return sum(depth)


def world_axes(s: Sparse, bodies: list[BodyFrame]) -> list[tuple[Vec, Vec]]:
    """Each joint's motion ``S_j`` in world axes about the world origin: ``(u, o × u)`` revolute (``u`` its axis,
    ``o`` a point of it), ``(0, u)`` prismatic."""
    out = []
    for b in bodies:
        u = s.vec(b.axis)
        out.append((u, s.cross(s.vec(b.origin), u)) if b.revolute else (s.zero_vec, u))
    return out


def gravity_forces(s: Sparse, placements: list[Placement], composite: list[Inertia], g: Vec) -> tuple[list, list]:
    """(10.10) ``Q_γ`` of gravity on the composite body ``γ``: ``z·(h^c × g_γ)`` revolute, ``z·(m^c g_γ)``
    prismatic, with ``g_γ = Rᵀ g_parent`` the gravity vector in body ``γ``'s axes."""
    g_body, Q = [], []
    for j in placements:
        g_j = s.apply_T(j.R, g if j.parent is None else g_body[j.parent])
        g_body.append(g_j)
        ic = composite[j.index]
        Q.append(along(s, j, s.cross(ic.first_moment, g_j), s.scale(g_j, ic.mass)))
    return Q, g_body


def bias_forces(s: Sparse, placements: list[Placement], centres: list[tuple], qd: list, base_acceleration: Vec,
                external: list[tuple[int, Vec, Vec]]) -> tuple[list, object]:
    """Newton–Euler at ``q̈ = 0`` in body axes, with the base's acceleration ``v̇_0`` (``−g``:
    ``C(q, q̇) q̇ + g(q)``; a structural zero: ``h = C(q, q̇) q̇`` alone) and the external loads
    ``(i, f^e, n^e)`` (``− λ_ν ∂f^ν/∂q^γ``).  Each body's force and moment about its origin from its centre of
    mass, ``f = m (v̇ + ω̇ × c + ω × (ω × c))``, ``n = J_C ω̇ + ω × J_C ω + c × f`` (``centres``: ``m``, ``c``,
    ``J_C``): a URDF's ``J_C`` is mostly diagonal where ``Ī`` about the origin is full (iiwa: 742 backend
    operations in this pass with ``Ī``, fewer with ``J_C``)."""
    omega, omega_dot, v_dot, f, n = [], [], [], [], []
    for j in placements:                                           # outward: ω_i, ω̇_i, v̇_i of the body origin
        i, R, p, z = j.index, j.R, j.p, j.z
        w_p, wd_p, vd_p = (s.zero_vec, s.zero_vec, base_acceleration) if j.parent is None else \
            (omega[j.parent], omega_dot[j.parent], v_dot[j.parent])
        w_in = s.apply_T(R, w_p)
        wd = s.apply_T(R, wd_p)
        vd = s.apply_T(R, s.plus(vd_p, s.cross(wd_p, p), s.cross(w_p, s.cross(w_p, p))))
        if j.revolute:
            w = s.plus(w_in, s.scale(z, qd[i]))
            wd = s.plus(wd, s.scale(s.cross(w_in, z), qd[i]))
        else:
            w = w_in
            vd = s.plus(vd, s.scale(s.cross(w, z), 2 * qd[i]))
        omega.append(w)
        omega_dot.append(wd)
        v_dot.append(vd)
        m, c, J = centres[i]                                         # the force and moment of that motion
        f.append(s.scale(s.plus(vd, s.cross(wd, c), s.cross(w, s.cross(w, c))), m))
        n.append(s.plus(s.apply(J, wd), s.cross(w, s.apply(J, w)), s.cross(c, f[-1])))
    body = {"omega(i)": omega, "omega_dot(i)": omega_dot, "v_dot(i)": v_dot, "f_body(i)": list(f),
            "n_body(i)": list(n)}
    for i, f_e, n_e in external:                                   # (10.40) the cuts' reactions
        f[i], n[i] = s.minus(f[i], f_e), s.minus(n[i], n_e)
    joint, finish = joint_forces(s, placements, f, n)

    def inward() -> dict:                                          # f, n after the inward pass, when read
        finish()
        return {**body, "f(i)": f, "n(i)": n}

    return joint, inward


def joint_forces(s: Sparse, placements: list[Placement], f: list, n: list) -> tuple[list, object]:
    """The inward pass in place, ``f_p += R f``, ``n_p += R n + p × R f``, and each joint's share ``Sᵀ (n, f)``.
    Into a body at the base only its joint's share is formed (:class:`IntoBase`); ``finish()`` completes that
    body's ``f`` and ``n`` in place, for whoever reads them (the teaching pages)."""
    into_base, at_base = IntoBase(s, placements), []
    for j in reversed(placements):
        if j.parent is None:
            continue
        if placements[j.parent].parent is None:
            at_base.append((j, n[j.index], f[j.index]))
            continue
        n_parent, f_parent = to_parent(s, j, n[j.index], f[j.index])
        f[j.parent] = s.plus(f[j.parent], f_parent)
        n[j.parent] = s.plus(n[j.parent], n_parent)
    shares = [along(s, j, n[j.index], f[j.index]) for j in placements]
    for j, n_j, f_j in at_base:
        shares[j.parent] = s.add(shares[j.parent], into_base(j, n_j, f_j))

    def finish():                   # later than the formation: in its engine settings again (sympy's distribute)
        with s.backend.formation_context():
            for j, n_j, f_j in at_base:
                n_parent, f_parent = to_parent(s, j, n_j, f_j)
                f[j.parent], n[j.parent] = s.plus(f[j.parent], f_parent), s.plus(n[j.parent], n_parent)
        at_base.clear()

    return shares, finish


def reaction_forces(s: Sparse, placements: list[Placement], external: list[tuple[int, Vec, Vec]]) -> list:
    """(10.40) ``λ_ν ∂f^ν/∂q^γ``: the generalized forces of the cuts' loads ``(i, f^e, n^e)`` (body axes, about the
    body origin), carried to the base by the inward pass; ``None`` everywhere without cuts."""
    f, n = [s.zero_vec] * len(placements), [s.zero_vec] * len(placements)
    for i, f_e, n_e in external:
        f[i], n[i] = s.plus(f[i], f_e), s.plus(n[i], n_e)
    return joint_forces(s, placements, f, n)[0] if external else [None] * len(placements)


# -- the Coriolis matrix: spatial vectors in world axes about the world origin ------------------------------------
# A motion (ω, v) is the body's angular velocity and the velocity of its point at the world origin; a force (n, f) a
# moment about the world origin and a force.  There the composite quantities of a subtree are plain sums.

def motion_cross(s: Sparse, x: tuple[Vec, Vec], y: tuple[Vec, Vec]) -> tuple[Vec, Vec]:
    """``x × y = (ω × ω', ω × v' + v × ω')`` of two motions."""
    return s.cross(x[0], y[0]), s.plus(s.cross(x[0], y[1]), s.cross(x[1], y[0]))


def force_cross(s: Sparse, x: tuple[Vec, Vec], f: tuple[Vec, Vec]) -> tuple[Vec, Vec]:
    """``x ×* f = (ω × n + v × f, ω × f)`` of a motion and a force."""
    return s.plus(s.cross(x[0], f[0]), s.cross(x[1], f[1])), s.cross(x[0], f[1])


def power(s: Sparse, x: tuple[Vec, Vec], f: tuple[Vec, Vec]):
    """``xᵀ f = ω·n + v·f``."""
    return s.add(s.dot(x[0], f[0]), s.dot(x[1], f[1]))


def act(s: Sparse, inertia: Inertia, x: tuple[Vec, Vec]) -> tuple[Vec, Vec]:
    """``I x = (Ī ω + h × v, m v + ω × h)``; with ``m`` a structural zero, the action of a rate ``İ = (0, ḣ, Ī̇)``."""
    h = inertia.first_moment
    return s.plus(s.apply(inertia.rotational, x[0]), s.cross(h, x[1])), s.plus(s.scale(x[1], inertia.mass),
                                                                               s.cross(x[0], h))


def coriolis_matrix(s: Sparse, bodies: list[BodyFrame], S: list, qd: list) -> list:
    """``C[γ][α] = Σ_β Γ_αβ,γ q̇^β`` from the composite bodies, ``n²`` projections and no derivatives:

    ``C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k)`` with ``B_k = ½(İ_k + (I_k v_k)×̄*)`` — the factorization whose
    ``C`` is the Christoffel one (Echeandia & Wensing 2021; the one Pinocchio's ``computeCoriolisMatrix``
    evaluates).  With the subtree sums ``I^c_j``, ``İ^c_j`` and momentum ``H^c_j = Σ I_k v_k``, for ``γ`` on
    the path of ``α`` to the base ``C_γα = S_γ·F_α``, ``F_α = I^c_α Ṡ_α + ½(İ^c_α S_α + S_α ×* H^c_α)``, and for
    ``α`` on the path of ``γ`` ``C_γα = Ṡ_α·(I^c_γ S_γ) + S_α·½(İ^c_γ S_γ − S_γ ×* H^c_γ)``; ``Ṡ_j = v_λ(j) × S_j``.
    """
    n, half, two = len(bodies), s.backend.constant(1) / 2, s.backend.constant(2)
    Sdot, v = [], []
    own, rate, momentum = [], [], []
    for b in bodies:                                   # outward: Ṡ_j, v_j; each body's I, İ and I v
        i, S_j = b.index, S[b.index]
        v_parent = (s.zero_vec, s.zero_vec) if b.parent is None else v[b.parent]
        Sdot.append(motion_cross(s, v_parent, S_j))
        w, v_o = s.plus(v_parent[0], s.scale(S_j[0], qd[i])), s.plus(v_parent[1], s.scale(S_j[1], qd[i]))
        v.append((w, v_o))
        m, c, J = s.scalar(b.mass), s.vec(b.com), s.mat(b.inertia)
        own.append(about_origin(s, m, c, J))
        h = own[-1].first_moment
        c_dot = s.plus(v_o, s.cross(w, c))                              # the centre's velocity
        h_dot = s.scale(c_dot, m)
        wJ = tuple(s.cross(w, (J[0][l], J[1][l], J[2][l])) for l in range(3))   # ω × column l of J_C
        ch2 = s.mul(two, s.dot(c_dot, h))                                     # 2 ċ·h
        # Ī̇ = [ω]ₓJ − J[ω]ₓ + 2(ċ·h)1 − ċhᵀ − hċᵀ
        rate.append(Inertia(None, h_dot, symmetric(lambda k, l: s.sub(
            s.add(wJ[l][k], wJ[k][l], ch2 if k == l else None), s.add(s.mul(c_dot[k], h[l]), s.mul(h[k], c_dot[l]))))))
        momentum.append((s.plus(s.apply(J, w), s.cross(c, h_dot)), h_dot))  # (J ω + c × m ċ, m ċ)
    composite, composite_rate, composite_momentum = list(own), list(rate), list(momentum)
    for b in reversed(bodies):                         # inward: the subtree sums, in world axes
        if b.parent is not None:
            p = b.parent
            composite[p] = combined(s, composite[p], composite[b.index])
            composite_rate[p] = combined(s, composite_rate[p], composite_rate[b.index])
            composite_momentum[p] = (s.plus(composite_momentum[p][0], composite_momentum[b.index][0]),
                                     s.plus(composite_momentum[p][1], composite_momentum[b.index][1]))
    C = [[None] * n for _ in range(n)]
    for b in bodies:
        j = b.index
        P = act(s, composite[j], S[j])                                # I^c_j S_j
        A = act(s, composite_rate[j], S[j])                           # İ^c_j S_j
        X = force_cross(s, S[j], composite_momentum[j])               # S_j ×* H^c_j
        IcSdot = act(s, composite[j], Sdot[j])
        F = tuple(s.plus(IcSdot[k], s.scale(s.plus(A[k], X[k]), half)) for k in range(2))
        Q = tuple(s.scale(s.minus(A[k], X[k]), half) for k in range(2))
        C[j][j] = power(s, S[j], F)
        k = b.parent
        while k is not None:                                          # k on the path of j to the base
            C[k][j] = power(s, S[k], F)
            C[j][k] = s.add(power(s, Sdot[k], P), power(s, S[k], Q))
            k = bodies[k].parent
    return C


def external_loads(s: Sparse, robot: Robot, backend: Backend, bodies: list[BodyFrame],
                   x: Coordinates) -> list[tuple[int, Vec, Vec]]:
    """(10.40) each cut's force ``F_c`` at ``P`` and couple ``M_c`` (world axes) on body ``i``, in body axes about
    its origin: ``f^e = R_iᵀ F_c``, ``n^e = R_iᵀ (M_c + (r_P − o_i) × F_c)``."""
    loads = []
    for cut in cut_reactions(robot, backend, bodies, x.q, x.lam):
        b = bodies[cut.body]
        R, force = s.mat(b.R), s.vec(cut.force)
        arm = s.minus(s.vec(cut.point), s.vec(b.position))
        loads.append((cut.body, s.apply_T(R, force), s.apply_T(R, s.plus(s.vec(cut.moment), s.cross(arm, force)))))
    return loads


class Method(FormationMethod):
    name = "crba"
    title = "Composite rigid bodies (Walker–Orin): a from the subtrees' inertias, the rest by Newton–Euler at q̈ = 0"
    equations = ("10.8", "10.9", "10.10", "10.40")
    own_routes = ("mhg",)

    def _form(self, robot: Robot, backend: Backend) -> Formed:
        return self._composite(robot, backend, own_mhg=False)

    def _form_for(self, robot: Robot, backend: Backend, target: str) -> Formed | None:
        """``M = aᵀ``, ``h`` by the pass at ``q̈ = 0`` without gravity, ``g = −Q`` of the composite bodies."""
        return self._composite(robot, backend, own_mhg=True)

    def _composite(self, robot: Robot, backend: Backend, own_mhg: bool) -> Formed:
        """The formation; with ``own_mhg`` the bias is ``h − Q`` (``M``, ``h``, ``g`` apart, the ``mhg`` target),
        else one pass at ``q̈ = 0`` with gravity (the smaller equations, every other target)."""
        nq = robot.dof
        x = coordinates(backend, nq, robot.constraint_rows)
        bodies = forward_kinematics(robot, backend, x.q)
        s = Sparse(backend)
        placements = [Placement.of(s, b) for b in bodies]
        g = s.vec(gravity(robot, backend))

        own = [body_inertia(s, b) for b in bodies]
        centres = [body_centre(s, b) for b in bodies]
        composite = composite_inertias(s, placements, own)
        world = path_lengths(placements) > WORLD_AXES_DEPTH * nq
        axes = world_axes(s, bodies) if world else None
        a, columns = metric_tensor(s, placements, composite, (bodies, axes) if world else None)   # (10.8)
        rotors, friction = rotor_inertias(robot, backend), joint_friction(robot, backend, x.qd)
        for gamma, inertia in rotors.items():                                # a rotor on joint γ: I_a on a_γγ
            a[gamma][gamma] = s.add(a[gamma][gamma], s.scalar(inertia))
        Q, g_body = gravity_forces(s, placements, composite, g)              # (10.10)
        external = external_loads(s, robot, backend, bodies, x)              # (10.40)
        if own_mhg:
            h, passes = bias_forces(s, placements, centres, x.qd, s.zero_vec, [])   # C q̇
            h = [s.add(h[k], friction.get(k)) for k in range(nq)]                   # + D: the joints' friction
            reaction = reaction_forces(s, placements, external)                    # λ_ν ∂f^ν/∂q^γ
            bias = [s.sub(s.sub(h[k], Q[k]), reaction[k]) for k in range(nq)]       # C q̇ + D + g − λ ∂f/∂q
        else:
            bias, passes = bias_forces(s, placements, centres, x.qd, s.neg(g), external)   # C q̇ + g (− λ ∂f/∂q)
            bias = [s.add(bias[k], friction.get(k)) for k in range(nq)]                # + D

        # (10.9) E_γ = Σ_α a_αγ q̈^α + C q̇ + g − τ_γ; of M, h, g alone the harness writes it (mhg_residuals)
        residuals = None if own_mhg and not robot.constraints else \
            [s.out(s.add(*(s.mul(a[alpha][gamma], x.qdd[alpha]) for alpha in range(nq)), bias[gamma]))
             - x.tau[gamma] for gamma in range(nq)]

        def inertias(Is):
            return [Inertia(s.out(I.mass), s.out_vec(I.first_moment), s.out_mat(I.rotational)) for I in Is]

        def written_out() -> dict:                      # for the teaching pages, when they read them
            out = {"I(i)": inertias(own), "I^c(i)": inertias(composite),
                   "I^c S(i)": [(s.out_vec(n), s.out_vec(f)) for n, f in columns],
                   "g(i)": [s.out_vec(v) for v in g_body],
                   **{name: [s.out_vec(v) for v in vs] for name, vs in passes().items()},
                   "bias": [s.out(e) for e in bias], "a in world axes": world,
                   **joint_dynamics_intermediates(rotors, friction)}
            if external:
                out["external (i, f_e, n_e)"] = [(i, s.out_vec(f_e), s.out_vec(n_e)) for i, f_e, n_e in external]
            return out

        intermediates = Intermediates(written_out)
        metric = [[s.out(e) for e in row] for row in a]
        forces = [s.out(e) for e in Q]
        return Formed(
            method=self.name, robot=robot, backend=backend, coordinates=x, residuals=residuals,
            metric_tensor=metric, christoffel=None, generalized_forces=forces, intermediates=intermediates,
            mhg=MHG([[metric[alpha][gamma] for alpha in range(nq)] for gamma in range(nq)],   # M = aᵀ, h, g = −Q
                    [s.out(e) for e in h], [-e for e in forces]) if own_mhg else None,
            coriolis=lambda: self._coriolis(s, bodies, axes, x.qd, intermediates),                     # (10.6)
        )

    @staticmethod
    def _coriolis(s: Sparse, bodies: list[BodyFrame], axes: list | None, qd: list, intermediates: dict) -> list:
        """:func:`coriolis_matrix` when it is first asked for; the world axes it used go to the intermediates."""
        axes = axes or world_axes(s, bodies)
        intermediates["S(i) world"] = [(s.out_vec(u), s.out_vec(w)) for u, w in axes]
        return [[s.out(e) for e in row] for row in coriolis_matrix(s, bodies, axes, qd)]

    def steps(self, formed: Formed) -> list[Step]:
        """The bodies' and the composite bodies' inertias, the columns ``I^c S``, the metric tensor climbing to the
        base, gravity on the composite bodies, and the bias pass at ``q̈ = 0``; for a cut chain its external load."""
        it = formed.intermediates
        columns = it["I^c S(i)"]

        def inertias(key, label):
            out = []
            for i, I in enumerate(it[key]):
                out += [Quantity(f"m{label}_{i + 1}", rf"m^{{{label}}}_{{{i + 1}}}", I.mass),
                        Quantity(f"h{label}_{i + 1}", rf"\vec h^{{{label}}}_{{{i + 1}}}", vector(I.first_moment)),
                        Quantity(f"Ī{label}_{i + 1}", rf"\bar I^{{{label}}}_{{{i + 1}}}", matrix(I.rotational.rows))]
            return out

        steps = [
            Step("The bodies' inertias", "",
                 "Each body's ten parameters about its own origin, in its axes: m_i, h_i = m_i c_i, Ī_i = J_Ci + "
                 "m_i [c_i]ₓ[c_i]ₓᵀ.", inertias("I(i)", "")),
            Step("Composite rigid bodies", "(10.8)",
                 "Inward: I^c_i = I_i + Σ_children ⁱX_k* I^c_k ᵏX_i, the subtree of body i frozen into one body.",
                 inertias("I^c(i)", "c")),
            Step("Columns of the metric tensor", "(10.8)",
                 "F = I^c_α S_α, the spatial force (moment n, force f) that drives the composite body α at unit "
                 "q̈^α: (Ī z, z × h) revolute, (h × z, m z) prismatic.",
                 [Quantity(f"n_{a + 1}", rf"\vec n_{{{a + 1}}}", vector(n)) for a, (n, _) in enumerate(columns)]
                 + [Quantity(f"f_{a + 1}", rf"\vec f_{{{a + 1}}}", vector(f)) for a, (_, f) in enumerate(columns)]),
            Step("Metric tensor", "(10.8)",
                 "F moves once to world axes about the world origin (f ← R_α f, n ← R_α n + o_α × f) and is "
                 "projected there on the world axis S_γ = (u_γ, o_γ × u_γ) of every joint of its path: "
                 "a_αγ = S_γ·(I^c_α S_α), zero off the paths to the base (the paths are long: one transform per "
                 "body is cheaper than one per pair)." if it["a in world axes"] else
                 "F climbs to the base, f ← R f, n ← R n + p × f, projected on each joint's axis on the way: "
                 "a_αγ = S_γᵀ ᵞX_α* I^c_α S_α (zero off the paths to the base).",
                 [Quantity("a", "a", matrix(formed.metric_tensor))]),
            Step("Generalized forces of gravity", "(10.10)",
                 "Q_γ = z·(h^c_γ × g_γ) (revolute) or z·(m^c_γ g_γ) (prismatic), g_γ the gravity in body γ's axes.",
                 [Quantity("Q", "Q", matrix(formed.generalized_forces))]),
            *joint_dynamics_step(formed, "A rotor on joint γ turns about S_γ alone: I_a on a_γγ and nowhere else. The "
                                 "friction of joint γ, D_γ = f_v q̇^γ + f_c sgn q̇^γ, is a torque across the joint "
                                 "that the drive overcomes: b_γ gains D_γ.", "(10.8), (10.10)"),
            Step("The rest by Newton–Euler at q̈ = 0", "(10.9)",
                 "ω_i, ω̇_i, v̇_i outward (gravity as the base's acceleration −g), f_i, n_i inward: the bias "
                 "b_γ = ΣΣ Γ_αβ,γ q̇^α q̇^β − Q_γ; the equations Σ a q̈ + b = τ.",
                 per_coordinate(it["bias"], "b_{}", r"b_{{{}}}")),
        ]
        C = formed.coriolis_matrix                          # formed now if not yet: its world axes come with it
        steps.append(Step(
            "Coriolis matrix from the composite bodies", "(10.6)",
            "In world axes about the world origin, with the subtree sums I^c_j, İ^c_j and momentum H^c_j = Σ I_k v_k: "
            "C_γα = S_γ·F_α on the path of α, F_α = I^c_α Ṡ_α + ½(İ^c_α S_α + S_α ×* H^c_α); "
            "C_γα = Ṡ_α·(I^c_γ S_γ) + S_α·½(İ^c_γ S_γ − S_γ ×* H^c_γ) below it; Ṡ_j = v_λ(j) × S_j. "
            "C q̇ = b + Q, and C_γα = Σ_β Γ_αβ,γ q̇^β without forming Γ.",
            [Quantity(f"S_{j + 1}", rf"S_{{{j + 1}}}", vector((*u, *w))) for j, (u, w) in enumerate(it["S(i) world"])]
            + [Quantity("C", "C", matrix(C))]))
        if constrained(formed):
            quantities, used = [], set()
            for i, f_e, n_e in it.get("external (i, f_e, n_e)", []):
                tag = unique(f"{i + 1}", used)
                quantities += [Quantity(f"f_e({tag})", rf"\vec f_{{e({tag})}}", vector(f_e)),
                               Quantity(f"n_e({tag})", rf"\vec n_{{e({tag})}}", vector(n_e))]
            steps.append(Step(
                "The cut's reaction as an external load", "(10.40)",
                f"Where {describe_cuts(formed.robot)}, the cut's force F_c at P and couple M_c (the multipliers λ_ν) "
                "load the bias pass from outside, in body axes about the origin: f_e = R_iᵀ F_c, n_e = R_iᵀ ( M_c + "
                "(r_P − o_i) × F_c ); so b carries −λ_ν ∂f^ν/∂q^γ.", quantities))
        return steps
