"""Peers: the tools a user would pick today to get a robot's equations of motion, beside eombench's methods.

One module per tool, each listing its peers in ``PEERS``: :mod:`.mechanics` (sympy.physics.mechanics),
:mod:`.casadi_peers` (urdf2casadi, adam), :mod:`.drake` (Drake's symbolic ``MultibodyPlant``), :mod:`.rtb`
(roboticstoolbox-python), :mod:`.skidy` (DFKI's skidy).  The contract they fulfil is :mod:`.base`.  The modules
are found by listing this folder (benchopt's habit): a new peer is one file with its ``PEERS`` and its tests, and
nothing here names it.  A tool is imported only when its peer forms (each module imports its tool inside the
functions that use it), so a missing tool makes its peer ``unavailable``, not this package unimportable.

May import: :mod:`eombench.benchmarks.harness`, :mod:`eombench.benchmarks.engines`,
:mod:`eombench.benchmarks.results`, :mod:`eombench.methods`, :mod:`eombench.robots`, :mod:`eombench.graph`.
"""

from __future__ import annotations

import importlib
import pkgutil

from eombench.benchmarks.peers.base import (
    NOT_APPLICABLE,
    PEER_ENGINES,
    UNAVAILABLE,
    NotApplicable,
    Peer,
    PeerUnavailable,
)

CONTRACT = "base"
"""The module of this folder that holds the contract, not peers."""


def _peer_modules() -> list:
    """Every module of this folder but the contract (and private ones), in the order of their names."""
    return [importlib.import_module(f"{__name__}.{info.name}")
            for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name)
            if info.name != CONTRACT and not info.name.startswith("_")]


PEERS: dict[str, type[Peer]] = {cls.name: cls for module in _peer_modules() for cls in module.PEERS}
"""Every peer by name, in the order of the tables (by module, then as each module lists them)."""


def get_peer(name: str) -> Peer:
    return PEERS[name]()


def default_peers() -> list[str]:
    """The peers of a bench whose ``--methods`` are not given: all but the labelled traps."""
    return [name for name, cls in PEERS.items() if cls.default]


__all__ = ["NOT_APPLICABLE", "NotApplicable", "PEERS", "PEER_ENGINES", "Peer", "PeerUnavailable", "UNAVAILABLE",
           "default_peers", "get_peer"]
