"""The robots eombench knows by name, and the one way to get any robot: :func:`get_robot`.

A *spec* is one of

* a catalogue name (:func:`list_robots` lists them with their size and source);
* ``chain:N`` or ``chain:N:SEED``, a seeded random spatial chain of ``N`` joints
  (:func:`~eombench.robots.chains.random_chain`, seed 0 by default);
* a path to a ``.urdf`` file, an MJCF ``.xml`` file (:func:`~eombench.robots.mjcf.load_mjcf`),
  or a ``.yaml``, ``.yml`` or ``.toml`` Denavit–Hartenberg table
  (:func:`~eombench.robots.dh.load_dh_file`);
* any of these followed by ``+floating`` (:data:`FLOATING_SUFFIX`): the same robot with its base set free
  (:func:`~eombench.robots.floating.make_floating`: a free joint to the world, six coordinates first),
  e.g. ``iiwa+floating``, ``chain:5+floating``, ``go2.urdf+floating``.  A file whose robot already
  floats (a URDF ``floating`` joint from ``world``, an MJCF ``<freejoint/>``, a table's ``base: floating``)
  needs no suffix.

The catalogue's named robots are the rigid bodies of their files: what some files add at the joints — the
viscous damping of ``iiwa`` (0.5 on every joint), ``panda`` (0.003) and ``double_pendulum`` (0.05) in their URDF
``<dynamics>`` — is left out (:meth:`~eombench.robots.model.Robot.rigid_bodies`), so that the benchmark compares
what every method and peer forms, and its rows stay those of the rigid bodies.  A file given by its path is read
whole, armature, damping and friction included (:class:`~eombench.robots.model.Joint`).

Robots are immutable, so each is built once per process and then shared.
"""

from __future__ import annotations

import functools
import importlib.metadata
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import pybullet_data

from eombench.robots import snapping
from eombench.robots.chains import MAX_CHAIN_DOF, random_chain
from eombench.robots.dh import load_dh_file
from eombench.robots.floating import make_floating
from eombench.robots.mjcf import load_mjcf
from eombench.robots.model import ModelError, Robot, validate
from eombench.robots.urdf import load_urdf

DATA = Path(__file__).resolve().parent / "data"
ROBOT_FILE_SUFFIXES = (".urdf", ".xml", ".yaml", ".yml", ".toml")
CHAIN_PREFIX = "chain:"
FLOATING_SUFFIX = "+floating"


# ---------------------------------------------------------------------------
# Where the third-party robot files live
# ---------------------------------------------------------------------------


@functools.cache
def example_robot_data(relative: str) -> Path:
    """Path of ``robots/<relative>`` in the example-robot-data package."""
    wanted = f"example-robot-data/robots/{relative}"
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        raise ModelError("the example-robot-data package is not installed; pip install example-robot-data",
                         source=relative) from None
    for file in files:
        if str(file).replace(os.sep, "/").endswith(wanted):
            return Path(file.locate())
    raise ModelError("example-robot-data has no such file (is the installed version too old?)", source=relative)


def pybullet_data_file(relative: str) -> Path:
    """Path of ``<relative>`` in the pybullet_data package."""
    path = Path(pybullet_data.getDataPath()) / relative
    if not path.is_file():
        raise ModelError("pybullet_data has no such file", source=str(path))
    return path


def _urdf(path: Callable[[], Path], *, name: str, fixed: tuple[str, ...] = (),
          floating: bool = False) -> Callable[[], Robot]:
    def build() -> Robot:
        return load_urdf(path(), name=name, fixed=fixed, floating=floating)

    return build


def _mjcf(path: Callable[[], Path], *, name: str) -> Callable[[], Robot]:
    def build() -> Robot:
        return load_mjcf(path(), name=name)

    return build


def _with_dh_table(build: Callable[[], Robot], filename: str) -> Callable[[], Robot]:
    """``build``'s robot carrying the DH table of ``filename`` as its equivalent DH description
    (:attr:`~eombench.robots.model.DHTable.same_frames` false), for the tools that read only DH."""
    def built() -> Robot:
        robot = build()
        table = load_dh_file(DATA / filename, name=robot.name).dh
        return replace(robot, dh=replace(table, same_frames=False))

    return built


def _dh_file(filename: str, *, name: str) -> Callable[[], Robot]:
    def build() -> Robot:
        return load_dh_file(DATA / filename, name=name)

    return build


