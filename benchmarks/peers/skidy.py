"""The skidy peer: DFKI's symbolic kinematics and dynamics generator, its closed-form Lie-group inverse dynamics.

skidy (PyPI ``skidy`` 0.0.1, https://github.com/dfki-ric-underactuated-lab/skidy) forms the equations of motion
in closed form on SE(3) — Müller's formulation of screw and Lie-group multibody dynamics: from the bodies'
adjoints the system Jacobian ``J = A X`` (``A`` the 6n × 6n block matrix of the adjoints of the relative body
configurations, ``X`` the block diagonal of the joint screws in body axes), ``M = Jᵀ M_b J``,
``C = Jᵀ (−M_b A a − bᵀ M_b) J`` and the gravity through the base's acceleration ``V̇_0 = −g``:
``Qgrav = Jᵀ M_b U V̇_0`` (``U`` the adjoints of the body poses), so that
``Q = M q̈ + C q̇ + Qgrav`` (``SymbolicKinDyn._closed_form_inv_dyn_body_fixed`` in
``src/skidy/kinematics_generator.py``).  ``Qgrav`` is ``g`` of ``M q̈ + C q̇ + g = τ`` for a gravity vector that
points down, the sign of :attr:`Robot.gravity`, which is passed as it is (the check catches a flipped one).

The route, as skidy's README shows it for a URDF (section "2.3. URDF", its generated template): a
``SymbolicKinDyn(gravity_vector=…)``, ``load_from_urdf(path, symbolic=False, cse=False, simplify_numbers=True,
tolerance=…, max_denominator=…)`` on the exported URDF (:func:`eombench.robots.export.to_urdf`, the model every
engine and method sees, written to a file before the clock: skidy reads a path), ``generalized_vectors(n,
startindex=1)`` for ``q``, ``q̇``, ``q̈``, then ``closed_form_inv_dyn_body_fixed(q, qd, q2d, simplify=False,
cse=False, parallel=False)``.  Its ``simplify`` (``fu``, ``cancel``, ``factor``, ``powsimp`` on every entry) and its
``parallel`` (a process per expression) are on by default; the README says the simplification "takes a lot of
time for robots with more than 2 revolute joints in a chain" and its benchmark table (section "4.
Benchmarking") has 44–61 s for four revolute joints with it, so the expert route for a timing turns both off,
and ``cse`` too (common subexpressions are the harness's to count, for every row alike).

What each target takes (timed with the formation, from the URDF file to these expressions; the import of skidy is
timed apart by :class:`~eombench.benchmarks.peers.Peer`):

* ``tau`` — its ``Q``, the inverse dynamics ``τ(q, q̇, q̈)``;
* ``mhg`` — its ``M``, ``h = C q̇`` (skidy forms the Coriolis matrix ``C``; the product with ``q̇`` is the
  user's) and ``g = Qgrav``.

skidy forms ``M``, ``C``, ``Qgrav`` and ``Q`` in the one call whichever is asked for, so both targets cost it about
the same.  It forms no Christoffel symbols: no ``canonical`` target.

The numbers of the URDF.  ``load_from_urdf`` computes each joint's rotation from the URDF's ``rpy``, so
``rpy="1.5707963267948966 0 0"`` gives ``cos = 6.1e-17`` where the model has 0, and every product of skidy's dense
6n × 6n matrices carries it: with ``simplify_numbers=False`` the PUMA 560 ran more than 10 minutes here without
ending.  skidy's own remedy is ``simplify_numbers`` ("Use eg. pi/2 instead of 1.5708"), which puts each entry of
the joint poses, axes and mass matrices within ``tolerance`` of 0 or ±1 on it and, for the rest, takes
``sympy.nsimplify``'s guess unless its denominators pass ``max_denominator``.  Its defaults (``tolerance=1e-4``,
``max_denominator=9``) change the robot — measured here: an inertia entry of the PUMA 560 of 4e-5 becomes 0, the
Panda's 1.666555 becomes 5/3, the Stanford arm's 179.156 becomes (57 + 161π)/π — and even at ``1e-10``,
``max_denominator=9`` turns the PUMA's 0.4318 into ``1500·√2·7^(3/4)/(7π⁷)``.  So the peer passes
:data:`NUMBER_TOLERANCE` (the loader's own snapping tolerance of rotation entries) and ``max_denominator=1``:
the float noise goes, every other number is kept as written (a guess with a fraction in it is refused, and one
without, an integer or integer multiple of π within 1e-10, changes nothing the check can see).  The PUMA 560's
formation then takes 16–30 s here alone (60–70 s in a bench run beside other work): under the profiler 75 s, of
it 42 s in the ``free_symbols`` walk skidy makes of its results at the end of the call (sympy's ``free_symbols``
walks shared subexpressions once per path), 25 s in its 36 × 36 matrix products and 6 s in ``nsimplify``.  Random
spatial chains (``chain:N``) have no entry within 1e-10 of 0 or ±1 to snap, so skidy's products stay dense:
``chain:3`` took 313 s (with the numbers as written), 255 s of it in that walk.  (When no inertial parameter is a
float — all of them integers —, the call also forms the regressor ``Yr`` of its inertial parameters; it is
skidy's call.)

Coordinates.  skidy's ``q_k`` is the ``k``-th moving joint of the URDF in document order (``load_from_urdf``
appends each ``revolute``, ``continuous`` or ``prismatic`` joint's screw in turn): it is mapped to eombench's
coordinate by the joint's name (urdf_parser_py, skidy's own reader, gives the order), not by position.  skidy
numbers its bodies by the order of the URDF's ``<link>`` elements (``_create_topology_lists``: the root first,
then each link's index one past its parent's or the next free one) and reads the ``k``-th body's mass matrix from
the ``k``-th link after the root; the exported URDF writes links and joints in the robot's order, so they agree.
:meth:`SkidyPeer.limitation` checks both on the robot's own URDF with skidy's reader (its ``parent`` list
against the robot's tree), so a URDF it would read as another robot is ``not applicable``, not a silent
disagreement.

Limits, found from the tool: each joint kind of the robot is formed first on a one-joint probe model (a kind
skidy's reader or its formation refuses is not applicable, with its message: skidy 0.0.1's ``load_from_urdf``
raises ``NotImplementedError`` on any joint but revolute, continuous, prismatic and fixed — a URDF ``floating``
joint among them, so a floating base is not applicable); constrained robots (10.40) are not applicable (skidy
forms open trees; a URDF ``<mimic>`` is not read); a parametric robot is not applicable (a URDF holds numbers).

The result is written (untimed) on the sympy backend in the symbols of :mod:`eombench.methods.kinematics`:
skidy's ``q_k, dq_k, ddq_k`` replaced by eombench's coordinate of the same joint, each distinct subexpression
rebuilt once; for ``tau`` the residuals ``E = τ − τ_drive``, for ``mhg`` :class:`~eombench.methods.base.MHG` and
``E = M q̈ + h + g − τ``.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import time
from functools import cache

import sympy as sp
from sympy.core.cache import clear_cache

from eombench.benchmarks.peers.base import Peer
from eombench.graph.dag import map_shared
from eombench.methods.backends import get_backend
from eombench.methods.base import MHG, Formed, mhg_residuals
from eombench.methods.kinematics import coordinates
from eombench.robots.export import to_urdf
from eombench.robots.model import Joint, Link, Robot, validate

PEER_BACKEND = "sympy"
NUMBER_TOLERANCE = 1e-10
"""``tolerance`` of skidy's ``simplify_numbers``: entries within it of 0 and ±1 are put there (module docstring)."""
MAX_DENOMINATOR = 1
"""``max_denominator`` of skidy's ``simplify_numbers``: no guessed fraction replaces a number of the model."""
MOVING = ("revolute", "continuous", "prismatic")
"""The URDF joint kinds that give skidy a coordinate (``load_from_urdf``)."""


