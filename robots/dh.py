"""Read a Denavit–Hartenberg table into a :class:`~eombench.robots.model.Robot`.

Two conventions are read, each with one row per joint ``i = 1 .. n``:

* ``standard`` (Denavit & Hartenberg 1955; Spong, Hutchinson & Vidyasagar;
  Corke's ``DHRobot``): link frame ``i`` sits at the *distal* end of link ``i``,

  .. math:: A_i = R_z(\\theta_i)\\, T_z(d_i)\\, T_x(a_i)\\, R_x(\\alpha_i);

* ``modified`` (Craig 1986; Khalil & Kleinfinger 1986; Corke's ``RevoluteMDH``):
  link frame ``i`` sits *on joint* ``i``, and row ``i`` carries the twist and
  length ``alpha_{i-1}``, ``a_{i-1}`` of the link before it,

  .. math:: A_i = R_x(\\alpha_{i-1})\\, T_x(a_{i-1})\\, R_z(\\theta_i)\\, T_z(d_i).

The joint coordinate is added to ``theta`` (revolute) or ``d`` (prismatic), so
those columns hold the offset of the zero position.  Each row also carries the
link's ``mass``, centre of mass ``com`` and inertia about the centre of mass,
both written in the DH link frame ``i`` *of the convention used*.

Mapping to the model (URDF semantics: fixed placement, then motion about or
along the joint frame's ``z`` axis).  A joint's motion ``R_z(q)`` or ``T_z(q)``
commutes with ``R_z(theta) T_z(d)``, so

* standard: ``A_i = M_i(q_i) F_i`` with the fixed part
  ``F_i = R_z(theta_i) T_z(d_i) T_x(a_i) R_x(alpha_i)`` coming *after* the
  motion.  ``F_i`` becomes the origin of joint ``i + 1`` (``F_n``, the tool
  placement, moves no mass and is dropped), and the link frame of the model is
  DH frame ``i`` times ``F_i^{-1}``: the centre of mass and inertia are carried
  over as ``c = R_f c_DH + p_f`` and ``J = R_f J_DH R_f^T``;
* modified: ``A_i = F_i M_i(q_i)`` with ``F_i = R_x(alpha_{i-1}) T_x(a_{i-1})
  R_z(theta_i) T_z(d_i)`` as the origin of joint ``i``; the link frame is DH
  frame ``i`` itself.

Trees and closed chains.  Two optional columns place a row elsewhere than
after the previous one:

* ``parent``: the ``name`` of an earlier row (default: the previous row; the
  first row's default, and the word ``base``, is the fixed base).  The row's
  joint then starts from that row's *DH link frame* — standard: DH frame
  ``parent``, at the distal end of that link (where the next row of a chain
  would start); modified: DH frame ``parent``, on the parent row's own joint
  axis (= the model's link frame of that row).  A row whose parent is not the previous row
  starts a branch.
* ``origin``: ``{xyz: [x, y, z], rpy: [r, p, y]}`` (either may be left out), a
  fixed placement applied in the parent's DH frame (the base frame for
  ``base``) before the row's DH transform: ``A_i = T(xyz) R_rpy A_i^DH``, with
  URDF's ``R_rpy = R_z(y) R_y(p) R_x(r)``.

What a joint adds to the rigid bodies (:class:`~eombench.robots.model.Joint`): three optional columns, each
``0`` by default and not negative, numbers or expressions of the declared ``parameters`` like every other entry —

* ``armature``: the reflected inertia ``I_a = G² I_m`` of the joint's rotor (kg m², kg for a prismatic joint),
  added to the diagonal of the metric tensor;
* ``damping``: viscous friction ``f_v`` (N m s/rad, N s/m), the generalized force ``−f_v q̇``;
* ``friction``: dry (Coulomb) friction ``f_c`` (N m, N), the generalized force ``−f_c sgn q̇``.

The optional top-level ``constraints`` list closes loops and couples joints
(:mod:`eombench.robots.constraints`); bodies are named by the ``name`` of the
row whose link carries them, or ``base`` (the fixed base: the world frame):

* ``{name, type: loop, body1, point1, body2, point2}``: point ``point1`` of
  ``body1`` coincides with ``point2`` of ``body2`` (a cut revolute or ball
  joint);
* ``{name, type: weld, body1, point1, rpy1, body2, point2, rpy2}``: the frames
  ``(point_k, rpy_k)`` of the two bodies coincide;
* ``{name, type: coupling, joint, leader, multiplier, offset}`` (defaults 1
  and 0: ``q_joint = offset + multiplier q_leader``) or ``{..., polynomial:
  [c0, c1, c2, ...]}`` (``q_joint = c0 + c1 q_leader + c2 q_leader² + ...``).

``name`` is optional (default ``constraint<k>``, k counted from 1).

Points (default ``[0, 0, 0]``, the frame's origin) and ``rpy`` (default
``[0, 0, 0]``) are in the DH link frame of the named row *in the table's
convention*, like ``com``, and are carried over to the model's link frame as
``com`` is.  The constraints' independent rows are found exactly and the
mechanism is assembled (:func:`~eombench.robots.assembly.prepare`); a
loop that cannot close is refused.  ``Robot.dh`` is kept only for a serial
chain without ``origin``; a tree gets ``dh = None``.

Values may be numbers, sympy expressions or strings that sympy parses
(``"pi/2"``, ``"l1 - lc1"``).  Exact input stays exact (``cos(pi/2)`` is ``0``,
not ``6e-17``), floats stay floats, and symbols declared in ``parameters`` make
a parametric robot.

References
----------
.. [1] J. Denavit, R. S. Hartenberg, "A kinematic notation for lower-pair
   mechanisms based on matrices", ASME J. Appl. Mech. 22 (1955) 215–221.
.. [2] J. J. Craig, *Introduction to Robotics: Mechanics and Control*,
   Addison-Wesley 1986, ch. 3 (modified convention).
.. [3] P. Corke, *Robotics, Vision and Control*, Springer, 2nd ed. 2017,
   §7.1 and Appendix on the modified convention.
"""

