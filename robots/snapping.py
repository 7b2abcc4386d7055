"""The model without float noise: rotation entries and lengths that a file's rounding put next to an exact value.

A URDF's ``rpy="0 0 1.5707963"`` or a rotation composed in floats (a fixed joint merged into its child, an inertial
frame turned by its own ``rpy``) puts entries of 1e-12…1e-17 where the rotation has an exact 0 or ±1: the iiwa's
joints carry 24, anymal's 52.  Every symbolic row then carries them: a product with 6e-17 is a term like any other,
so a rotation about ``z`` costs what a general rotation costs, and the expressions of every method grow with
them (sympy's Kane on the iiwa: 161 s as written, 23 s without).

:func:`snap` puts each entry of a numeric rotation (the joints' origins, the welds' frames) that lies within
:data:`ROTATION_TOLERANCE` of ``0``, ``±1``, ``±1/2``, ``±√2/2`` or ``±√3/2`` — the sines and cosines of the
multiples of 30° and 45° — on that value, and keeps the result only if it is still a rotation (orthogonal to
:data:`ORTHOGONALITY` and of determinant 1; otherwise the matrix stays as it was); and each position (the joints'
origins, the centres of mass) within :data:`LENGTH_TOLERANCE` metres of 0 on 0.  The dynamics move by less than the
tolerances (relative 1e-10): the engines agree with the files as written to that (``tests/test_snapping.py``).

It is done once, where every robot is loaded (:func:`eombench.robots.catalogue.get_robot`), so every method, peer,
engine and verb sees the same model; the run's provenance says the tolerance (``snap``), and each row how many
entries were moved (``snapped``).  ``EOMBENCH_SNAP=off`` (``eombench --no-snap``) turns it off.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

from eombench.robots.model import Robot

ROTATION_TOLERANCE = 1e-10
"""How far a rotation entry may lie from an exact value to be put on it."""
LENGTH_TOLERANCE = 1e-12
"""How far (metres) a position may lie from 0 to be put on it."""
ORTHOGONALITY = 1e-12
"""The largest ``|RᵀR − 1|`` entry of a snapped rotation that is kept."""
VARIABLE = "EOMBENCH_SNAP"
"""``off`` (or ``0``): no snapping; a number: the rotation tolerance instead of :data:`ROTATION_TOLERANCE`."""

_EXACT = (0.0, 1.0, -1.0, 0.5, -0.5, math.sqrt(0.5), -math.sqrt(0.5), math.sqrt(3) / 2, -math.sqrt(3) / 2)


def tolerance() -> float | None:
    """The rotation tolerance in force (:data:`VARIABLE`), or ``None`` when snapping is off."""
    text = os.environ.get(VARIABLE, "").strip().lower()
    if text in ("off", "0", "no", "false"):
        return None
    try:
        return float(text) if text else ROTATION_TOLERANCE
    except ValueError:
        return ROTATION_TOLERANCE


def _snap_entry(x, tol: float):
    if not isinstance(x, float):
        return x, False
    for exact in _EXACT:
        if x != exact and abs(x - exact) <= tol:
            return exact, True
    return x, False


def _orthogonal(R) -> bool:
    for i in range(3):
        for j in range(3):
            dot = sum(R[k][i] * R[k][j] for k in range(3))
            if abs(dot - (1.0 if i == j else 0.0)) > ORTHOGONALITY:
                return False
    det = (R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1]) - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
           + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]))
    return abs(det - 1.0) <= ORTHOGONALITY


def snap_rotation(R, tol: float = ROTATION_TOLERANCE) -> tuple[tuple, int]:
    """``R`` with its near-exact entries put on the exact values, and how many moved (``R`` unchanged and 0 when
    the snapped matrix would not be a rotation, or ``R`` is symbolic)."""
    if not all(isinstance(x, (int, float)) for row in R for x in row):
        return R, 0
    snapped, moved = [], 0
    for row in R:
        out = []
        for x in row:
            y, changed = _snap_entry(x, tol)
            out.append(y)
            moved += changed
        snapped.append(tuple(out))
    if not moved or not _orthogonal(snapped):
        return R, 0
    return tuple(snapped), moved


def _snap_length(v) -> tuple[tuple, int]:
    out, moved = [], 0
    for x in v:
        if isinstance(x, float) and x != 0.0 and abs(x) <= LENGTH_TOLERANCE:
            out.append(0.0)
            moved += 1
        else:
            out.append(x)
    return tuple(out), moved


def snap(robot: Robot, tol: float | None = ROTATION_TOLERANCE) -> Robot:
    """``robot`` with its float noise snapped (the module docstring); the count in :attr:`Robot.snapped`.  With
    ``tol`` ``None``, ``robot`` itself."""
    if tol is None:
        return robot
    moved = 0
    joints = []
    for j in robot.joints:
        R, a = snap_rotation(j.origin_rotation, tol)
        xyz, b = _snap_length(j.origin_xyz)
        moved += a + b
        joints.append(replace(j, origin_rotation=R, origin_xyz=xyz) if a or b else j)
    links = []
    for link in robot.links:
        com, c = _snap_length(link.com)
        moved += c
        links.append(replace(link, com=com) if c else link)
    constraints = []
    for c in robot.constraints:
        if hasattr(c, "rotation1"):
            R1, a = snap_rotation(c.rotation1, tol)
            R2, b = snap_rotation(c.rotation2, tol)
            moved += a + b
            c = replace(c, rotation1=R1, rotation2=R2) if a or b else c
        constraints.append(c)
    if not moved:
        return robot
    return replace(robot, joints=tuple(joints), links=tuple(links), constraints=tuple(constraints),
                   snapped=robot.snapped + moved)


__all__ = ["LENGTH_TOLERANCE", "ORTHOGONALITY", "ROTATION_TOLERANCE", "VARIABLE", "snap", "snap_rotation",
           "tolerance"]
