"""The cell protocol: what a cell process and its supervisor say to each other, and the limits they share.

The parent writes a spec (JSON) to the cell's stdin: ``kind`` (the job: :data:`JOBS`), the cell's key, its limits.
The cell reports its phases as they happen, each as one line ``EOMBENCH-PHASE {...}`` —
``{"phase": "formation"}`` as its formation begins, ``{"phase": "check", "formed": {...}}`` as its check begins,
``{"partial": {counts}}`` as each count is known, ``{"step": "what it is doing"}`` within a phase (for the progress
a user sees; no limit depends on it) — and its result as one line ``EOMBENCH-RESULT {...}``.
Each phase has a time limit of its own (start-up, formation, check) and the memory limit holds throughout.
Imports nothing of eombench: both sides use it.
"""

from __future__ import annotations

RESULT_MARKER = "EOMBENCH-RESULT "
PHASE_MARKER = "EOMBENCH-PHASE "

JOBS = ("cell", "reference", "evaluate", "evaluate-pinocchio")
"""The jobs a cell process runs (the spec's ``kind``): a bench cell, the reference of a robot and target, an
``eombench evaluate`` cell (generated code), and Pinocchio's own functions timed for it."""

STARTUP_TIMEOUT = 300.0
"""Limit of a cell's start-up (interpreter, imports, loading the robot) before its formation begins."""

DEFAULT_CHECK_TIMEOUT = 900.0
"""Default limit of a bench cell's check and operation counting (``bench --check-timeout``)."""

DEFAULT_EVALUATION_CHECK_TIMEOUT = 1800.0
"""Default limit of an evaluate cell's check phase, which generates, compiles, checks and times the code
(``evaluate --check-timeout``): more work than a bench cell's check, so a longer default."""

DEFAULT_MAX_OPS = 150_000
"""The default of ``evaluate --max-ops``: the largest function (its operations after CSE, ``ops_after_cse``)
whose code a cell generates and compiles.  GCC's time on one function grows about as the square of its size
(measured on talos's ``newton_euler`` from SymEngine's printer: 36k operations compiled in 27 s, 106k in 5.5 min
at ``-O2``, each build; SymEngine's ``cse`` took another 406 s for the cell); by that growth a function of 150k
operations takes ~11 min a build, and with its generation the cell's check comes near the default
``--check-timeout`` of 1,800 s.  A larger function would only run the cell into that limit, having taken half an
hour of the run's two cores."""

HARD_LIMIT = "the hard memory limit"
"""Words of every row whose allocation was refused by the cell's own limit
(:func:`~eombench.benchmarks.runner.child.arm_memory_limit`)."""

OUT_OF_MEMORY = ("std::bad_alloc", "Cannot allocate memory", "out of memory", "can't start new thread")
"""What a failed allocation says when a C or C++ library passes it on as another exception."""


def out_of_memory(error: BaseException) -> bool:
    """Whether ``error`` is an allocation that failed (Python's ``MemoryError``, or a C/C++ library's
    failure passed on as another exception)."""
    return isinstance(error, MemoryError) or any(words in str(error) for words in OUT_OF_MEMORY)


__all__ = ["DEFAULT_CHECK_TIMEOUT", "DEFAULT_EVALUATION_CHECK_TIMEOUT", "DEFAULT_MAX_OPS", "HARD_LIMIT", "JOBS",
           "OUT_OF_MEMORY", "PHASE_MARKER", "RESULT_MARKER", "STARTUP_TIMEOUT", "out_of_memory"]