from __future__ import annotations

import io
import keyword
import math
import numbers
import tokenize
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import sympy as sp
import yaml

from eombench.robots.assembly import prepare
from eombench.robots.constraints import JointCoupling, LoopClosure, Weld
from eombench.robots.floating import make_floating
from eombench.robots.model import (
    IDENTITY3,
    PRISMATIC,
    REVOLUTE,
    STANDARD_GRAVITY,
    ZERO3,
    DHRow,
    DHTable,
    Joint,
    Link,
    ModelError,
    Robot,
    _add,
    _matmul,
    _matvec,
    _transpose,
    check_inertial,
    check_joint_dynamics,
    rotation_rpy,
    validate,
)
from eombench.robots.types import Mat3, Scalar, Vec3

CONVENTIONS = ("standard", "modified")
REQUIRED_COLUMNS = ("type", "a", "alpha", "d", "theta", "mass", "com", "inertia")
OPTIONAL_COLUMNS = ("name", "lower", "upper", "parent", "origin", "armature", "damping", "friction")
JOINT_DYNAMICS_COLUMNS = ("armature", "damping", "friction")
"""The optional columns of what a joint adds to the rigid bodies (the module docstring), each 0 by default."""
FILE_KEYS = ("name", "convention", "gravity", "parameters", "base", "trunk", "joints", "constraints", "reference",
             "notes")
BASE_KINDS = ("fixed", "floating")
"""``base: fixed`` (the default) or ``base: floating`` (a free joint to the world; the base is then a body with
the mass properties of ``trunk``: ``{mass, com, inertia}`` in the base frame)."""
TRUNK_KEYS = ("name", "mass", "com", "inertia")
BASE = "base"
"""The name of the fixed base in ``parent``, ``body1`` and ``body2``."""
ORIGIN_KEYS = ("xyz", "rpy")
CONSTRAINT_KEYS = {
    "loop": ("name", "type", "body1", "point1", "body2", "point2"),
    "weld": ("name", "type", "body1", "point1", "rpy1", "body2", "point2", "rpy2"),
    "coupling": ("name", "type", "joint", "leader", "multiplier", "offset", "polynomial"),
}
"""The keys of a ``constraints`` entry, by ``type``."""
JOINT_TYPE_NAMES = {"revolute": REVOLUTE, "r": REVOLUTE, "prismatic": PRISMATIC, "p": PRISMATIC}