# ---------------------------------------------------------------------------
# The catalogue
# ---------------------------------------------------------------------------

TALOS_GRIPPER_JOINTS = tuple(f"gripper_{side}_{part}" for side in ("left", "right") for part in (
    "joint", "inner_double_joint", "fingertip_1_joint", "fingertip_2_joint", "motor_single_joint",
    "inner_single_joint", "fingertip_3_joint"))
"""TALOS's gripper joints (seven a hand, six of them <mimic> the first), locked as the catalogue's ``panda``
locks its fingers: the humanoid's 30 joints of legs, torso, arms and head stay."""


@dataclass(frozen=True)
class CatalogueEntry:
    """A named robot: what :func:`list_robots` advertises and how to build it."""

    name: str
    dof: int
    joint_types: str
    source: str
    build: Callable[[], Robot]
    parametric: bool = False
    mobility: int | None = None
    """Degrees of freedom of a constrained mechanism (``dof`` counts its tree's coordinates); ``None``: an
    open tree, mobility = dof."""
    floating: bool = False
    """A floating base: the first six of ``dof`` are its free joint's coordinates (x y z yaw pitch roll)."""

    def describe(self) -> dict:
        return {"name": self.name, "dof": self.dof, "joint_types": self.joint_types, "source": self.source,
                "parametric": self.parametric, "mobility": self.dof if self.mobility is None else self.mobility,
                "base": "floating" if self.floating else "fixed"}


