"""The row schema: what a cell forms and times (its *target*, and the terms each target asks for), the statuses
of a row, its columns and keys, for the stores of ``bench``/``scale`` and of ``evaluate``.

Every row of a store has one target, and rows are compared (ratios, rankings, figures) only
with rows of the same target: like with like.

=============  ===============================================  ======================  ===============
target         terms                                            who forms it            timed in
=============  ===============================================  ======================  ===============
``canonical``  ``a``, ``Γ``, ``Q`` of (10.9)                    eombench's methods      ``canonical_s``
``mhg``        ``M(q)``, ``h(q, q̇) = C(q, q̇) q̇``, ``g(q)``     methods and peers       ``mhg_s``
``tau``        the inverse dynamics ``τ(q, q̇, q̈)``             methods and peers       ``equations_s``
``regressor``  the regressor ``Y = ∂τ/∂π`` of ``τ = Y π``        eombench's methods      ``regressor_s``
=============  ===============================================  ======================  ===============

``canonical`` is eombench's own: no peer forms the Christoffel symbols.  ``mhg`` is what Drake's
``MultibodyPlant``, adam and urdf2casadi's CRBA route give (the terms of ``M q̈ + h + g = τ``);
eombench's methods form it from their own equations (10.9) (:func:`~eombench.benchmarks.harness.canonical.mhg_terms`).
``tau`` is what a recursive Newton–Euler gives, and the form in which the classic operation counts
are published.  ``regressor`` is the form (10.9) takes for identification, linear in the bodies' standard
parameters ``π`` (:mod:`eombench.robots.inertial`): formed on the robot with the bodies' ``m``, ``c``, ``J_C`` as
symbols, by a method's own route or read off its equations
(:func:`~eombench.benchmarks.harness.regressor.regressor_terms`); no peer forms it symbolically, and Pinocchio's
numeric ``computeJointTorqueRegressor`` is its reference.  A constrained robot (10.40) forms the terms of its tree
(``λ = 0``) beside its multiplier terms.
"""

from __future__ import annotations

from eombench.graph.dag import OPERATION_KINDS

TARGETS = ("canonical", "mhg", "tau", "regressor")
"""Every target, in the order of the tables."""

DEFAULT_BENCH_TARGETS = ("canonical", "mhg", "tau")
"""What ``eombench bench`` forms unless told: the three of (10.9) itself, so that every peer meets eombench on its own
terms; ``regressor`` (no peer's) when asked for (``--target regressor`` or ``all``)."""

TERMS = {"canonical": "a, Γ, Q", "mhg": "M, h, g", "tau": "τ", "regressor": "Y"}
"""The terms a row of each target formed (its ``terms`` column)."""

SECONDS = {"canonical": "canonical_s", "mhg": "mhg_s", "tau": "equations_s", "regressor": "regressor_s"}
"""The column of a row's formation time for its target: what the row is ranked and compared by."""

TITLES = {"canonical": "the canonical form (10.9): a, Γ, Q",
          "mhg": "M(q), h(q, q̇) = C(q, q̇) q̇ and g(q)",
          "tau": "the inverse dynamics τ(q, q̇, q̈)",
          "regressor": "the regressor Y(q, q̇, q̈) = ∂τ/∂π of the standard parameters"}
"""What each target forms, in words, for table titles."""

NO_PEER_FORMS = {"canonical": "no peer forms the Christoffel symbols Γ of (10.9); the peers meet eombench under "
                              "--target mhg and tau",
                 "regressor": "no peer forms the regressor of the inertial parameters symbolically (Pinocchio's "
                              "computeJointTorqueRegressor, numeric, is the reference)"}
"""Why no peer takes a target at all (the reason of their ``not applicable`` rows)."""