# Names an expression may use besides the declared parameters.
_FUNCTIONS = {"pi": sp.pi, "sqrt": sp.sqrt, "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp}
_OPERATORS = {"+", "-", "*", "/", "**", "^", "(", ")", ","}


@dataclass(frozen=True)
class _Row(DHRow):
    """One parsed DH row: the table's columns as given (:class:`DHRow`, DH link frame of the convention),
    and where it sits in the file and the tree."""

    label: str
    name: str
    lower: float | None
    upper: float | None
    parent: str | None = None
    """The ``parent`` column as written (``None``: the previous row)."""
    origin: tuple[Mat3, Vec3] | None = None
    """The ``origin`` column: rotation and translation in the parent's DH frame."""
    joint_dynamics: tuple = (0, 0, 0)
    """The ``armature``, ``damping`` and ``friction`` columns (0 where not given)."""


class _Reader:
    """Turns table entries into scalars, reporting errors with file and row."""

    def __init__(self, source: str, symbols: Mapping[str, sp.Symbol]):
        self.source = source
        self.symbols = dict(symbols)

    def error(self, what: str, element: str | None = None) -> ModelError:
        return ModelError(what, source=self.source, element=element)

    # -- scalars -------------------------------------------------------------
    def scalar(self, value: Any, where: str, element: str | None) -> Scalar:
        """A number or expression: ints and exact strings become exact sympy
        numbers, floats stay floats, strings are parsed with the declared names."""
        if isinstance(value, bool):
            raise self.error(f"{where} is {value!r}, not a number", element)
        if isinstance(value, numbers.Integral):
            return sp.Integer(int(value))
        if isinstance(value, numbers.Rational):  # fractions.Fraction: exact
            return sp.Rational(int(value.numerator), int(value.denominator))
        if isinstance(value, numbers.Real):
            x = float(value)
            if not math.isfinite(x):
                raise self.error(f"{where} is {x!r}, not a finite number", element)
            return x
        if isinstance(value, sp.Basic):
            if not isinstance(value, sp.Expr) or value.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
                raise self.error(f"{where} is {value}, not a finite number or expression", element)
            return _float_if_inexact(value)
        if isinstance(value, str):
            return self.parse(value, where, element)
        raise self.error(f"{where} is {value!r} ({type(value).__name__}), not a number or expression", element)

    def parse(self, text: str, where: str, element: str | None) -> Scalar:
        """Parse ``text`` after checking that it holds only numbers, arithmetic
        and known names (no attribute access, no calls to anything else)."""
        try:
            tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
        except (tokenize.TokenError, IndentationError, SyntaxError):
            raise self.error(f"{where} '{text}' is not a number or expression", element) from None
        for tok in tokens:
            if tok.type == tokenize.NAME:
                if tok.string not in _FUNCTIONS and tok.string not in self.symbols:
                    declared = ", ".join(sorted(self.symbols)) or "none"
                    raise self.error(f"{where} '{text}' uses unknown name '{tok.string}' (parameters declared: "
                                     f"{declared}; functions: {', '.join(_FUNCTIONS)})", element)
            elif tok.type == tokenize.OP:
                if tok.string not in _OPERATORS:
                    raise self.error(f"{where} '{text}' is not a number or expression ('{tok.string}' is not "
                                     "allowed)", element)
            elif tok.type not in (tokenize.NUMBER, tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER):
                raise self.error(f"{where} '{text}' is not a number or expression", element)
        if not text.strip():
            raise self.error(f"{where} is empty, not a number or expression", element)
        try:
            value = sp.sympify(text, locals={**_FUNCTIONS, **self.symbols}, convert_xor=True)
        except (sp.SympifyError, SyntaxError, TypeError, ValueError, ZeroDivisionError):
            raise self.error(f"{where} '{text}' is not a number or expression", element) from None
        if not isinstance(value, sp.Expr) or value.has(sp.zoo, sp.oo, -sp.oo, sp.nan):
            raise self.error(f"{where} '{text}' is not a finite number or expression", element)
        return _float_if_inexact(value)

    def vector(self, value: Any, where: str, element: str | None) -> Vec3:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 3:
            raise self.error(f"{where} must be a list of 3 numbers (x, y, z), not {value!r}", element)
        return tuple(self.scalar(x, f"{where}[{k}]", element) for k, x in enumerate(value))

    def inertia(self, value: Any, where: str, element: str | None) -> Mat3:
        """Six numbers ``Ixx Iyy Izz Ixy Ixz Iyz`` or a symmetric 3x3 matrix."""
        shape_hint = f"{where} must be 6 numbers (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) or a 3x3 matrix, not {value!r}"
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise self.error(shape_hint, element)
        if len(value) == 6:
            ixx, iyy, izz, ixy, ixz, iyz = (self.scalar(x, f"{where}[{k}]", element) for k, x in enumerate(value))
            return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
        if len(value) == 3 and all(isinstance(r, Sequence) and not isinstance(r, (str, bytes)) and len(r) == 3
                                   for r in value):
            J = [[self.scalar(x, f"{where}[{i}][{j}]", element) for j, x in enumerate(r)] for i, r in enumerate(value)]
            scale = max((abs(float(x)) for r in J for x in r if not _has_symbols(x)), default=0.0)
            for i, j in ((0, 1), (0, 2), (1, 2)):
                upper, lower = J[i][j], J[j][i]
                if isinstance(upper, float) or isinstance(lower, float):
                    # Rounding in a rotated tensor: accept, and keep the mean on both sides.
                    if _has_symbols(upper) or _has_symbols(lower) or abs(upper - lower) > 1e-12 * scale:
                        raise self.error(f"{where} is not symmetric: [{i}][{j}] = {upper} but [{j}][{i}] = {lower}",
                                         element)
                    J[i][j] = J[j][i] = 0.5 * (float(upper) + float(lower))
                elif sp.simplify(upper - lower) != 0:
                    raise self.error(f"{where} is not symmetric: [{i}][{j}] = {upper} but [{j}][{i}] = {lower}",
                                     element)
            return tuple(tuple(r) for r in J)
        raise self.error(shape_hint, element)

    def limit(self, value: Any, where: str, element: str | None) -> float | None:
        if value is None:
            return None
        x = self.scalar(value, where, element)
        try:
            return float(x)
        except TypeError:
            raise self.error(f"{where} '{x}' must be a number (limits cannot depend on parameters)",
                             element) from None

    def placement(self, value: Any, where: str, element: str | None) -> tuple[Mat3, Vec3]:
        """``{xyz: [x, y, z], rpy: [r, p, y]}`` (either may be left out) as rotation and translation."""
        if not isinstance(value, Mapping):
            raise self.error(f"{where} must be a table {{xyz: [x, y, z], rpy: [roll, pitch, yaw]}}, not {value!r}",
                             element)
        unknown = [str(k) for k in value if k not in ORIGIN_KEYS]
        if unknown:
            raise self.error(f"unknown key(s) {', '.join(repr(k) for k in unknown)} in {where}; keys are "
                             f"{', '.join(ORIGIN_KEYS)}", element)
        xyz = self.vector(value.get("xyz", [0, 0, 0]), f"{where}.xyz", element)
        rpy = self.vector(value.get("rpy", [0, 0, 0]), f"{where}.rpy", element)
        return rotation_rpy(*rpy), xyz

    # -- rows ----------------------------------------------------------------
    def row(self, index: int, raw: Any) -> _Row:
        label = f"row {index}"
        if not isinstance(raw, Mapping):
            raise self.error(f"is {raw!r}, not a table of columns ({', '.join(REQUIRED_COLUMNS)})", label)
        name = raw.get("name")
        if name is not None:
            if not isinstance(name, str) or not name.strip():
                raise self.error(f"name {name!r} is not a non-empty string", label)
            label = f"row {index} (joint '{name}')"
            if name == BASE:
                raise self.error(f"name '{BASE}' is reserved for the fixed base; give the joint another name",
                                 label)
        unknown = [str(k) for k in raw if k not in REQUIRED_COLUMNS and k not in OPTIONAL_COLUMNS]
        if unknown:
            raise self.error(f"unknown column(s) {', '.join(repr(k) for k in unknown)}; columns are "
                             f"{', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}", label)
        missing = [c for c in REQUIRED_COLUMNS if c not in raw]
        if missing:
            raise self.error(f"missing column(s) {', '.join(repr(c) for c in missing)}", label)
        kind = raw["type"]
        joint_type = JOINT_TYPE_NAMES.get(kind.strip().lower()) if isinstance(kind, str) else None
        if joint_type is None:
            raise self.error(f"unknown joint type {kind!r}; use 'revolute' ('R') or 'prismatic' ('P')", label)
        lower = self.limit(raw.get("lower"), "lower", label)
        upper = self.limit(raw.get("upper"), "upper", label)
        if lower is not None and upper is not None and not lower <= upper:
            raise self.error(f"lower limit {lower:g} is above upper limit {upper:g}", label)
        parent = raw.get("parent")
        if parent is not None and (not isinstance(parent, str) or not parent.strip()):
            raise self.error(f"parent {parent!r} is not a joint name (or '{BASE}')", label)
        origin = self.placement(raw["origin"], "origin", label) if raw.get("origin") is not None else None
        joint_dynamics = tuple(self.scalar(raw[key], key, label) if raw.get(key) is not None else 0
                               for key in JOINT_DYNAMICS_COLUMNS)
        row = _Row(
            label=label, name=name or f"joint{index}", type=joint_type,
            a=self.scalar(raw["a"], "a", label), alpha=self.scalar(raw["alpha"], "alpha", label),
            d=self.scalar(raw["d"], "d", label), theta=self.scalar(raw["theta"], "theta", label),
            mass=self.scalar(raw["mass"], "mass", label), com=self.vector(raw["com"], "com", label),
            inertia=self.inertia(raw["inertia"], "inertia", label), lower=lower, upper=upper,
            parent=parent.strip() if parent is not None else None, origin=origin, joint_dynamics=joint_dynamics)
        # Mass and inertia are checked as given (a rotation changes neither the
        # principal moments nor the sign of the mass), so the error names the row.
        check_inertial(Link(row.name, row.mass, row.com, row.inertia), source=self.source, element=label)
        return row


def _has_symbols(x: Scalar) -> bool:
    return isinstance(x, sp.Basic) and bool(x.free_symbols)


def _float_if_inexact(x: sp.Expr) -> Scalar:
    """A float for a numeric expression with float parts; exact otherwise."""
    if not x.free_symbols and x.has(sp.Float):
        return float(x)
    return x


def _tidy(x: Scalar) -> Scalar:
    """Plain Python numbers where nothing is lost: ``int`` for exact integers,
    ``float`` for anything computed from floats; exact or symbolic otherwise."""
    if isinstance(x, sp.Basic):
        if x.free_symbols:
            return x
        if x.is_Integer:
            return int(x)
        if x.has(sp.Float):
            return float(x)
    return x


def _cos_sin(angle: Scalar) -> tuple[Scalar, Scalar]:
    if isinstance(angle, sp.Basic):
        return sp.cos(angle), sp.sin(angle)
    return math.cos(angle), math.sin(angle)


def _rot_x(angle: Scalar) -> Mat3:
    c, s = _cos_sin(angle)
    return ((1, 0, 0), (0, c, -s), (0, s, c))


def _rot_z(angle: Scalar) -> Mat3:
    c, s = _cos_sin(angle)
    return ((c, -s, 0), (s, c, 0), (0, 0, 1))


def standard_fixed_part(a: Scalar, alpha: Scalar, d: Scalar, theta: Scalar) -> tuple[Mat3, Vec3]:
    """``R_z(theta) T_z(d) T_x(a) R_x(alpha)`` as rotation and translation:
    ``R = R_z(theta) R_x(alpha)``, ``p = (a cos(theta), a sin(theta), d)``."""
    c, s = _cos_sin(theta)
    return _matmul(_rot_z(theta), _rot_x(alpha)), (a * c, a * s, d)


def modified_fixed_part(a: Scalar, alpha: Scalar, d: Scalar, theta: Scalar) -> tuple[Mat3, Vec3]:
    """``R_x(alpha) T_x(a) R_z(theta) T_z(d)`` as rotation and translation:
    ``R = R_x(alpha) R_z(theta)``, ``p = (a, -d sin(alpha), d cos(alpha))``."""
    c, s = _cos_sin(alpha)
    return _matmul(_rot_x(alpha), _rot_z(theta)), (a, -d * s, d * c)


def _tidy_vec(v: Iterable[Scalar]) -> Vec3:
    return tuple(_tidy(x) for x in v)


def _tidy_mat(m: Iterable[Iterable[Scalar]]) -> Mat3:
    return tuple(_tidy_vec(r) for r in m)


def _symbol_table(parameters: Mapping | None, reader_source: str) -> tuple[dict[str, sp.Symbol], dict]:
    """Declared parameter names -> symbols, and symbol -> default value."""
    names: dict[str, sp.Symbol] = {}
    defaults: dict[sp.Symbol, float] = {}
    if parameters is None:
        return names, defaults
    if not isinstance(parameters, Mapping):
        raise ModelError(f"parameters must be a table of name: default value, not {parameters!r}",
                         source=reader_source, element="parameters")
    plain = _Reader(reader_source, {})
    for key, value in parameters.items():
        name = key.name if isinstance(key, sp.Symbol) else key
        if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name) or name in _FUNCTIONS:
            raise ModelError(f"{key!r} cannot be a parameter name (use a plain identifier other than "
                             f"{', '.join(_FUNCTIONS)})", source=reader_source, element="parameters")
        symbol = key if isinstance(key, sp.Symbol) else sp.Symbol(name)
        default = plain.scalar(value, f"default of '{name}'", "parameters")
        try:
            defaults[symbol] = float(default)
        except TypeError:
            raise ModelError(f"default of '{name}' must be a number, not {value!r}", source=reader_source,
                             element="parameters") from None
        names[name] = symbol
    return names, defaults


