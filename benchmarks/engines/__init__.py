"""Reference engines: Pinocchio, MuJoCo and PyBullet behind one interface.

``ENGINES`` maps each engine name to its class (a subclass of
:class:`~.base.ReferenceEngine`); :func:`get_engine` looks one up.  An engine
whose library cannot be imported is registered as a placeholder class that
raises :class:`EngineUnavailable`, with the import error, when it is
instantiated, so that the other engines stay usable.
"""

from __future__ import annotations

import importlib

from .base import EngineResult, ReferenceEngine

__all__ = ["ENGINES", "EngineResult", "EngineUnavailable", "ReferenceEngine", "get_engine"]


class EngineUnavailable(ImportError):
    """A reference engine whose library is not installed or does not import."""


def _unavailable(name: str, distribution: str, error: ImportError) -> type[ReferenceEngine]:
    message = (f"reference engine '{name}' is not available ({error}); install it with "
               f"'pip install {distribution}'")

    class UnavailableEngine(ReferenceEngine):
        __doc__ = message

        def __init__(self, robot=None):
            raise EngineUnavailable(message)

        def _load(self, robot):  # pragma: no cover - never reached
            raise EngineUnavailable(message)

        _mass_matrix = _velocity_term = _gravity_term = _load

    UnavailableEngine.name = name
    UnavailableEngine.distribution = distribution
    UnavailableEngine.__name__ = UnavailableEngine.__qualname__ = f"Unavailable{name.capitalize()}Engine"
    return UnavailableEngine


def _engine_class(name: str, module: str, class_name: str, distribution: str) -> type[ReferenceEngine]:
    try:
        return getattr(importlib.import_module(f"{__name__}.{module}"), class_name)
    except ImportError as error:
        return _unavailable(name, distribution, error)


ENGINES: dict[str, type[ReferenceEngine]] = {
    "pinocchio": _engine_class("pinocchio", "pinocchio_engine", "PinocchioEngine", "pin"),
    "mujoco": _engine_class("mujoco", "mujoco_engine", "MujocoEngine", "mujoco"),
    "pybullet": _engine_class("pybullet", "pybullet_engine", "PyBulletEngine", "pybullet"),
}


def get_engine(name: str) -> type[ReferenceEngine]:
    """The engine class registered as ``name`` (``'pinocchio'``, ``'mujoco'`` or ``'pybullet'``).

    Raises
    ------
    ValueError
        For an unknown name; the message lists the known ones.
    """
    try:
        return ENGINES[name]
    except KeyError:
        raise ValueError(f"unknown reference engine '{name}'; choose one of {', '.join(ENGINES)}") from None