CATALOGUE: tuple[CatalogueEntry, ...] = (
    CatalogueEntry(
        "planar_2r", 2, "RR",
        "planar elbow arm, parametric in m1 m2 l1 l2 lc1 lc2 I1 I2 g (Spong, Hutchinson & Vidyasagar 2006); "
        "robots/data/planar_2r.yaml",
        _dh_file("planar_2r.yaml", name="planar_2r"), parametric=True),
    CatalogueEntry(
        "double_pendulum", 2, "RR",
        "example-robot-data: double_pendulum_description/urdf/double_pendulum.urdf",
        _urdf(lambda: example_robot_data("double_pendulum_description/urdf/double_pendulum.urdf"),
              name="double_pendulum")),
    CatalogueEntry(
        "scara", 4, "RRPR",
        "Adept Cobra 600 kinematics (Corke, Robotics Toolbox), illustrative inertias; robots/data/scara_dh.yaml",
        _dh_file("scara_dh.yaml", name="scara")),
    CatalogueEntry(
        "stanford", 6, "RRPRRR",
        "Stanford arm, Paul (1981) tables 6.5-6.6 via Corke's Robotics Toolbox (stanford.m); "
        "robots/data/stanford_dh.yaml",
        _dh_file("stanford_dh.yaml", name="stanford")),
    CatalogueEntry(
        "puma560", 6, "RRRRRR",
        "PUMA 560, Armstrong, Khatib & Burdick (1986) via Corke's Robotics Toolbox (Puma560); "
        "robots/data/puma560.urdf (DH table: puma560_dh.yaml)",
        _with_dh_table(_urdf(lambda: DATA / "puma560.urdf", name="puma560"), "puma560_dh.yaml")),
    CatalogueEntry(
        "ur5", 6, "RRRRRR",
        "example-robot-data: ur_description/urdf/ur5_robot.urdf",
        _urdf(lambda: example_robot_data("ur_description/urdf/ur5_robot.urdf"), name="ur5")),
    CatalogueEntry(
        "panda", 7, "RRRRRRR",
        "example-robot-data: panda_description/urdf/panda.urdf, fingers fixed",
        _urdf(lambda: example_robot_data("panda_description/urdf/panda.urdf"), name="panda",
              fixed=("panda_finger_joint1", "panda_finger_joint2"))),
    CatalogueEntry(
        "iiwa", 7, "RRRRRRR",
        "pybullet_data: kuka_iiwa/model.urdf (KUKA LBR iiwa)",
        _urdf(lambda: pybullet_data_file("kuka_iiwa/model.urdf"), name="iiwa")),
    CatalogueEntry(
        "fourbar", 3, "RRR",
        "planar crank-rocker four-bar linkage, a closed chain (loop cut at the coupler-rocker joint, mobility 1), "
        "parametric in l0 l1 l2 l3 m1-m3 lc1-lc3 I1-I3 g (Uicker, Pennock & Shigley 2011); robots/data/fourbar.yaml",
        _dh_file("fourbar.yaml", name="fourbar"), parametric=True, mobility=1),
    CatalogueEntry(
        "slider_crank", 3, "RRP",
        "planar in-line slider-crank, a closed chain (loop cut at the rod-slider pin, mobility 1), parametric in "
        "l1 l2 m1-m3 lc1 lc2 I1-I3 g (Haug 1989); robots/data/slider_crank.yaml",
        _dh_file("slider_crank.yaml", name="slider_crank"), parametric=True, mobility=1),
    CatalogueEntry(
        "five_bar", 4, "RRRR",
        "planar five-bar parallel robot, a closed chain (loop cut where the distal links meet, mobility 2), "
        "parametric in d l1-l4 m1-m4 lc1-lc4 I1-I4 g (Merlet 2006); robots/data/five_bar.yaml",
        _dh_file("five_bar.yaml", name="five_bar"), parametric=True, mobility=2),
    CatalogueEntry(
        "delta", 12, "RRRRRRRRRPPP",
        "Delta parallel robot (Clavel 1988), a spatial closed chain: three legs of upper arm, universal joint and "
        "single rod, ball-jointed (<connect>) to a platform that translates on x, y, z slides (9 loop rows, "
        "mobility 3); robots/data/delta.xml",
        _mjcf(lambda: DATA / "delta.xml", name="delta"), mobility=3),
    CatalogueEntry(
        "panda_fingers", 9, "RRRRRRRPP",
        "example-robot-data: panda_description/urdf/panda.urdf with its fingers, panda_finger_joint2 coupled to "
        "panda_finger_joint1 by its <mimic> (a joint coupling, mobility 8)",
        _urdf(lambda: example_robot_data("panda_description/urdf/panda.urdf"), name="panda_fingers"), mobility=8),
    CatalogueEntry(
        "solo12", 18, "PPPRRR" + "R" * 12,
        "example-robot-data: solo_description/robots/solo12.urdf (ODRI Solo-12 quadruped), floating base",
        _urdf(lambda: example_robot_data("solo_description/robots/solo12.urdf"), name="solo12", floating=True),
        floating=True),
    CatalogueEntry(
        "anymal_c", 18, "PPPRRR" + "R" * 12,
        "example-robot-data: anymal_c_simple_description/urdf/anymal.urdf (ANYbotics ANYmal C), floating base",
        _urdf(lambda: example_robot_data("anymal_c_simple_description/urdf/anymal.urdf"), name="anymal_c",
              floating=True), floating=True),
    CatalogueEntry(
        "talos", 36, "PPPRRR" + "R" * 30,
        "example-robot-data: talos_data/robots/talos_full_v2.urdf (PAL Robotics TALOS humanoid: legs, torso, arms "
        "and head), floating base, the 14 gripper joints fixed",
        _urdf(lambda: example_robot_data("talos_data/robots/talos_full_v2.urdf"), name="talos", floating=True,
              fixed=TALOS_GRIPPER_JOINTS), floating=True),
    CatalogueEntry(
        "iris", 6, "PPPRRR",
        "example-robot-data: iris_description/robots/iris_simple.urdf (3DR Iris quadrotor, one rigid body), "
        "floating base",
        _urdf(lambda: example_robot_data("iris_description/robots/iris_simple.urdf"), name="iris", floating=True),
        floating=True),
    CatalogueEntry(
        "space_manipulator", 13, "PPPRRR" + "R" * 7,
        "a free-flying satellite with a 7-DoF S-R-S arm, no gravity (illustrative mass properties); "
        "robots/data/space_manipulator.yaml",
        _dh_file("space_manipulator.yaml", name="space_manipulator"), floating=True),
)
_BY_NAME = {entry.name: entry for entry in CATALOGUE}

CHAIN_FAMILY = {
    "name": "chain:N",
    "dof": None,
    "family": True,
    "spec": "chain:N or chain:N:SEED",
    "parameters": {"N": f"number of joints, 1 <= N <= {MAX_CHAIN_DOF}; the robot has N DoF",
                   "SEED": "random seed, 0 by default"},
    "joint_types": "random, 1 in 4 P",
    "source": f"seeded random spatial chain, chain:N or chain:N:SEED (1 <= N <= {MAX_CHAIN_DOF}, seed 0 by default)",
    "description": "a seeded random spatial chain of N joints on a fixed base: random joint axes and placements, "
                   "about one prismatic joint in four, mass properties of a real rigid body; the same spec always "
                   "gives the same robot",
    "parametric": False,
}