def from_dh(rows: Sequence[Mapping[str, Any]], *, convention: str = "standard", name: str,
            gravity: Sequence[Any] = STANDARD_GRAVITY, parameters: Mapping | None = None,
            constraints: Sequence[Mapping[str, Any]] | None = None, source: str = "", base: str = "fixed",
            trunk: Mapping[str, Any] | None = None) -> Robot:
    """Build a robot (a serial chain, a tree, or a closed chain) from a Denavit–Hartenberg table.

    Parameters
    ----------
    rows : sequence of mappings
        One per joint, base to tip, with the columns ``type`` (``'revolute'``,
        ``'prismatic'``, ``'R'`` or ``'P'``), ``a``, ``alpha``, ``d``, ``theta``
        (for a revolute joint ``theta`` is the offset added to ``q``, for a
        prismatic joint ``d`` is), ``mass``, ``com`` (3 numbers) and ``inertia``
        (``Ixx Iyy Izz Ixy Ixz Iyz`` or a 3x3 matrix, about the centre of mass),
        both in DH link frame ``i`` of ``convention``; optional ``name``,
        ``lower``, ``upper``, ``parent``, ``origin``, ``armature``, ``damping`` and ``friction`` (see the module
        docstring).
    convention : {'standard', 'modified'}
        ``A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` or
        ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``.
    name : str
        The robot's name.
    gravity : 3 values
        Gravitational acceleration in the base frame.
    parameters : mapping, optional
        Symbol name (or sympy symbol) -> default value, for a parametric robot;
        strings in the table may use these names.
    constraints : sequence of mappings, optional
        Loop closures, welds and joint couplings (see the module docstring).
    source : str
        Where the table comes from (file or citation); used in error messages.
    base : {'fixed', 'floating'}
        ``floating``: the base is a body set free by a free joint to the world
        (:func:`~eombench.robots.floating.make_floating`: six coordinates ``x, y, z, yaw, pitch, roll`` first),
        with the mass properties ``trunk`` (``mass``, ``com``, ``inertia`` in the base frame, optional ``name``);
        ``base`` in ``parent`` and in constraints is then that body.

    Returns
    -------
    Robot
        Validated; link frame ``i`` is the frame right after joint ``i``'s motion.  The table itself,
        as given, is kept in ``Robot.dh`` (:class:`~eombench.robots.model.DHTable`) for a serial chain
        without ``origin`` (else ``None``).  With constraints: their independent rows kept and an
        assembled configuration in ``Robot.assembly``
        (:func:`~eombench.robots.assembly.prepare`).

    Raises
    ------
    ModelError
        Naming the source, the row (or constraint) and what is wrong; also for a loop that cannot close.

    Examples
    --------
    >>> arm = from_dh([{"type": "R", "a": 1, "alpha": 0, "d": 0, "theta": 0, "mass": 2,
    ...                 "com": ["-1/2", 0, 0], "inertia": ["1/60", "1/6", "1/6", 0, 0, 0]}],
    ...               name="bar")
    >>> arm.links[1].com
    (1/2, 0, 0)
    """
    where = source or name
    if not isinstance(convention, str) or convention.strip().lower() not in CONVENTIONS:
        raise ModelError(f"unknown convention {convention!r}; use 'standard' (Denavit-Hartenberg, Spong, Corke "
                         "DHRobot) or 'modified' (Craig, Khalil-Kleinfinger)", source=where, element="convention")
    convention = convention.strip().lower()
    names, defaults = _symbol_table(parameters, where)
    reader = _Reader(where, names)
    if isinstance(rows, (str, bytes, Mapping)) or not isinstance(rows, Sequence):
        raise ModelError(f"the joints must be a list of rows, not {type(rows).__name__}", source=where,
                         element="joints")
    if len(rows) == 0:
        raise ModelError("empty table: the robot needs at least one joint row", source=where, element="joints")
    table = [reader.row(i, raw) for i, raw in enumerate(rows, start=1)]
    gravity_vector = reader.vector(gravity, "gravity", "gravity")
    duplicates = sorted({row.name for row in table if sum(other.name == row.name for other in table) > 1})
    if duplicates:
        raise ModelError(f"joint name(s) {', '.join(repr(n) for n in duplicates)} used more than once",
                         source=where, element="joints")

    # dh_frames[k]: placement of DH link frame k in the model's link frame k (k = 0: the base, the world).
    links, joints = [Link("base")], []
    dh_frames: list[tuple[Mat3, Vec3]] = [(IDENTITY3, ZERO3)]
    index_of = {BASE: 0}                # joint name -> link index (= row number), base -> 0
    serial = True
    for k, row in enumerate(table, start=1):
        parent = k - 1 if row.parent is None else index_of.get(row.parent)
        if parent is None:
            earlier = ", ".join([BASE, *(r.name for r in table[:k - 1])])
            later = " (a later row: a parent must come before its children)" if row.parent in \
                {r.name for r in table} else ""
            raise reader.error(f"parent '{row.parent}' is not an earlier row's joint{later}; use one of {earlier}",
                               row.label)
        serial = serial and parent == k - 1 and row.origin is None
        origin = dh_frames[parent]                      # the parent's DH frame, in the parent's link frame
        if row.origin is not None:
            origin = _compose(origin, row.origin)
        if convention == "standard":
            dh_frame = standard_fixed_part(row.a, row.alpha, row.d, row.theta)
        else:
            origin = _compose(origin, modified_fixed_part(row.a, row.alpha, row.d, row.theta))
            dh_frame = (IDENTITY3, ZERO3)
        dh_frames.append(dh_frame)
        index_of[row.name] = k
        com, inertia = _dh_point(dh_frame, row.com), _dh_rotation(dh_frame, row.inertia)
        links.append(Link(f"link{k}", _tidy(row.mass), _tidy_vec(com), _tidy_mat(inertia)))
        armature, damping, friction = (_tidy(x) for x in row.joint_dynamics)
        joints.append(Joint(row.name, row.type, parent=parent, child=k, axis=(0, 0, 1),
                            origin_rotation=_tidy_mat(origin[0]), origin_xyz=_tidy_vec(origin[1]),
                            lower=row.lower, upper=row.upper, armature=armature, damping=damping,
                            friction=friction))
        check_joint_dynamics(joints[-1], source=source, element=row.label)
    dh = DHTable(convention, tuple(DHRow(row.type, _tidy(row.a), _tidy(row.alpha), _tidy(row.d), _tidy(row.theta),
                                         _tidy(row.mass), _tidy_vec(row.com), _tidy_mat(row.inertia))
                                   for row in table)) if serial else None
    cuts = _constraints(constraints, reader, index_of, dh_frames)
    if base not in BASE_KINDS:
        raise reader.error(f"base {base!r} is not one of {', '.join(BASE_KINDS)}", "base")
    if base == "floating":
        links[0] = _trunk(trunk, reader)
    elif trunk is not None:
        raise reader.error("is given for a fixed base, whose mass properties do not enter the equations; write "
                           "base: floating, or remove it", "trunk")
    robot = Robot(name, tuple(links), tuple(joints), gravity=_tidy_vec(gravity_vector), parameters=defaults,
                  source=source, dh=dh, constraints=cuts)
    if base == "floating":
        robot = make_floating(robot)
    robot = validate(robot)
    if not cuts:
        return robot

    return prepare(robot)


