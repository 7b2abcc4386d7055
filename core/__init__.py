"""eombench: a comparative benchmark of the automatic formation of robot equations of motion.

Every classical method of forming the equations of motion ends in one form (10.9),
``Σ a_αγ q̈^α + ΣΣ Γ_αβ,γ q̇^α q̇^β = Q_γ``; each method here is a plugin that forms it its own way, and the
harness proves that all of them reduce to the same (10.9), agree with the reference engines and the tools in
use today, and times them.

This folder, ``core/``, is the package root: it holds what belongs to none of the rooms the repository shows at its
top (``methods/``, ``robots/``, ``benchmarks/``, ``reports/``, each a subpackage mapped to its import name by
``pyproject.toml``'s ``package-dir``): the input error, the cache folder and the expression-graph core, which
``robots`` uses and so cannot stand in ``methods``.

The layers, each importing only those below it (a contract in the test suite, ``make lint``, enforces it):

=======================================  ============================================================
``eombench.benchmarks.cli``, ``.api``     the ``eombench`` verbs; the Python API for notebooks (:mod:`eombench.api`)
``eombench.benchmarks.runner``            cells: protocol, supervisor, bench and evaluation runners
``eombench.reports``                      reports and the teaching pages (never the runner or the CLI)
``eombench.benchmarks.peers``, ``.codegen``  the tools in use today; code from the formed equations
``eombench.benchmarks.harness``           the checks: reduction, identities, verify, references
``eombench.benchmarks.engines``           the reference engines (Pinocchio, MuJoCo, PyBullet, Drake)
``eombench.benchmarks.results``           the row schema, the store and its analysis
``eombench.methods``                      the plugin contract, the symbolic backends, the methods
``eombench.robots``                       robot models, their files, constraints and the catalogue
``eombench.graph``                        expression graphs (hash-consed DAGs) and their readers
``eombench.errors``, ``eombench.cache``  the input error every layer raises; where compiled helpers are kept
``eombench.notation``                     the handout's labels, ``a_12``, ``Γ_12,1``: indices from 1 in all printed
=======================================  ============================================================

From Python (a notebook), the names of :mod:`eombench.api` stand here: ``eombench.__version__``,
``eombench.robot(spec)``, ``eombench.available_methods()``, ``eombench.form(robot, method, backend)``,
``eombench.explain(robot, method)``, ``eombench.verify(spec, methods)``, ``eombench.regressor(spec, method)``,
``eombench.load(store)``,
``eombench.report(stores, out)``.  They are resolved on first use (PEP 562's module ``__getattr__``), not imported
with the package: the API stands on every layer (sympy, the engines, pandas, matplotlib), and
``import eombench.api`` takes 2.4 to 3.4 s on this 2-core machine where ``import eombench.errors`` takes 0.05 to
0.09 s (measured with ``python -c``, three runs each) — a cost every benchmark cell's process and every verb would
pay before its work if the root imported the API eagerly.  ``tests/test_architecture.py`` checks that each lazy
name resolves, comes from :mod:`eombench.api`, and that importing the package leaves the API unloaded.
"""

import importlib

LAZY = {name: "eombench.api" for name in ("__version__", "robot", "available_methods", "form", "explain", "verify",
                                          "regressor", "load", "report", "Formation", "Explanation", "Verification",
                                          "RegressorModel")}
"""The names this package gives from Python, each from the module that holds it (loaded on first use)."""


def __getattr__(name: str):
    """A name of :data:`LAZY`, from its module, imported now (PEP 562); any other is the usual AttributeError."""
    module = LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'eombench' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value                  # the next look-up does not come here
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *LAZY})


__all__ = sorted(LAZY)