def _quiet():
    """skidy prints its progress ("Inverse dynamics calculation", "Done"): kept out of the cell's output."""
    return contextlib.redirect_stdout(io.StringIO())


def closed_form(path: str, gravity, load_only: bool = False):
    """skidy's route (module docstring) on the URDF file ``path``: the ``SymbolicKinDyn`` after
    ``closed_form_inv_dyn_body_fixed``, and its ``q``, ``q̇``, ``q̈`` (after ``load_from_urdf`` alone if
    ``load_only``; then read exactly as written, ``simplify_numbers=False``: a reading of the file, not a formation)."""
    # skidy is optional (the peers extra): 0.4 s beyond sympy (its sympy.physics.mechanics, pylatex, pydot), loaded
    # when its peer forms
    from skidy import SymbolicKinDyn
    from skidy.matrices import generalized_vectors  # with skidy (above): optional, loaded when its peer forms

    with _quiet():
        skd = SymbolicKinDyn(gravity_vector=sp.Matrix([float(c) for c in gravity]))
        if load_only:
            skd.load_from_urdf(path, symbolic=False, cse=False, simplify_numbers=False)
            return skd, None
        skd.load_from_urdf(path, symbolic=False, cse=False, simplify_numbers=True, tolerance=NUMBER_TOLERANCE,
                           max_denominator=MAX_DENOMINATOR)
        q, qd, q2d = generalized_vectors(len(skd.body_ref_config), startindex=1)
        skd.closed_form_inv_dyn_body_fixed(q, qd, q2d, simplify=False, cse=False, parallel=False)
    return skd, (q, qd, q2d)