def list_robots() -> dict:
    """The catalogue as ``{"robots": [...], "families": [...]}``; nothing is built.

    ``robots``: one entry per named robot, each with ``name``, ``dof`` (an
    integer), ``joint_types`` (``"RRPRRR"``), ``source`` (citation and file) and
    ``parametric``.  ``families``: specs with a parameter, such as ``chain:N``,
    with ``dof`` null (it is a parameter), ``family`` true, the ``spec`` syntax,
    its ``parameters``, ``joint_types``, ``source``, ``description`` and
    ``parametric``.
    """
    return {"robots": [entry.describe() for entry in CATALOGUE],
            "families": [{**CHAIN_FAMILY, "parameters": dict(CHAIN_FAMILY["parameters"])}]}


def robot_names() -> list[str]:
    """The catalogue names, in catalogue order."""
    return [entry.name for entry in CATALOGUE]


def get_robot(spec: str) -> Robot:
    """The robot named by ``spec`` (see the module docstring), built once per process, with the float noise of its
    files snapped (:mod:`eombench.robots.snapping`; ``EOMBENCH_SNAP=off`` leaves the files as written).

    Raises
    ------
    ModelError
        For an unknown name (listing the known ones), a malformed ``chain:``
        spec, a missing or unsupported file, or a model that is not valid.
    """
    return _snapped(_resolve(spec), snapping.tolerance())


@functools.lru_cache(maxsize=64)
def _snapped(robot: Robot, tol: float | None) -> Robot:
    return snapping.snap(robot, tol)


def _resolve(spec: str) -> Robot:
    """:func:`get_robot`'s robot as its file or family gives it."""
    if not isinstance(spec, str) or not spec.strip():
        raise ModelError(_unknown_message(spec))
    spec = spec.strip()
    if spec.endswith(FLOATING_SUFFIX) and spec not in _BY_NAME:
        return _floating_robot(spec[:-len(FLOATING_SUFFIX)].strip())
    if spec in _BY_NAME:
        return _catalogue_robot(spec)
    if spec.startswith(CHAIN_PREFIX):
        return random_chain(*_parse_chain(spec))
    if _is_path(spec):
        return _path_robot(spec)
    raise ModelError(_unknown_message(spec))


def robot_file(spec: str) -> Path | None:
    """The file a spec names (``arm.urdf``, ``arm.urdf+floating``), resolved; ``None`` for a catalogue name or a
    family."""
    spec = spec.strip()
    if spec.endswith(FLOATING_SUFFIX) and spec not in _BY_NAME:
        spec = spec[:-len(FLOATING_SUFFIX)].strip()
    return Path(spec).expanduser().resolve() if _is_path(spec) else None


def short_names(specs) -> dict[str, str]:
    """How the verbs show each robot of ``specs``: a file by its name (``arm.urdf``, ``arm.urdf+floating``), with as
    many of its folders before it as tell two files of one name apart (``left/arm.urdf``, ``right/arm.urdf``);
    anything else as given.  The path itself is said once, in a run's header (:func:`robot_file`)."""
    specs = list(dict.fromkeys(specs))
    files = {s: robot_file(s) for s in specs if robot_file(s) is not None}
    depth = dict.fromkeys(files, 1)

    def shown(s: str) -> str:
        floating = s.strip().endswith(FLOATING_SUFFIX) and s.strip() not in _BY_NAME
        return "/".join(files[s].parts[-depth[s]:]) + (FLOATING_SUFFIX if floating else "")

    while True:
        seen: dict[str, list[str]] = {}
        for s in files:
            seen.setdefault(shown(s), []).append(s)
        clashes = [s for group in seen.values() if len(group) > 1 for s in group if depth[s] < len(files[s].parts)]
        if not clashes:
            return {s: shown(s) if s in files else s for s in specs}
        for s in clashes:
            depth[s] += 1