def _trunk(trunk: Any, reader: _Reader) -> Link:
    """The floating base's body from the table's ``trunk: {name, mass, com, inertia}`` (base frame)."""
    if not isinstance(trunk, Mapping) or any(key not in trunk for key in ("mass", "com", "inertia")):
        raise reader.error(f"a floating base needs its mass properties: trunk: {{mass, com, inertia}} (the "
                           f"base frame), not {trunk!r}", "trunk")
    unknown = [str(k) for k in trunk if k not in TRUNK_KEYS]
    if unknown:
        raise reader.error(f"unknown key(s) {', '.join(map(repr, unknown))}; keys are {', '.join(TRUNK_KEYS)}",
                           "trunk")
    name = trunk.get("name", BASE)
    return Link(str(name), _tidy(reader.scalar(trunk["mass"], "mass", "trunk")),
                _tidy_vec(reader.vector(trunk["com"], "com", "trunk")),
                _tidy_mat(reader.inertia(trunk["inertia"], "inertia", "trunk")))


def _compose(first: tuple[Mat3, Vec3], second: tuple[Mat3, Vec3]) -> tuple[Mat3, Vec3]:
    """The placement ``first · second`` (``second`` given in the frame ``first`` places)."""
    (R1, p1), (R2, p2) = first, second
    return _matmul(R1, R2), _add(p1, _matvec(R1, p2))