@contextlib.contextmanager
def _urdf_file(text: str):
    """The URDF text as a file (skidy reads a path), removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="eombench-skidy-") as folder:
        path = os.path.join(folder, "robot.urdf")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        yield path


def skidy_order(text: str) -> list[str]:
    """The joint of each of skidy's coordinates ``q_1 … q_n``: the URDF's moving joints in document order, as
    skidy's reader (urdf_parser_py) lists them."""
    # skidy's own URDF reader, installed with it (the peers extra)
    from urdf_parser_py.urdf import URDF

    with _quiet():
        model = URDF.from_xml_string(text)
    return [j.name for j in model.joints if j.joint_type in MOVING]


def _probe_robot(kind: str) -> Robot:
    """One body on one joint of ``kind`` (URDF's word), off its axis, with a full inertia."""
    body = Link("probe_body", mass=1.5, com=(0.1, -0.2, 0.3),
                inertia=((0.1, 0.01, 0.02), (0.01, 0.2, 0.03), (0.02, 0.03, 0.25)))
    joint = Joint("probe_joint", kind, 0, 1, axis=(0.0, 0.0, 1.0), origin_xyz=(0.1, 0.0, 0.2))
    return validate(Robot(f"skidy_probe_{kind}", (Link("probe_base"), body), (joint,)))


@cache
def kind_probe(kind: str) -> str | None:
    """Why skidy cannot form a joint of ``kind``, found by forming a one-joint model of it; else ``None``."""
    try:
        with _urdf_file(to_urdf(_probe_robot(kind))) as path:
            skd, _ = closed_form(path, (0.0, 0.0, -9.81))
        if skd.Q is None or skd.Q.shape != (1, 1):
            return f"skidy formed no inverse dynamics of a {kind} joint (a one-joint probe model)"
    except Exception as error:  # noqa: BLE001 - whatever skidy raises on it is its limit, said in the row
        return f"skidy cannot form a {kind} joint (a one-joint probe model: {type(error).__name__}: {error})"
    finally:
        clear_cache()                  # the probe's expressions are not left cached for the timed formation
    return None


def _tree_as_skidy_reads_it(robot: Robot, text: str) -> str | None:
    """Why skidy's reader would read the URDF ``text`` as another tree than ``robot``'s, or ``None``: its
    coordinates name the robot's joints, its ``parent`` list (body numbers, 0 the base) is the robot's tree in
    skidy's order, and the ``k``-th link after the root is the body its ``k``-th joint moves."""
    # skidy's own URDF reader, installed with it (the peers extra)
    from urdf_parser_py.urdf import URDF

    order = skidy_order(text)
    index = {j.name: k for k, j in enumerate(robot.joints)}
    if sorted(order) != sorted(index):
        return (f"skidy's reader finds the moving joints {', '.join(order)} in its URDF, where the robot has "
                f"{', '.join(index)}")
    try:
        with _urdf_file(text) as path:
            skd, _ = closed_form(path, robot.gravity, load_only=True)
    except Exception as error:  # noqa: BLE001 - what skidy's reader raises on the URDF is its limit
        return f"skidy's load_from_urdf cannot read its URDF ({type(error).__name__}: {error})"
    finally:
        clear_cache()
    number = {name: k + 1 for k, name in enumerate(order)}        # skidy's body number of each joint's body
    joint_of_link = {j.child: j.name for j in robot.joints}
    expected = [number[joint_of_link[robot.joints[index[name]].parent]]
                if robot.joints[index[name]].parent in joint_of_link else 0 for name in order]
    if list(skd.parent) != expected or len(skd.X) != robot.dof or len(skd.Mb) != robot.dof:
        return (f"skidy's load_from_urdf numbers the bodies by the order of the URDF's links and reads the parents "
                f"{list(skd.parent)} where the robot's tree, in skidy's joint order, has {expected}")
    with _quiet():
        model = URDF.from_xml_string(text)
    moved = {j.name: j.child for j in model.joints}
    links = [link.name for link in model.links]
    if links[1:] != [moved[name] for name in order]:
        return ("skidy's load_from_urdf reads the k-th body's mass from the k-th link after the first, and the "
                f"URDF's links {', '.join(links)} are not the root and then the bodies of {', '.join(order)}")
    return None