def robot_files_header(specs, names: dict[str, str] | None = None) -> list[str]:
    """The header of a run: each robot file's path, once, under the name the rest of the run shows it by
    (``names``, default :func:`short_names`)."""
    specs = list(dict.fromkeys(specs))
    names = names or short_names(specs)
    return [f"robot {names[s]}: {robot_file(s)}" for s in specs if robot_file(s) is not None]


def short_name(spec: str) -> str:
    """:func:`short_names` of one robot."""
    return short_names([spec])[spec]


def _is_path(spec: str) -> bool:
    return spec not in _BY_NAME and (spec.lower().endswith(ROBOT_FILE_SUFFIXES) or os.path.sep in spec or "/" in spec)


def _path_robot(spec: str, floating: bool = False) -> Robot:
    """The robot of the file ``spec`` (checked: exists, is a file of a known type), its base set free with
    ``floating``."""
    path = Path(spec).expanduser()
    if path.exists() and not path.is_file():
        raise ModelError("exists but is not a robot file (eombench reads .urdf, .xml (MJCF), .yaml, .yml and "
                         ".toml files)", source=spec)
    if not path.is_file():
        raise ModelError("no such robot file; check the path, or give a catalogue name (see 'eombench robots')",
                         source=spec)
    if path.suffix.lower() not in ROBOT_FILE_SUFFIXES:
        raise ModelError(f"unsupported robot file type '{path.suffix}'; give a .urdf, .xml (MJCF), .yaml, .yml "
                         "or .toml file", source=spec)
    resolved = path.resolve()
    stat = resolved.stat()
    return _file_robot(str(resolved), stat.st_mtime_ns, stat.st_size, floating)


def _unknown_message(spec) -> str:
    return (f"unknown robot {spec!r}; known: {', '.join(robot_names())}, chain:N, chain:N:SEED; "
            "or give a path to a .urdf, .yaml or .toml file, or to an MJCF .xml file; any of them followed by "
            f"'{FLOATING_SUFFIX}' sets its base free")


def _parse_chain(spec: str) -> tuple[int, int]:
    parts = spec[len(CHAIN_PREFIX):].split(":")
    usage = f"write chain:N or chain:N:SEED with an integer 1 <= N <= {MAX_CHAIN_DOF} and an integer SEED >= 0"
    if len(parts) > 2:
        raise ModelError(f"too many fields; {usage}", source=spec)
    try:
        dof = int(parts[0])
        seed = int(parts[1]) if len(parts) == 2 else 0
    except ValueError:
        raise ModelError(f"not an integer; {usage}", source=spec) from None
    if not 1 <= dof <= MAX_CHAIN_DOF:
        raise ModelError(f"N = {dof} is out of range; {usage}", source=spec)
    if seed < 0:
        raise ModelError(f"SEED = {seed} is negative; {usage}", source=spec)
    return dof, seed


def _floating_robot(spec: str) -> Robot:
    """The robot of ``spec`` with its base set free (a file of one free body and no joint, a quadrotor, too)."""
    robot = _path_robot(spec, floating=True) if _is_path(spec) else _resolve(spec)
    if robot.floating and not _is_path(spec):
        raise ModelError(f"the robot floats already (free joint '{robot.base.name}'); drop '{FLOATING_SUFFIX}'",
                         source=spec + FLOATING_SUFFIX)
    return robot if robot.floating else _set_free(robot)


@functools.lru_cache(maxsize=32)
def _set_free(robot: Robot) -> Robot:
    return validate(replace(make_floating(robot), name=f"{robot.name}{FLOATING_SUFFIX}"))


@functools.cache
def _catalogue_robot(name: str) -> Robot:
    """The named robot: its file's rigid bodies (the module docstring)."""
    return validate(_BY_NAME[name].build().rigid_bodies())


@functools.lru_cache(maxsize=32)
def _file_robot(path: str, mtime_ns: int, size: int, floating: bool = False) -> Robot:
    """Keyed by modification time and size too, so an edited file is read again.  ``floating``: the file's
    robot with its base set free (a URDF's root link; the others' base, made free after reading)."""
    if path.lower().endswith(".urdf"):
        robot = load_urdf(path, floating=floating)
        return validate(robot if not floating else replace(robot, name=f"{robot.name}{FLOATING_SUFFIX}"))
    robot = validate(load_mjcf(path)) if path.lower().endswith(".xml") else load_dh_file(path)
    return _set_free(robot) if floating and not robot.floating else robot