def _dh_point(dh_frame: tuple[Mat3, Vec3], point: Vec3) -> Vec3:
    """A point of DH link frame ``i`` in the model's link frame ``i`` (``c = R_f c_DH + p_f``)."""
    R_f, p_f = dh_frame
    return _add(_matvec(R_f, point), p_f)


def _dh_rotation(dh_frame: tuple[Mat3, Vec3], tensor: Mat3) -> Mat3:
    """An inertia tensor of DH link frame ``i`` in the model's link frame ``i`` (``R_f J R_fᵀ``)."""
    R_f = dh_frame[0]
    return _matmul(R_f, _matmul(tensor, _transpose(R_f)))


def _constraints(entries: Any, reader: _Reader, index_of: Mapping[str, int],
                 dh_frames: Sequence[tuple[Mat3, Vec3]]) -> tuple:
    """The ``constraints`` list as :mod:`eombench.robots.constraints` objects (points in the model's frames)."""

    if entries is None:
        return ()
    if isinstance(entries, (str, bytes, Mapping)) or not isinstance(entries, Sequence):
        raise reader.error(f"constraints must be a list of entries (type loop, weld or coupling), not "
                           f"{type(entries).__name__}", "constraints")
    joints = [name for name in index_of if name != BASE]
    out, seen = [], set()
    for k, raw in enumerate(entries, start=1):
        label = f"constraint {k}"
        if not isinstance(raw, Mapping):
            raise reader.error(f"is {raw!r}, not a table with a type (loop, weld or coupling)", label)
        name = raw.get("name", f"constraint{k}")
        if not isinstance(name, str) or not name.strip():
            raise reader.error(f"name {name!r} is not a non-empty string", label)
        if "name" in raw:
            label = f"constraint {k} ('{name}')"
        if name in seen:
            raise reader.error("two constraints have this name; give each its own", label)
        seen.add(name)
        kind = raw.get("type")
        if kind not in CONSTRAINT_KEYS:
            raise reader.error(f"type {kind!r} is not a constraint type; use {', '.join(CONSTRAINT_KEYS)}", label)
        unknown = [str(key) for key in raw if key not in CONSTRAINT_KEYS[kind]]
        if unknown:
            raise reader.error(f"unknown key(s) {', '.join(repr(key) for key in unknown)} for a {kind} "
                               f"constraint; keys are {', '.join(CONSTRAINT_KEYS[kind])}", label)

        def named(role: str, *, base: bool) -> int:
            value = raw.get(role)
            if value is None:
                raise reader.error(f"missing '{role}': the name of a row's joint{' or ' + BASE if base else ''}",
                                   label)
            choices = ", ".join(([BASE] if base else []) + joints)
            if not isinstance(value, str) or value not in index_of or (value == BASE and not base):
                raise reader.error(f"{role} {value!r} is not {'a body' if base else 'a joint'} of the table; use "
                                   f"one of {choices}", label)
            return index_of[value]

        if kind == "coupling":
            joint, leader = named("joint", base=False) - 1, named("leader", base=False) - 1
            if joint == leader:
                raise reader.error(f"joint '{raw['joint']}' is coupled to itself; name another leader", label)
            if "polynomial" in raw:
                if "multiplier" in raw or "offset" in raw:
                    raise reader.error("give either polynomial or multiplier and offset, not both", label)
                poly = raw["polynomial"]
                if isinstance(poly, (str, bytes)) or not isinstance(poly, Sequence) or not poly:
                    raise reader.error(f"polynomial must be a list [c0, c1, ...] of at least one number, not "
                                       f"{poly!r}", label)
                coefficients = tuple(reader.scalar(c, f"polynomial[{i}]", label) for i, c in enumerate(poly))
            else:
                coefficients = (reader.scalar(raw.get("offset", 0), "offset", label),
                                reader.scalar(raw.get("multiplier", 1), "multiplier", label))
            out.append(JointCoupling(name, joint, leader, _tidy_vec(coefficients)))
            continue
        body1, body2 = named("body1", base=True), named("body2", base=True)
        if body1 == body2:
            raise reader.error(f"body1 and body2 are both '{raw['body1']}': a constraint within one rigid body "
                               "constrains nothing", label)
        point1, point2 = (_tidy_vec(_dh_point(dh_frames[b], reader.vector(raw.get(role, [0, 0, 0]), role, label)))
                          for b, role in ((body1, "point1"), (body2, "point2")))
        if kind == "loop":
            out.append(LoopClosure(name, body1, point1, body2, point2))
            continue
        rotation1, rotation2 = (_tidy_mat(_matmul(dh_frames[b][0],
                                                  rotation_rpy(*reader.vector(raw.get(role, [0, 0, 0]), role, label))))
                                for b, role in ((body1, "rpy1"), (body2, "rpy2")))
        out.append(Weld(name, body1, point1, rotation1, body2, point2, rotation2))
    return tuple(out)