class SkidyPeer(Peer):
    name = "skidy"
    title = ("skidy SymbolicKinDyn: closed-form Lie-group inverse dynamics M, C, Qgrav, Q from the URDF "
             "(peer; sympy, simplification and multiprocessing off)")
    backends = (PEER_BACKEND,)
    routes = {"mhg": "load_from_urdf, closed_form_inv_dyn_body_fixed(simplify=False, cse=False, parallel=False): "
                     "M, h = C q̇, g = Qgrav",
              "tau": "load_from_urdf, closed_form_inv_dyn_body_fixed(simplify=False, cse=False, parallel=False): Q"}
    modules = ("skidy",)
    install = "skidy"
    fixed_base_only = ("skidy forms robots on a fixed base (its load_from_urdf reads revolute, continuous, "
                       "prismatic and fixed joints and raises NotImplementedError on a URDF floating joint); "
                       "this robot's base floats")

    def limitation(self, robot: Robot, target: str) -> str | None:
        if robot.is_parametric:
            return ("skidy reads the robot from a URDF file, which holds numbers; this robot is parametric "
                    "(give it numbers: Robot.numeric())")
        for kind in sorted(set(robot.joint_types)):
            reason = kind_probe(kind)
            if reason is not None:
                return reason
        return _tree_as_skidy_reads_it(robot, self._urdf(robot))

    def _urdf(self, robot: Robot) -> str:
        """The URDF skidy is given: the exported model."""
        return to_urdf(robot)

    def _gravity(self, robot: Robot) -> tuple:
        return tuple(float(c) for c in robot.gravity)

    def _peer_form(self, robot: Robot, target: str):
        text = self._urdf(robot)
        order = skidy_order(text)                    # which joint each of skidy's coordinates is (not timed)
        gravity = self._gravity(robot)
        with _urdf_file(text) as path:               # written before the clock starts
            start = time.perf_counter()
            skd, (q, qd, q2d) = closed_form(path, gravity)
            if target == "mhg":
                terms = {"M": skd.M, "h": skd.C * qd, "g": skd.Qgrav}   # h = C q̇: the user's product
            else:
                terms = {"tau": skd.Q}
            seconds = time.perf_counter() - start
        return {"terms": terms, "order": order, "symbols": (q, qd, q2d)}, seconds

    def _residuals(self, robot: Robot, result, target: str) -> Formed:
        backend = get_backend(PEER_BACKEND)
        n = robot.dof
        x = coordinates(backend, n)
        index = {j.name: k for k, j in enumerate(robot.joints)}
        position = [index[name] for name in result["order"]]       # skidy's coordinate k is eombench's position[k]
        ours_of = {}
        for ours, theirs in ((x.q, result["symbols"][0]), (x.qd, result["symbols"][1]), (x.qdd, result["symbols"][2])):
            ours_of.update((theirs[k], ours[position[k]]) for k in range(n))
        memo: dict = {}                                # by id: each object of the shared expressions once
        leaf = lambda atom: ours_of.get(atom, atom)  # noqa: E731
        node = lambda e, args: e.func(*args)  # noqa: E731

        def rebuilt(e):
            return map_shared(sp.sympify(e), memo, leaf, node, key=id)

        terms = result["terms"]
        if target == "tau":
            tau = [None] * n
            for k in range(n):
                tau[position[k]] = rebuilt(terms["tau"][k])
            return Formed(method=self.name, robot=robot, backend=backend, coordinates=x,
                          residuals=[t - drive for t, drive in zip(tau, x.tau)], intermediates={"tau": tau})
        M = [[None] * n for _ in range(n)]
        h, g = [None] * n, [None] * n
        for r in range(n):
            h[position[r]], g[position[r]] = rebuilt(terms["h"][r]), rebuilt(terms["g"][r])
            for c in range(n):
                M[position[r]][position[c]] = rebuilt(terms["M"][r, c])
        formed = Formed(method=self.name, robot=robot, backend=backend, coordinates=x, residuals=None,
                        mhg=MHG(M, h, g))
        formed.residuals = mhg_residuals(formed)                  # (10.9) of the tool's M, h, g
        return formed


PEERS = [SkidyPeer]
