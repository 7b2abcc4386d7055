"""What the peers' tests ask of a peer's result: its a, Γ, Q beside newton_euler's."""

from __future__ import annotations

import numpy as np

from eombench.benchmarks import reduction
from eombench.methods.registry import get_method


def relative_differences(values: reduction.Canonical, checks, q, robot) -> dict[str, float]:
    """max |x − y| / max |y| of a, Γ, Q read off a peer's result at ``q`` against newton_euler's; every
    structure check of the peer's reduction must pass."""
    assert all(c.ok for c in checks), [(c.name, c.detail) for c in checks if not c.ok]
    reference, _ = reduction.float_reduction(get_method("newton_euler").form(robot, "sympy"), q)
    return {k: float(np.abs(getattr(values, k) - getattr(reference, k)).max()
                     / max(1e-300, np.abs(getattr(reference, k)).max())) for k in ("a", "gamma", "Q")}