def load_dh_file(path: str | Path, *, name: str | None = None) -> Robot:
    """Read a DH table from a YAML (``.yaml``, ``.yml``) or TOML (``.toml``) file.

    Top-level keys: ``name``, ``convention`` (``standard`` or ``modified``),
    optional ``gravity`` (3 values), optional ``parameters`` (name: default),
    optional ``base`` (``fixed`` or ``floating``) and ``trunk`` (the floating base's ``mass``, ``com``,
    ``inertia``), ``joints`` (the rows of :func:`from_dh`), optional ``constraints`` (loops,
    welds, couplings; see the module docstring), and free-text ``reference``
    and ``notes``.  ``name`` overrides the file's name.

    Raises
    ------
    ModelError
        Naming the file, the row (``row 3 (joint 'j3')``) and what is wrong.
    """
    path = Path(path)
    source = str(path)
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".toml"):
        raise ModelError(f"unsupported DH file type '{path.suffix}'; use .yaml, .yml or .toml", source=source)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError("no such file", source=source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"cannot read the file ({exc})", source=source) from None
    data = _parse_yaml(text, source) if suffix in (".yaml", ".yml") else _parse_toml(text, source)
    if data is None:
        raise ModelError("empty file: expected name, convention and joints", source=source)
    if not isinstance(data, Mapping):
        raise ModelError(f"the file must be a table with name, convention and joints, not {type(data).__name__}",
                         source=source)
    unknown = [str(k) for k in data if k not in FILE_KEYS]
    if unknown:
        raise ModelError(f"unknown key(s) {', '.join(repr(k) for k in unknown)}; keys are {', '.join(FILE_KEYS)}",
                         source=source)
    if "convention" not in data:
        raise ModelError("missing 'convention' (standard or modified)", source=source)
    if "joints" not in data or data["joints"] is None:
        raise ModelError("missing 'joints': the table of DH rows", source=source)
    robot_name = name or data.get("name") or path.stem
    if not isinstance(robot_name, str):
        raise ModelError(f"name {robot_name!r} is not a string", source=source, element="name")
    return from_dh(data["joints"], convention=data["convention"], name=robot_name,
                   gravity=data.get("gravity", STANDARD_GRAVITY), parameters=data.get("parameters"),
                   constraints=data.get("constraints"), source=source, base=data.get("base", "fixed"),
                   trunk=data.get("trunk"))


def _parse_yaml(text: str, source: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else None
        raise ModelError(f"bad YAML syntax: {problem}", source=source, element=where) from None


def _parse_toml(text: str, source: str) -> Any:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"bad TOML syntax: {exc}", source=source) from None
