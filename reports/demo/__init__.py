"""The teaching demonstration: the methods side by side, one form (10.9) — ``eombench demo [--robot planar_2r]``.

For one small robot (parametric, :mod:`eombench.robots.parametric`) the page
shows

1. each method's own intermediate quantities, side by side, as the method
   declares its steps (general laws:
   ``T_α(i)``, ``Ω_α(i)``, …; d'Alembert: inertial forces and couples;
   Lagrange: ``T``, ``Π`` and their derivatives; Newton–Euler: the two
   recursions) — :mod:`eombench.reports.explain` derives them;
2. the one form (10.9) they all reduce to, ``a``, ``Γ``, ``Q``, with the check
   that their canonical forms are *symbolically* identical (their
   differences simplify to zero);
3. the verdict of the equivalence check (``eombench verify``: the reduction to
   (10.9), the identities, and exact agreement of every pair of methods at
   rational states);
4. the agreement with Pinocchio, MuJoCo and PyBullet at a sample state: ``M``,
   ``C q̇`` and ``g`` from (10.9) beside each engine's.

For a robot with holonomic constraints (a closed chain cut open into a tree,
e.g. ``eombench demo --robot fourbar``) the form is (10.40): each method's
derivation shows its own multiplier term, the canonical forms include the
constraint Jacobian ``J``, and the page adds

5. the multipliers: what each ``λ_ν`` is (the reaction at the cut, from the
   constraint data) and its value at one consistent state, from each method
   (KKT) beside Pinocchio's and MuJoCo's;
6. the mechanism moving: a motion under gravity (the first method's equations,
   :func:`eombench.benchmarks.harness.constrained.simulate`) drawn as inline SVG, a strip
   of frames and an SMIL animation of the same path (no scripts, no network).

Written as ``demo.html`` (equations in MathML, rendered natively by browsers,
no network), ``demo.md`` (LaTeX between ``$$``) and ``demo.tex`` for lecture
notes (and, for a mechanism, ``mechanism.svg`` and ``mechanism-frames.svg``);
:func:`summary_text` is the short text printed on the terminal.  ``demo.ipynb``
(:mod:`~eombench.reports.demo.notebook`) is the same derivation made live through
:mod:`eombench.api`, to run in Jupyter.

The parts: :mod:`~eombench.reports.demo.model` builds it, :mod:`~eombench.reports.demo.drawing` draws the
mechanism, :mod:`~eombench.reports.demo.pages` writes the pages and the summary.
"""

from eombench.reports.demo.drawing import Drawing
from eombench.reports.demo.model import (
    MOTION_SECONDS,
    STRIP_FRAMES,
    Demo,
    build,
    default_methods,
    own_kkt,
    sample_state,
)
from eombench.reports.demo.notebook import NOTEBOOK, NotebookUnavailable, write_notebook
from eombench.reports.demo.pages import summary_text, to_html, to_latex, to_markdown, write_demo

__all__ = ["MOTION_SECONDS", "NOTEBOOK", "STRIP_FRAMES", "Demo", "Drawing", "NotebookUnavailable", "build",
           "default_methods", "own_kkt", "sample_state", "summary_text", "to_html", "to_latex", "to_markdown",
           "write_demo", "write_notebook"]
