"""The teaching demonstration as a notebook, ``demo.ipynb``: the same derivation made live through :mod:`eombench.api`.

One cell per method shows its own quantities (``eombench.explain``: its steps in the handout's order, in MathML);
then the form (10.9) every method ends in (``eombench.form``, shown as LaTeX), the symbolic check that the methods'
``a``, ``Γ``, ``Q`` are one, the exact equivalence check and the engines (``eombench.verify``, as tables), the
numbers ``M(q)``, ``h(q, q̇)``, ``g(q)`` at a state, and the mechanism moving under gravity, animated with
matplotlib's ``to_jshtml``.  The notebook is written with its cells' code and no outputs; Jupyter (or
``nbclient``, as the tests do) runs it.  Writing it needs ``nbformat``, the optional extra ``notebook``
(``pip install eombench[notebook]``; ``make setup`` installs it with ``ipykernel`` and ``nbclient``).
"""

from __future__ import annotations

from pathlib import Path

NOTEBOOK = "demo.ipynb"
MOTION_SECONDS = 2.0
MOTION_FRAMES = 40


class NotebookUnavailable(RuntimeError):
    """``nbformat`` is not installed (the ``notebook`` extra): the message says what to install."""


def _markdown(text: str) -> dict:
    return {"cell_type": "markdown", "source": text}


def _code(text: str) -> dict:
    return {"cell_type": "code", "source": text}


def cells(robot_spec: str, robot_name: str, methods: list[str], titles: dict[str, str], constrained: bool) -> list:
    """The notebook's cells (``{"cell_type", "source"}``) for the robot of ``robot_spec`` and ``methods``."""
    form = "(10.40)" if constrained else "(10.9)"
    names = ", ".join(f"`{m}`" for m in methods)
    out = [
        _markdown(f"# {len(methods)} methods, one form {form}: {robot_name}\n\n"
                  "Each classical method of forming the equations of motion derives them its own way, and all of "
                  "them end in one form (10.9),\n\n"
                  "$$\\sum_\\alpha a_{\\alpha\\gamma}\\,\\ddot q^\\alpha + \\sum_\\alpha\\sum_\\beta "
                  "\\Gamma_{\\alpha\\beta,\\gamma}\\,\\dot q^\\alpha\\dot q^\\beta = Q_\\gamma + \\tau_\\gamma,"
                  "\\qquad \\gamma = 1, \\dots, n$$\n\n"
                  + ("with, for a mechanism cut open into a tree, the multipliers' term "
                     "$\\lambda_\\nu\\,\\partial f^\\nu/\\partial q^\\gamma$ on the right (10.40).\n\n"
                     if constrained else "")
                  + f"This notebook derives `{robot_name}` with {names} through `eombench`'s Python API. Indices and "
                  "coordinates count from 1 in every formula, as in the handout; Python's matrices count from 0 "
                  "(`arm.a[0, 1]` is $a_{12}$)."),
        _code("import numpy as np\nimport sympy as sp\nfrom IPython.display import HTML\n\nimport eombench\n\n"
              f"robot = eombench.robot({robot_spec!r})\n"
              f"methods = {methods!r}\n"
              "print(f\"eombench {eombench.__version__}: {robot.name}, {robot.dof} coordinates\")"),
        _markdown("## 1. Each method's own quantities\n\nEvery method declares its steps in the handout's order, with "
                  "the handout's symbols and equation numbers; the robot is made parametric (masses, lengths and "
                  "inertias as symbols, the robot's numbers as their defaults)."),
    ]
    for k, method in enumerate(methods, start=1):
        out += [_markdown(f"### 1.{k} {titles.get(method, method)} (`{method}`)"),
                _code(f"eombench.explain(robot, {method!r})")]
    out += [
        _markdown(f"## 2. The one form {form}\n\nWhat every method ends in, read off its own equations: the metric "
                  "tensor $a_{\\alpha\\gamma}$, the Christoffel symbols $\\Gamma_{\\alpha\\beta,\\gamma}$ and the "
                  "generalized forces $Q_\\gamma$ (the pair $\\alpha \\ne \\beta$ written once, with its factor 2)."),
        _code("forms = {m: eombench.form(robot, method=m) for m in methods}\narm = forms[methods[0]]\narm"),
        _code("def entries(f):\n"
              "    \"\"\"a, Γ and Q of a formation, entry by entry (0-based, as Python is).\"\"\"\n"
              "    return [*f.a, *(e for G in f.Gamma for e in G), *f.Q]\n\n\n"
              "def same(f, g):\n"
              "    return all(sp.simplify(sp.expand_trig(x - y)) == 0 for x, y in zip(entries(f), entries(g)))\n\n\n"
              "{f\"{methods[0]} = {m}\": same(arm, forms[m]) for m in methods[1:]}"),
        _markdown("## 3. The equivalence check\n\n`eombench verify`: every method reduces to form (10.9) (the "
                  "derivative tests of its structure), the identities hold ($a$ symmetric and positive definite, "
                  "$\\Gamma$ the Christoffel symbols of $a$ (8.20), $\\dot M - 2C$ skew-symmetric), and every pair "
                  "of methods agrees exactly, in rational arithmetic at rational points of the unit circle."),
        _code("check = eombench.verify(robot, methods=methods, states=5)\ncheck"),
        _markdown("## 4. Against the engines\n\nEach method's $M$, $h = C\\dot q$, $g$ and $C$ against Pinocchio, "
                  "MuJoCo and PyBullet at seeded states (largest relative difference)."),
        _code("check.engines"),
        _markdown("## 5. The numbers\n\n$M(q)$, $h(q, \\dot q)$ and $g(q)$ of each method at one state, compiled "
                  "once from its own equations."),
        _code("q = 0.1 * np.arange(1, robot.dof + 1)\nqd = -0.2 * np.arange(1, robot.dof + 1)\n"
              "{m: (f.M(q).round(6), f.h(q, qd).round(6), f.g(q).round(6)) for m, f in forms.items()}"),
        _markdown("## 6. The mechanism moving\n\n"
                  + (f"A motion under gravity, no drives, integrated with {form} from the first method's own "
                     "equations (for a mechanism: its multiplier terms and the constraints at acceleration level).")),
        _code(f"animation = arm.animation(seconds={MOTION_SECONDS}, frames={MOTION_FRAMES})\n"
              "HTML(animation.to_jshtml())"),
    ]
    return out


def write_notebook(robot_spec: str, robot_name: str, methods: list[str], titles: dict[str, str], constrained: bool,
                   out: str | Path) -> Path:
    """Write ``out/demo.ipynb`` (nbformat 4, validated, no outputs); :class:`NotebookUnavailable` without nbformat."""
    try:
        import nbformat  # the optional extra `notebook` (0.05 s): only where a notebook is written
    except ImportError:
        raise NotebookUnavailable("demo.ipynb needs nbformat; install the notebook extra "
                                  "(pip install 'eombench[notebook]', which make setup does)") from None
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_markdown_cell(c["source"]) if c["cell_type"] == "markdown"
                      else nbformat.v4.new_code_cell(c["source"])
                      for c in cells(robot_spec, robot_name, methods, titles, constrained)]
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    notebook.metadata["language_info"] = {"name": "python"}
    nbformat.validate(notebook)
    path = Path(out) / NOTEBOOK
    nbformat.write(notebook, path)
    return path


__all__ = ["NOTEBOOK", "NotebookUnavailable", "cells", "write_notebook"]
