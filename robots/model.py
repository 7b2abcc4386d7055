"""The robot model every part of eombench reads: a kinematic tree of rigid bodies.

One coordinate ``q^alpha`` per moving joint (handout, chapter 10: an open chain
``V_1 ... V_n`` on a fixed base).  ``links[0]`` is the fixed base; joint ``k``
moves ``links[k + 1]`` relative to ``links[joints[k].parent]`` (parents by index,
as Featherstone's ``lambda(i)``, so trees fit as well as chains).

Every parameter may be a Python number or a sympy expression: a *parametric*
robot (``m1, l1, ...``) carries default values for its symbols in
:attr:`Robot.parameters`, so that numeric engines can evaluate it
(:meth:`Robot.numeric`) and exact checks can use rationals (:meth:`Robot.exact`).

The model is read-only; loaders (URDF, DH) build it, exporters (URDF without
meshes, MJCF) write it, and :func:`merge_fixed_joints` folds fixed joints into
their parent link so that there is exactly one coordinate per moving joint.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp

from eombench.robots.constraints import check_structure
from eombench.robots.types import Mat3, ModelError, Scalar, Vec3

REVOLUTE = "revolute"
PRISMATIC = "prismatic"
FIXED = "fixed"
JOINT_TYPES = (REVOLUTE, PRISMATIC, FIXED)

IDENTITY3: Mat3 = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
ZERO3: Vec3 = (0, 0, 0)
STANDARD_GRAVITY: Vec3 = (0, 0, -9.81)


# ---------------------------------------------------------------------------
# Small exact-or-symbolic 3-D algebra on tuples (model-level only; the methods
# use the backend algebra layer in ``eombench.methods.algebra``).
# ---------------------------------------------------------------------------


def _matmul(A: Mat3, B: Mat3) -> Mat3:
    return tuple(tuple(sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)) for i in range(3))


def _matvec(A: Mat3, v: Vec3) -> Vec3:
    return tuple(sum(A[i][k] * v[k] for k in range(3)) for i in range(3))


def _transpose(A: Mat3) -> Mat3:
    return tuple(tuple(A[j][i] for j in range(3)) for i in range(3))


def _add(u: Vec3, v: Vec3) -> Vec3:
    return tuple(a + b for a, b in zip(u, v))


def _sub(u: Vec3, v: Vec3) -> Vec3:
    return tuple(a - b for a, b in zip(u, v))


def _scale(s: Scalar, v: Vec3) -> Vec3:
    return tuple(s * a for a in v)


def _is_symbolic(x: Scalar) -> bool:
    return isinstance(x, sp.Basic) and not x.is_Number


def _cos(x):
    return sp.cos(x) if isinstance(x, sp.Basic) else math.cos(x)


def _sin(x):
    return sp.sin(x) if isinstance(x, sp.Basic) else math.sin(x)


def rotation_rpy(roll: Scalar, pitch: Scalar, yaw: Scalar) -> Mat3:
    """URDF fixed-axis roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Exact zeros stay exact zeros, so ``rpy = 0 0 0`` gives the identity.
    """
    def rot(axis: int, angle) -> Mat3:
        if angle == 0:
            return IDENTITY3
        c, s = _cos(angle), _sin(angle)
        if axis == 0:
            return ((1, 0, 0), (0, c, -s), (0, s, c))
        if axis == 1:
            return ((c, 0, s), (0, 1, 0), (-s, 0, c))
        return ((c, -s, 0), (s, c, 0), (0, 0, 1))

    return _matmul(rot(2, yaw), _matmul(rot(1, pitch), rot(0, roll)))


def rpy_from_rotation(R: Mat3) -> Vec3:
    """Inverse of :func:`rotation_rpy` for numeric ``R`` (as URDF writers need).

    Accurate to rounding also near gimbal lock (pitch close to ±pi/2): yaw is
    read off the first column, then roll and pitch from ``Rz(-yaw) R = Ry Rx``,
    whose entries used are of order one.
    """
    R = [[float(x) for x in row] for row in R]
    yaw = math.atan2(R[1][0], R[0][0])  # any yaw at exact gimbal lock (atan2(0, 0) = 0)
    c, s = math.cos(yaw), math.sin(yaw)
    cos_pitch = c * R[0][0] + s * R[1][0]
    pitch = math.atan2(0.0 - R[2][0], cos_pitch)  # 0.0 - x: no "-0.0" in written files
    roll = math.atan2(s * R[0][2] - c * R[1][2], c * R[1][1] - s * R[0][1])
    return (roll, pitch, yaw)


def quaternion_from_rotation(R: Mat3) -> tuple[float, float, float, float]:
    """Unit quaternion ``(w, x, y, z)`` of a numeric rotation matrix (for MJCF)."""
    m = [[float(x) for x in row] for row in R]
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        w, x, y, z = (m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s
    elif m[1][1] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        w, x, y, z = (m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        w, x, y, z = (m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def _is_exact_rational(x) -> bool:
    return isinstance(x, int) or (isinstance(x, sp.Basic) and x.is_Rational)


def exact_rotation(R: Mat3) -> Mat3:
    """An exactly orthogonal rational matrix within rounding of the numeric rotation ``R``.

    Symbolic or already exactly orthogonal matrices are returned unchanged.
    From the unit quaternion ``(w, x, y, z)`` with rational components (not
    exactly unit), ``R = Q / (w² + x² + y² + z²)`` with ``Q`` the usual quadratic
    form is exactly orthogonal.
    """
    if any(_is_symbolic(x) for row in R for x in row):
        return R
    if all(_is_exact_rational(x) for row in R for x in row):
        M = sp.Matrix(R)
        if M.T * M == sp.eye(3) and M.det() == 1:
            return R
    w, x, y, z = (sp.Rational(c) for c in quaternion_from_rotation(R))
    n = w * w + x * x + y * y + z * z
    Q = ((w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)),
         (2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)),
         (2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z))
    return tuple(tuple(q / n for q in row) for row in Q)


def exact_unit_vector(v: Vec3) -> Vec3:
    """An exactly unit rational vector within rounding of the numeric unit vector ``v``.

    Uses the rational parametrisation of the sphere (inverse stereographic
    projection from the pole farther from ``v``); symbolic or already exactly
    unit vectors are returned unchanged.
    """
    if any(_is_symbolic(x) for x in v):
        return v
    if all(_is_exact_rational(x) for x in v) and sum(sp.Rational(x) ** 2 for x in v) == 1:
        return v
    f = [float(x) for x in v]
    sign = -1 if f[2] > 0 else 1              # project from the pole (0, 0, sign)
    u1 = sp.Rational(f[0] / (1.0 - sign * f[2]))
    u2 = sp.Rational(f[1] / (1.0 - sign * f[2]))
    d = u1 * u1 + u2 * u2 + 1
    return (2 * u1 / d, 2 * u2 / d, sign * (1 - 2 / d))


# ---------------------------------------------------------------------------
# The data model
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Link:
    """A rigid body: mass ``m_i``, centre of mass ``C_i`` and the inertia tensor
    about ``C_i``, both in the link frame (the frame right after its joint)."""

    name: str
    mass: Scalar = 0
    com: Vec3 = ZERO3
    inertia: Mat3 = ((0, 0, 0), (0, 0, 0), (0, 0, 0))


@dataclass(frozen=True)
class Joint:
    """A joint: fixed placement ``origin`` (rotation, translation) of the joint
    frame in the parent link frame, then motion along/about the unit ``axis``
    given in the joint frame (URDF semantics).

    ``parent`` and ``child`` are link indices; ``lower``/``upper`` are optional
    limits used only to sample states.

    What the joint adds to the rigid bodies (THEORY.md, "Armature and friction"; zero by default, and a joint
    without them forms exactly the equations of the rigid bodies alone):

    ``armature``
        ``I_a = G² I_m``, the reflected inertia of a rotor of inertia ``I_m`` geared by ``G`` on the joint
        (kg m² for a revolute joint, kg for a prismatic one): it adds to the diagonal entry ``a_γγ`` of the metric
        tensor (10.8) of its coordinate, a constant, so that it changes no Christoffel symbol (8.20).  MJCF
        ``armature``, Pinocchio's ``model.armature``, Drake's reflected inertia (``drake:rotor_inertia`` times
        ``drake:gear_ratio²``).
    ``damping``
        ``f_v``, viscous friction (N m s/rad, N s/m): the non-potential active force ``−f_v q̇^γ`` in ``Q_γ``
        (10.10).  MJCF ``damping``, URDF ``<dynamics damping>``.
    ``friction``
        ``f_c``, dry (Coulomb) friction (N m, N): ``−f_c sgn q̇^γ`` in ``Q_γ`` — the sign model, ``sgn 0 = 0``
        (:func:`~eombench.methods.kinematics.joint_friction` says why).  URDF ``<dynamics friction>``, MJCF
        ``frictionloss``.

    Each may be a number or a sympy expression (a parametric robot's symbol), as every other parameter.
    """

    name: str
    type: str
    parent: int
    child: int
    axis: Vec3 = (0, 0, 1)
    origin_rotation: Mat3 = IDENTITY3
    origin_xyz: Vec3 = ZERO3
    lower: float | None = None
    upper: float | None = None
    armature: Scalar = 0
    damping: Scalar = 0
    friction: Scalar = 0

    @property
    def is_revolute(self) -> bool:
        return self.type == REVOLUTE

    @property
    def is_prismatic(self) -> bool:
        return self.type == PRISMATIC

    @property
    def joint_dynamics(self) -> tuple[Scalar, Scalar, Scalar]:
        """``(armature, damping, friction)``: ``I_a``, ``f_v``, ``f_c``."""
        return self.armature, self.damping, self.friction


JOINT_DYNAMICS = ("armature", "damping", "friction")
"""The names of what a joint adds to the rigid bodies (:class:`Joint`), in the order of :attr:`Joint.joint_dynamics`:
``I_a``, ``f_v``, ``f_c``."""


@dataclass(frozen=True)
class DHRow:
    """One row of the Denavit–Hartenberg table a robot was read from (:func:`~eombench.robots.dh.from_dh`),
    as given: ``theta`` (revolute) or ``d`` (prismatic) is the offset added to the joint coordinate, and the
    centre of mass and the inertia about it are in DH link frame ``i`` of the table's convention."""

    type: str
    a: Scalar
    alpha: Scalar
    d: Scalar
    theta: Scalar
    mass: Scalar
    com: Vec3
    inertia: Mat3


@dataclass(frozen=True)
class DHTable:
    """A robot's Denavit–Hartenberg table: ``convention`` (``'standard'`` or ``'modified'``) and one
    :class:`DHRow` per joint, base to tip.  Kept for tools that read only DH tables."""

    convention: str
    rows: tuple[DHRow, ...]
    same_frames: bool = True
    """``False``: the table is the robot's equivalent DH description, attached to a robot read from
    another file (the catalogue's URDF PUMA 560 and ``puma560_dh.yaml``): same joints and joint
    coordinates, its own link frames.  A tool that reads it forms the same dynamics in the same ``q``
    — which the benchmark's check against the reference confirms or refutes, entry by entry."""

    def map_scalars(self, f) -> DHTable:
        vec = lambda v: tuple(f(x) for x in v)  # noqa: E731
        return replace(self, rows=tuple(
            replace(r, a=f(r.a), alpha=f(r.alpha), d=f(r.d), theta=f(r.theta), mass=f(r.mass), com=vec(r.com),
                    inertia=tuple(vec(row) for row in r.inertia)) for r in self.rows))


FREE_JOINT_PARTS: tuple[tuple[str, str, Vec3], ...] = (
    ("x", PRISMATIC, (1, 0, 0)), ("y", PRISMATIC, (0, 1, 0)), ("z", PRISMATIC, (0, 0, 1)),
    ("yaw", REVOLUTE, (0, 0, 1)), ("pitch", REVOLUTE, (0, 1, 0)), ("roll", REVOLUTE, (1, 0, 0)),
)
"""The six one-coordinate joints of a free joint, base to trunk: the trunk's position ``x, y, z`` in the world
(slides along the world axes), then its yaw, pitch and roll, ``R = Rz(ψ) Ry(θ) Rx(φ)`` (Z–Y–X Euler angles, each
about the axis of the frame the previous ones turned).  :mod:`eombench.robots.floating` builds them."""


@dataclass(frozen=True)
class FloatingBase:
    """A free joint between the world and the trunk: the six joints ``joints[0:6]`` of the robot
    (:data:`FREE_JOINT_PARTS`), with massless links between them, and the trunk ``links[6]``.

    ``name`` is the free joint's own name (the file's ``floating`` joint or ``<freejoint>``), which the
    exporters write and the engines' free joints carry; its six coordinates are ``<name>_x`` … ``<name>_roll``.
    The pitch ``θ = ±π/2`` is the parametrisation's singularity (yaw and roll turn about one axis there):
    form (10.9) holds everywhere else, and states are drawn with ``|θ| ≤``
    :data:`~eombench.robots.floating.PITCH_LIMIT`.
    """

    name: str

    @property
    def coordinates(self) -> int:
        return len(FREE_JOINT_PARTS)

    @property
    def trunk(self) -> int:
        """The link index of the trunk (the body the free joint moves)."""
        return len(FREE_JOINT_PARTS)


@dataclass(frozen=True)
class Robot:
    """A kinematic tree on a fixed or floating base, with one coordinate per moving joint.

    Invariants (checked by :func:`validate`): ``links[0]`` is the base (the world, for a floating robot);
    ``joints[k].child == k + 1`` and ``joints[k].parent <= k`` (topological
    order); every moving link has positive mass and a physically valid inertia, except massless links
    (exactly zero mass and inertia) that carry a moving joint: the links between the joints of one body
    (a free joint's six, an MJCF body's several).
    ``dh`` is the Denavit–Hartenberg table of a robot read from one (else ``None``);
    it is not part of the model's identity (links and joints are).
    """

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    gravity: Vec3 = STANDARD_GRAVITY
    parameters: dict = field(default_factory=dict, compare=False, hash=False)
    source: str = ""
    dh: DHTable | None = field(default=None, compare=False)
    constraints: tuple = ()
    """Holonomic constraints ``f^ν(q) = 0`` on the tree's coordinates (:mod:`eombench.robots.constraints`):
    joint couplings, loop closures, welds — the data of form (10.40).  Empty for an open tree."""
    assembly: tuple | None = field(default=None, compare=False)
    """A configuration on the constraint manifold (found by :func:`~eombench.robots.assembly.prepare`),
    or a hint for the search; ``None`` for an open tree."""
    snapped: int = field(default=0, compare=False)
    """How many rotation entries and positions of the files' float noise were put on their exact values when the
    robot was loaded (:mod:`eombench.robots.snapping`)."""
    base: FloatingBase | None = None
    """``None``: the base ``links[0]`` is fixed to the world.  A :class:`FloatingBase`: ``links[0]`` is the
    world, and the free joint's six coordinates come first (:mod:`eombench.robots.floating`)."""

    @property
    def floating(self) -> bool:
        """Whether the robot's base floats (a free joint to the world, six coordinates)."""
        return self.base is not None

    # -- sizes and structure -------------------------------------------------
    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(j.type for j in self.joints)

    def parent_body(self, i: int) -> int | None:
        """Index of the body (= coordinate) that carries body ``i``; ``None`` for the base."""
        p = self.joints[i].parent
        return None if p == 0 else p - 1

    def body_link(self, i: int) -> Link:
        """The link moved by joint ``i`` (body ``V_{i+1}`` of the handout)."""
        return self.links[self.joints[i].child]

    def ancestors(self, i: int) -> list[int]:
        """Bodies from the base to body ``i`` inclusive (the coordinates that move it)."""
        chain = []
        b: int | None = i
        while b is not None:
            chain.append(b)
            b = self.parent_body(b)
        return chain[::-1]

    @property
    def constraint_rows(self) -> int:
        """``m``: the number of independent constraint equations (multipliers ``λ_ν``)."""
        return sum(len(c.rows) for c in self.constraints)

    @property
    def mobility(self) -> int:
        """Degrees of freedom of the mechanism: coordinates minus independent constraint equations."""
        return self.dof - self.constraint_rows

    @property
    def is_serial(self) -> bool:
        return all(j.parent == k for k, j in enumerate(self.joints))

    def has_joint_dynamics(self, name: str | None = None) -> bool:
        """Whether any joint carries a non-zero ``name`` (one of :data:`JOINT_DYNAMICS`; any of them if ``None``)."""
        names = JOINT_DYNAMICS if name is None else (name,)
        return any(getattr(j, key) != 0 for j in self.joints for key in names)

    def rigid_bodies(self) -> Robot:
        """The robot without what its joints add (armature, damping, friction): its rigid bodies alone."""
        if not self.has_joint_dynamics():
            return self
        return replace(self, joints=tuple(replace(j, armature=0, damping=0, friction=0) for j in self.joints))

    def friction_forces(self, qd, *, viscous: bool = True, dry: bool = True) -> np.ndarray:
        """The joints' friction ``D_γ = f_v q̇^γ + f_c sgn q̇^γ`` at the float rates ``qd`` (``viscous``, ``dry``:
        which parts), for a numeric robot: what the numeric checks compare an engine's friction with (the
        symbolic one every method forms is :func:`eombench.methods.kinematics.joint_friction`)."""
        rates = np.asarray(qd, dtype=float)
        f_v = np.array([float(j.damping) if viscous else 0.0 for j in self.joints])
        f_c = np.array([float(j.friction) if dry else 0.0 for j in self.joints])
        return f_v * rates + f_c * np.sign(rates)

    # -- parameters ----------------------------------------------------------
    @property
    def symbols(self) -> set[sp.Symbol]:
        """The free symbols of all parameters (empty for a numeric robot)."""
        found: set[sp.Symbol] = set()
        for x in self._scalars():
            if isinstance(x, sp.Basic):
                found |= x.free_symbols
        return found

    @property
    def is_parametric(self) -> bool:
        return bool(self.symbols)

    def _scalars(self) -> Iterable[Scalar]:
        for link in self.links:
            yield link.mass
            yield from link.com
            for row in link.inertia:
                yield from row
        for j in self.joints:
            yield from j.axis
            yield from j.origin_xyz
            for row in j.origin_rotation:
                yield from row
            yield from j.joint_dynamics
        yield from self.gravity
        found = []
        for c in self.constraints:
            c.map_scalars(lambda x: found.append(x) or x)
        yield from found

    def map_scalars(self, f) -> Robot:
        """A copy with ``f`` applied to every parameter (masses, lengths, ...)."""
        vec = lambda v: tuple(f(x) for x in v)  # noqa: E731
        mat = lambda m: tuple(vec(r) for r in m)  # noqa: E731
        links = tuple(replace(k, mass=f(k.mass), com=vec(k.com), inertia=mat(k.inertia)) for k in self.links)
        joints = tuple(
            replace(j, axis=vec(j.axis), origin_xyz=vec(j.origin_xyz), origin_rotation=mat(j.origin_rotation),
                    armature=f(j.armature), damping=f(j.damping), friction=f(j.friction))
            for j in self.joints
        )
        dh = self.dh.map_scalars(f) if self.dh is not None else None
        return replace(self, links=links, joints=joints, gravity=vec(self.gravity), dh=dh,
                       constraints=tuple(c.map_scalars(f) for c in self.constraints))

    def numeric(self, values: dict | None = None) -> Robot:
        """The robot with every symbol replaced by a float (defaults from :attr:`parameters`).

        Raises :class:`ModelError` naming the symbols that have no value.
        """
        values = {**self.parameters, **(values or {})}
        missing = sorted(str(s) for s in self.symbols if s not in values)
        if missing:
            raise ModelError(f"no numeric value for parameter(s) {', '.join(missing)}; pass them in values",
                             source=self.name)
        subs = {s: sp.Float(v) if not isinstance(v, sp.Basic) else v for s, v in values.items()}

        def to_float(x):
            if isinstance(x, sp.Basic):
                return float(x.xreplace(subs).evalf(17))
            return float(x)

        return replace(self.map_scalars(to_float), parameters={})

    def exact(self) -> Robot:
        """The robot with exact rational parameters, and exactly rigid.

        Every float becomes the exact rational it stands for, and so does every exact irrational number
        (``cos(pi/7)``: the rational of its double; rotations are then made exactly orthogonal as
        below, so the exact model stays within rounding of the given one).  A float rotation
        matrix or unit axis is not exactly orthogonal or unit, and a model that
        is not exactly rigid breaks the identities the equivalence check tests
        exactly (e.g. Γ = Christoffel symbols of a, at 1e-19).  So each numeric
        rotation is replaced by the exactly orthogonal rational matrix of its
        rationalized quaternion, and each numeric axis by the exactly unit
        rational vector of its rationalized stereographic projection — both
        within rounding (~1e-16) of the float model.
        """
        def to_exact(x):
            if isinstance(x, float):
                return sp.Rational(x)
            if isinstance(x, int):
                return sp.Integer(x)
            if isinstance(x, sp.Basic):
                if not x.free_symbols and not x.is_Rational:     # cos(pi/7), sqrt(2): the rational of its double
                    return sp.Rational(float(x))
                return x.xreplace({f: sp.Rational(float(f)) for f in x.atoms(sp.Float)})
            return x

        exact = self.map_scalars(to_exact)
        # Exactly symmetric inertias: a tensor rotated or moved in floats (R J Rᵀ, Steiner's theorem on merged links)
        # is symmetric to rounding only, and its exact rationals would break the symmetry of a exactly.
        links = tuple(replace(link, inertia=tuple(tuple((link.inertia[i][j] + link.inertia[j][i]) / 2 for j in range(3))
                                                  for i in range(3)))
                      if any(link.inertia[i][j] != link.inertia[j][i] for i in range(3) for j in range(i)) else link
                      for link in exact.links)
        exact = replace(exact, links=links)
        joints = tuple(replace(j, origin_rotation=exact_rotation(j.origin_rotation), axis=exact_unit_vector(j.axis))
                       for j in exact.joints)
        constraints = tuple(replace(c, rotation1=exact_rotation(c.rotation1), rotation2=exact_rotation(c.rotation2))
                            if hasattr(c, "rotation1") else c for c in exact.constraints)
        return replace(exact, joints=joints, constraints=constraints)

    def describe(self) -> dict:
        return {
            "name": self.name,
            "dof": self.dof,
            "joint_types": "".join("R" if t == REVOLUTE else "P" for t in self.joint_types),
            "parametric": self.is_parametric,
            "source": self.source,
            "constraints": [{"name": c.name, "kind": c.kind, "rows": len(c.rows)} for c in self.constraints],
            "mobility": self.mobility,
            "base": "floating" if self.floating else "fixed",
        }


# ---------------------------------------------------------------------------
# Fixed-joint merging
# ---------------------------------------------------------------------------


def combine_inertials(links: Sequence[tuple[Link, Mat3, Vec3]]) -> tuple[Scalar, Vec3, Mat3]:
    """Mass, centre of mass and central inertia of rigidly joined bodies.

    Each entry is ``(link, R, p)``: the link and the placement of its frame in
    the common frame.  Inertias are moved to the common centre of mass with the
    parallel-axis (Steiner) theorem ``J_C = Σ R J_i Rᵀ + m_i (|d|² I − d dᵀ)``.
    """
    mass = sum(link.mass for link, _, _ in links)
    if mass == 0:
        return 0, ZERO3, ((0, 0, 0), (0, 0, 0), (0, 0, 0))
    centres = [_add(p, _matvec(R, link.com)) for link, R, p in links]
    com = _scale(1 / mass if not isinstance(mass, sp.Basic) else 1 / mass,
                 tuple(sum(link.mass * c[k] for (link, _, _), c in zip(links, centres)) for k in range(3)))
    inertia = [[0] * 3 for _ in range(3)]
    for (link, R, _), c in zip(links, centres):
        rotated = _matmul(R, _matmul(link.inertia, _transpose(R)))
        d = _sub(c, com)
        dd = sum(x * x for x in d)
        for a in range(3):
            for b in range(3):
                inertia[a][b] += rotated[a][b] + link.mass * ((dd if a == b else 0) - d[a] * d[b])
    return mass, com, tuple(tuple(r) for r in inertia)


def merge_fixed_joints(links: Sequence[Link], joints: Sequence[Joint]) -> tuple[tuple[Link, ...], tuple[Joint, ...]]:
    """Fold every fixed joint's child into its parent link (:func:`merge_fixed_joints_with_placements`
    without the placements)."""
    merged_links, merged_joints, _ = merge_fixed_joints_with_placements(links, joints)
    return merged_links, merged_joints


def merge_fixed_joints_with_placements(links: Sequence[Link], joints: Sequence[Joint]) \
        -> tuple[tuple[Link, ...], tuple[Joint, ...], dict[int, tuple[int, Mat3, Vec3]]]:
    """Fold every fixed joint's child into its parent link.

    Input: links (``links[0]`` the root) and joints in any order with parent and
    child as link indices.  Output: links and joints renumbered so that joint
    ``k`` moves link ``k + 1`` and parents come first.  Mass, centre of mass and
    inertia of merged links are combined exactly (:func:`combine_inertials`),
    and joints hanging below a merged link get their origin composed with the
    fixed placement, so the kinematics and the mass matrix are unchanged.
    The third result maps each original link index reached from the root to
    ``(carrier, R, p)``: the new index of the link it was merged into and the
    placement of its frame in the carrier's frame (a point ``x`` of the
    original link is ``p + R x`` in the carrier), to move points fixed in
    links (constraint anchors, sites) along.
    """
    placements: dict[int, tuple[int, Mat3, Vec3]] = {}
    children: dict[int, list[Joint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)

    # Each original link belongs to a "carrier" (a link that stays), placed in it by (R, p).
    new_links: list[tuple[int, list[tuple[Link, Mat3, Vec3]]]] = []
    new_joints: list[tuple[Joint, int, Mat3, Vec3]] = []  # joint, new parent index, placement of old parent in carrier

    # Depth first, children in their order, with an explicit stack instead of recursion: a chain of
    # thousands of fixed joints (sensor frames) is as deep as it is long.  A task is a link to place in
    # its carrier, or a joint to follow from its parent's placement.
    new_links.append((0, []))
    stack: list[tuple] = [("link", 0, 0, IDENTITY3, ZERO3)]
    while stack:
        task = stack.pop()
        if task[0] == "link":
            _, old_link, carrier, R, p = task
            new_links[carrier][1].append((links[old_link], R, p))
            placements[old_link] = (carrier, R, p)
            stack.extend(("joint", j, carrier, R, p) for j in reversed(children.get(old_link, [])))
            continue
        _, j, carrier, R, p = task
        # Placement of the joint frame in the carrier frame.
        Rj = _matmul(R, j.origin_rotation)
        pj = _add(p, _matvec(R, j.origin_xyz))
        if j.type == FIXED:
            stack.append(("link", j.child, carrier, Rj, pj))
        else:
            new_links.append((j.child, []))
            new_index = len(new_links) - 1
            new_joints.append((replace(j, origin_rotation=Rj, origin_xyz=pj), carrier, new_index))
            stack.append(("link", j.child, new_index, IDENTITY3, ZERO3))

    out_links = []
    for old_index, parts in new_links:
        if len(parts) == 1 and parts[0][1] is IDENTITY3 and parts[0][2] is ZERO3:
            out_links.append(parts[0][0])
            continue
        mass, com, inertia = combine_inertials(parts)
        out_links.append(Link(links[old_index].name, mass, com, inertia))
    out_joints = tuple(replace(j, parent=parent, child=child) for j, parent, child in new_joints)
    return tuple(out_links), out_joints, placements


# ---------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------


def _num(x) -> float | None:
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def check_inertial(link: Link, *, source: str | None = None, element: str | None = None) -> None:
    """Positive mass and a symmetric positive definite inertia obeying the
    triangle inequality (``I_xx + I_yy >= I_zz`` for the principal moments).

    Symbolic entries are checked only where they are numbers.
    """
    element = element or f"link '{link.name}'"
    m = _num(link.mass)
    if m is not None and not m > 0:
        raise ModelError(f"mass {m:g} is not positive; a moving link needs a positive mass", source=source,
                         element=element)
    J = link.inertia
    numeric = [[_num(x) for x in row] for row in J]
    if any(x is None for row in numeric for x in row):
        return

    A = np.array(numeric, dtype=float)
    scale = max(1e-300, float(np.max(np.abs(A))))
    if not np.allclose(A, A.T, rtol=0, atol=1e-12 * scale):
        raise ModelError("inertia tensor is not symmetric", source=source, element=element)
    w = np.linalg.eigvalsh(0.5 * A + 0.5 * A.T)  # not 0.5 * (A + A.T): no overflow near the largest double
    if not w[0] > 0:
        raise ModelError("inertia tensor is not positive definite "
                         f"(principal moments {', '.join(f'{x:.6g}' for x in w)})",
                         source=source, element=element)
    tol = 1e-9 * w[-1]
    if w[0] + w[1] < w[2] - tol:
        raise ModelError(
            f"inertia tensor breaks the triangle inequality: principal moments {w[0]:.6g} + {w[1]:.6g} < {w[2]:.6g}",
            source=source, element=element)


def validate(robot: Robot) -> Robot:
    """Check the invariants of :class:`Robot`; return it unchanged or raise :class:`ModelError`."""
    src = robot.source or robot.name
    if not robot.joints:
        raise ModelError("the robot has no moving joint; give a model with at least one revolute or prismatic "
                         "joint", source=src)
    free = _check_free_joint(robot, src) if robot.floating else 0
    carriers = {j.parent for j in robot.joints}
    for k, j in enumerate(robot.joints):
        el = f"joint '{j.name}'"
        if j.type not in (REVOLUTE, PRISMATIC):
            raise ModelError(f"joint type '{j.type}' is not a moving joint (revolute or prismatic)", source=src,
                             element=el)
        if j.child != k + 1 or not 0 <= j.parent <= k:
            raise ModelError("joints are not in topological order (joint k must move link k+1 below it)",
                             source=src, element=el)
        axis = [_num(a) for a in j.axis]
        if all(a is not None for a in axis) and abs(math.fsum(a * a for a in axis) - 1.0) > 1e-9:
            raise ModelError(f"axis {tuple(axis)} is not a unit vector", source=src, element=el)
        check_joint_dynamics(j, source=src)
        if k + 1 >= free and not _joint_frame_link(robot, j.child, carriers):
            check_inertial(robot.links[j.child], source=src)
    if robot.constraints:
        check_structure(robot)
    return robot


def check_joint_dynamics(joint: Joint, *, source: str | None = None, element: str | None = None) -> None:
    """A joint's armature, damping and dry friction are finite and not negative (where they are numbers): a
    negative armature can make ``a`` indefinite, a negative friction would feed the motion energy."""
    element = element or f"joint '{joint.name}'"
    for key, what in zip(JOINT_DYNAMICS, ("armature (reflected rotor inertia)", "damping (viscous friction)",
                                          "dry friction")):
        value = _num(getattr(joint, key))
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ModelError(f"{key} {value:g} is not a finite non-negative number; give the joint's {what} as one "
                             "(0 for none)", source=source, element=element)


def _joint_frame_link(robot: Robot, link: int, carriers: set[int]) -> bool:
    """A massless link between two joints of one body (an MJCF body with several joints, composed as nested
    links): exactly zero mass and inertia, and a moving joint below it, whose coordinate moves the mass."""
    body = robot.links[link]
    return link in carriers and body.mass == 0 and all(x == 0 for row in body.inertia for x in row)


def _check_free_joint(robot: Robot, source: str) -> int:
    """A floating robot's first six joints are its free joint (:data:`FREE_JOINT_PARTS`); returns 6."""
    parts = len(FREE_JOINT_PARTS)
    element = f"free joint '{robot.base.name}'"
    if robot.dof < parts:
        raise ModelError(f"a floating base needs its {parts} free-joint coordinates, the robot has {robot.dof}",
                         source=source, element=element)
    for k, (part, kind, axis) in enumerate(FREE_JOINT_PARTS):
        j = robot.joints[k]
        if (j.type, tuple(j.axis), j.parent, j.origin_rotation, tuple(j.origin_xyz)) != (kind, axis, k, IDENTITY3,
                                                                                         ZERO3):
            raise ModelError(f"joint {k + 1} ('{j.name}') is not the free joint's {part} coordinate (a {kind} joint "
                             f"along {axis} from link {k}, no placement); build floating robots with "
                             "eombench.robots.floating.make_floating", source=source, element=element)
        if k and (robot.links[k].mass != 0 or any(x != 0 for row in robot.links[k].inertia for x in row)):
            raise ModelError(f"link '{robot.links[k].name}' between the free joint's coordinates must be massless",
                             source=source, element=element)
    return parts


def normalized_axis(axis: Sequence[Scalar], *, source: str | None = None, element: str | None = None) -> Vec3:
    """The unit vector along ``axis`` (numeric axes are normalized, symbolic ones kept)."""
    if any(_is_symbolic(a) for a in axis):
        return tuple(axis)
    n = math.hypot(*(float(a) for a in axis))  # no overflow or underflow of the squares
    if n == 0 or not math.isfinite(n):
        raise ModelError(f"axis {tuple(axis)} has no direction", source=source, element=element)
    if abs(n - 1.0) < 1e-15:
        return tuple(axis)
    return tuple(float(a) / n for a in axis)