def parse_targets(text: str) -> list[str]:
    """``canonical``, ``mhg``, ``tau``, ``regressor``, a comma list of them, or ``all``; raises ``ValueError`` with the
    known ones."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    if names == ["all"]:
        return list(TARGETS)
    unknown = [t for t in names if t not in TARGETS]
    if not names or unknown:
        raise ValueError(f"--target {text!r} is not known; give {', '.join(TARGETS)}, a comma list of them, or all")
    return list(dict.fromkeys(names))


# ---------------------------------------------------------------------------
# Rows of bench and scale (results.jsonl)
# ---------------------------------------------------------------------------

STATUSES = ("ok", "timeout", "memory", "error", "skipped", "not applicable", "unavailable")
"""The ``status`` of a row: of the formation alone (the check has its own ``check_status``)."""

KILLED = ("timeout", "memory")
"""A formation stopped by a limit: the rest of its group (repetitions, larger N) is ``skipped``."""

PREDICTED = "not run: the formation at N"
"""How the error of a ``scale`` cell skipped on its predicted formation time begins (the power law of its
group's last sizes put it over the time limit; :mod:`eombench.benchmarks.runner.bench`)."""

CHECK_STOPPED = "not run: the check at N"
"""How the error of a ``scale`` cell skipped after the check of a smaller size ran past its limit begins: the check
is the harness's own work, and a larger size's would only run past it again, so the series stops there, and says
that it was the harness's limit, not the method's."""

REFUSED = ("not applicable", "unavailable")
"""A peer that cannot take the cell: the same for every cell of its group (repetitions, larger N)."""

CELL_COLUMNS = ["robot", "method", "backend", "repetition", "target"]
"""The key of a cell: the newest row of each key is the current one."""

ROW_FIELDS = ("source_hash", "dof", "mobility", "snapped", "terms", "import_s", "equations_s", "canonical_s", "mhg_s",
              "regressor_s", "parameters",
              "floor_s", "floor_job_s", "floor_error",
              "peak_rss_mb", "startup_s", "check_s", "count_s", "wall_s", "ops_before_cse", "ops_after_cse",
              "ops_equations_before_cse",
              "ops_equations_after_cse", "ops_a_after_cse", "ops_gamma_after_cse", "ops_Q_after_cse",
              "ops_M_after_cse", "ops_h_after_cse", "ops_g_after_cse",
              *(f"ops_{kind}_after_cse" for kind in OPERATION_KINDS),
              *(f"ops_equations_{kind}_after_cse" for kind in OPERATION_KINDS), "signal", "error")
"""The fields a row takes from its cell's result (besides its key, the run and the check's verdict)."""


# ---------------------------------------------------------------------------
# Rows of evaluate (evaluation.jsonl)
# ---------------------------------------------------------------------------

EVALUATION_FILENAME = "evaluation.jsonl"
"""The store of ``eombench evaluate`` in its folder (beside ``results.jsonl``)."""

EVALUATION_KEY = ("robot", "method", "backend", "function", "build")
"""The key of an evaluation row."""

PINOCCHIO = "pinocchio"
"""The ``method`` of Pinocchio's own rows in an evaluation store."""

GENERATED_BUILDS = ("O2", "O3-native", "numpy")
"""How the generated code is built: C at ``-O2``, C at ``-O3 -march=native``, and the NumPy module."""

PINOCCHIO_BACKENDS = {"c++": "O3-native", "python": "python"}

IDENTIFICATION_FILENAME = "identification.jsonl"
"""The store of ``eombench identify`` in its folder (beside ``results.jsonl``): one row per experiment (robot, method,
backend, seed), with the true and identified base parameters at each noise level and the torque residuals."""
"""Pinocchio's rows: its C++ (built like the generated C at ``-O3 -march=native``) and its Python bindings."""


__all__ = ["CELL_COLUMNS", "CHECK_STOPPED", "DEFAULT_BENCH_TARGETS", "EVALUATION_FILENAME", "EVALUATION_KEY",
           "IDENTIFICATION_FILENAME",
           "GENERATED_BUILDS", "KILLED", "NO_PEER_FORMS", "PINOCCHIO", "PINOCCHIO_BACKENDS", "REFUSED", "ROW_FIELDS",
           "SECONDS", "STATUSES",
           "TARGETS", "TERMS", "TITLES", "parse_targets"]
