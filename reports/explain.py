"""Step-by-step derivations in the handout's order and symbols: ``eombench explain ROBOT --method M``.

Each method is formed on sympy for a *parametric* robot (``m_1``, ``c_1x``,
``I_1zz``, … instead of numbers; :mod:`eombench.robots.parametric`), and shown
by the steps the method itself declares (:meth:`FormationMethod.steps
<eombench.methods.base.FormationMethod.steps>`: titles, the handout's equation
numbers, the quantities read off its ``Formed``), simplified, whatever the
method's name — the general laws' ``T_α(i)``, ``Ω_α(i)``, … (10.1)–(10.10),
d'Alembert's inertial forces and virtual work (10.11)–(10.26), Lagrange's
energies and their derivatives, Newton–Euler's two recursions, or an installed
plugin's own.  Every derivation then ends in the same form (10.9) the harness
reads off the method's equations (:func:`canonical_steps`); for a robot with
holonomic constraints ``f^ν(q) = 0`` (a closed chain cut open into a tree,
:mod:`eombench.robots.constraints`) in form (10.40): ``a``, ``Γ``, ``Q`` and
``J = ∂f/∂q``, each method's own multiplier term among its steps.  Indices are
1-based, as in the handout.  Renderers: text (sympy's pretty printer), Markdown
(LaTeX between ``$$``), LaTeX, HTML (MathML, which browsers render natively).
"""

from __future__ import annotations

import base64
import functools
import html
import re
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from eombench import notation
from eombench.benchmarks.harness.canonical import canonical_form, friction_entries
from eombench.methods.registry import get_method
from eombench.methods.steps import (
    Quantity,
    Step,
    describe_cuts,
    describe_multipliers,
    display_name,
    for_display,
    link_name,
    rows_text,
)
from eombench.robots.parametric import parametric

FORMATS = ("text", "md", "html", "latex")


@dataclass
class Derivation:
    robot: str
    method: str
    title: str
    steps: list[Step]
    parameters: dict
    formed: object = None       # the method's Formed result (sympy, parametric robot)


def simplified(value):
    """An entry, simplified for reading (small robots only): expanded, angle sums gathered
    (``cos q1 cos q2 − sin q1 sin q2 → cos(q1 + q2)``), common factors pulled out.  (``sp.simplify``
    gives much the same here at three times the cost.)"""
    def one(e):
        e = sp.sympify(e)
        if e.is_Number:
            return sp.nsimplify(e, rational=False)
        return sp.factor_terms(sp.trigsimp(sp.expand(e)))

    value = sp.sympify(value)
    if isinstance(value, sp.MatrixBase):
        return value.applyfunc(one)
    return one(value)


def factored(value):
    """Each entry factored where that makes it shorter (``l_2 λ_1 s − lc_2 λ_1 s → (l_2 − lc_2) λ_1 s``); for
    the small multiplier terms of (10.40)."""
    def one(e):
        if e.is_Number:
            return e
        f = sp.factor_terms(sp.factor(e))
        return f if sp.count_ops(f) < sp.count_ops(e) else e

    if isinstance(value, sp.MatrixBase):
        return value.applyfunc(one)
    return one(sp.sympify(value))



def canonical_steps(formed) -> list[Step]:
    """The form (10.9) every method ends in: ``a``, the symmetrized ``Γ``, ``Q``."""

    form = canonical_form(formed)
    n = formed.robot.dof
    friction = friction_entries(form)
    quantities = ([Quantity("a", "a", sp.Matrix(n, n, lambda al, g: form.a[al][g]))]
                  + [Quantity(f"[Γ_αβ,{g + 1}]", rf"\left[\Gamma_{{\alpha\beta,{g + 1}}}\right]",
                              sp.Matrix(n, n, lambda al, be: form.gamma[al][be][g])) for g in range(n)]
                  + [Quantity("Q", "Q", sp.Matrix(form.Q))]
                  + [Quantity(notation.label("D", (g,)), notation.latex_label("D", (g,)), e) for g, e in friction])
    besides = (" The joints' friction D_γ = f_v q̇^γ + f_c sgn q̇^γ, non-potential (10.10), is the rest of E: "
               "Σ a q̈ + ΣΣ Γ q̇ q̇ + D = Q + τ (the harness checks it is the model's)." if friction else "")
    if form.J is None:
        return [Step("The form (10.9)", "(10.9)",
                     "Σ_α a_αγ q̈^α + Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ, with a = ∂E/∂q̈, Γ (symmetrized) = ½ ∂²E/∂q̇∂q̇ "
                     "and Q = −E at q̇ = q̈ = τ = 0 of the method's equations E." + besides, quantities)]
    J = sp.Matrix(len(form.J), n, lambda nu, g: form.J[nu][g])
    reaction = J.T * sp.Matrix(list(formed.coordinates.lam))
    return [Step("The form (10.40)", "(10.40)",
                 "Σ_α a_αγ q̈^α + Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ + λ_ν ∂f^ν/∂q^γ, with a = ∂E/∂q̈, Γ (symmetrized) "
                 "= ½ ∂²E/∂q̇∂q̇, Q = −E at q̇ = q̈ = τ = λ = 0 and the constraint Jacobian J_νγ = ∂f^ν/∂q^γ = "
                 f"−∂E_γ/∂λ_ν of the method's equations E (rows {rows_text(formed.robot)}; columns γ)." + besides,
                 quantities + [Quantity("J", "J", J),
                               Quantity("λ_ν ∂f^ν/∂q^γ", r"\lambda_\nu \frac{\partial f^\nu}{\partial q^\gamma}",
                                        reaction)])]


def derive(robot, method: str) -> Derivation:
    """The steps of ``method`` on ``robot`` (made parametric), each quantity simplified."""

    model = parametric(robot)
    chosen = get_method(method)
    formed = chosen.form(model, "sympy")
    steps = chosen.steps(formed) + canonical_steps(formed)
    for step in steps:
        multiplier_step = step.equations == "(10.40)" and step is not steps[-1]
        for quantity in step.quantities:
            value = simplified(quantity.value)
            quantity.value = for_display(factored(value) if multiplier_step else value)
    parameters = {display_name(str(k)): v for k, v in model.parameters.items()}
    return Derivation(model.name, method, chosen.title, steps, parameters, formed)


# ---------------------------------------------------------------------------
# Renderers
# ---------------------------------------------------------------------------


def mathml(value) -> str:
    """Presentation MathML of a sympy value, with dots over the rates (``q̇``, ``q̈``) and brackets
    that stretch over a matrix."""
    text = sp.mathml(value, printer="presentation")
    text = text.replace("<mi>qddot</mi>", "<mover><mi>q</mi><mo>&#168;</mo></mover>")
    text = text.replace("<mi>qdot</mi>", "<mover><mi>q</mi><mo>&#729;</mo></mover>")
    for fence in "[]()":
        text = text.replace(f"<mo>{fence}</mo>", f"<mo stretchy='true' fence='true'>{fence}</mo>")
    return text


_LABEL = re.compile(r"^(?P<base>[^_^\s]+)(?:\^(?P<sup>[a-z0-9]+))?(?:_(?P<sub>\S+))?(?P<rest>.*)$")


def html_label(label: str) -> str:
    """``T_1(2)`` → T<sub>1(2)</sub>, ``F^in(1)`` → F<sup>in</sup>(1) (labels of quantities, in HTML)."""
    m = _LABEL.match(label)
    if "λ" in label or label.startswith("∂r_P"):          # the multiplier terms of (10.40): λ_ν ∂f^ν/∂q^γ, …
        out = re.sub(r"_([0-9A-Za-zνγ]+(?:\(\d+′*\))?)", r"<sub>\1</sub>", html.escape(label))
        return re.sub(r"\^([0-9A-Za-zνγ]+)", r"<sup>\1</sup>", out)
    if not m or " " in label or "/" in label:
        return html.escape(label)
    out = f"<i>{html.escape(m['base'])}</i>"
    if m["sup"]:
        out += f"<sup>{html.escape(m['sup'])}</sup>"
    if m["sub"]:
        out += f"<sub>{html.escape(m['sub'])}</sub>"
    return out + html.escape(m["rest"])


def render_text(d: Derivation) -> str:
    lines = [f"{d.title} on {d.robot}", "=" * 72]
    for k, step in enumerate(d.steps, start=1):
        lines += ["", f"{k}. {step.title}  {step.equations}", f"   {step.text}"]
        for q in step.quantities:
            body = sp.pretty(q.value, use_unicode=True, wrap_line=False)
            pad = " " * (len(q.label) + 6)
            first, *rest = body.splitlines() or [""]
            if rest:                               # a multi-line picture: label on the middle line
                block = body.splitlines()
                mid = len(block) // 2
                lines += [("   " + q.label + " = " if j == mid else pad) + row for j, row in enumerate(block)]
            else:
                lines.append(f"   {q.label} = {first}")
    lines += ["", "parameters (defaults): " + ", ".join(f"{k} = {v:g}" for k, v in d.parameters.items())]
    return "\n".join(lines)


def render_latex(d: Derivation) -> str:
    out = [f"% {d.title} on {d.robot} (eombench explain)"]
    for k, step in enumerate(d.steps, start=1):
        out.append(rf"\paragraph{{{k}. {step.title} {step.equations}}} {latex_escape(step.text)}")
        if step.quantities:
            out.append(r"\begin{align*}")
            out += [rf"{q.latex} &= {sp.latex(q.value)} \\" for q in step.quantities]
            out.append(r"\end{align*}")
    return "\n".join(out)


def latex_escape(text: str) -> str:
    return text.replace("_", r"\_").replace("^", r"\^{}").replace("&", r"\&")


def render_markdown(d: Derivation) -> str:
    out = [f"## {d.title} on {d.robot}", ""]
    for k, step in enumerate(d.steps, start=1):
        out += [f"### {k}. {step.title} {step.equations}", "", step.text, ""]
        for q in step.quantities:
            out += ["$$", f"{q.latex} = {sp.latex(q.value)}", "$$", ""]
    out.append("Parameters (defaults): " + ", ".join(f"${sp.latex(sp.Symbol(k))} = {v:g}$"
                                                     for k, v in d.parameters.items()))
    return "\n".join(out)


def html_quantity(q: Quantity) -> str:
    return (f"<div class='eq'><span class='label'>{html_label(q.label)} =</span> "
            f"<math display='block'>{mathml(q.value)}</math></div>")


def render_html_body(d: Derivation) -> str:
    out = [f"<h2>{html.escape(d.title)} on {html.escape(d.robot)}</h2>"]
    for k, step in enumerate(d.steps, start=1):
        out.append(f"<h3>{k}. {html.escape(step.title)} <span class='eqno'>{html.escape(step.equations)}</span></h3>")
        out.append(f"<p>{html.escape(step.text)}</p>")
        out += [html_quantity(q) for q in step.quantities]
    out.append("<p class='muted'>parameters (defaults): " + html.escape(
        ", ".join(f"{k} = {v:g}" for k, v in d.parameters.items())) + "</p>")
    return "\n".join(out)


PAGE_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto; max-width: 70em;
       padding: 0 1em; color: #222; }
h2 { border-bottom: 1px solid #ccc; margin-top: 2em; } .eqno { color: #666; font-weight: normal; }
.eq { display: flex; align-items: center; gap: 0.6em; margin: 0.4em 0; overflow-x: auto; overflow-y: hidden;
      padding: 0.15em 0; }
.eq math { margin: 0; } .label { white-space: nowrap; }
.muted { color: #666; font-size: 0.9em; } math { font-size: 1.05em; }
table { border-collapse: collapse; } th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; vertical-align: top; }
.ok { color: #1b7f3b; font-weight: 600; } .bad { color: #b00020; font-weight: 600; }
.columns { display: grid; grid-template-columns: repeat(auto-fit, minmax(30em, 1fr)); gap: 1em; }
.method { border: 1px solid #ddd; border-radius: 6px; padding: 0 1em 1em; overflow-x: auto; }
"""


# Latin Modern Math cut down to the pages' glyphs (reports/fonts/subset.py, GUST Font License): its MATH table
# holds the taller variants and the pieces from which Chromium builds a bracket as tall as a matrix.
MATH_FONT = Path(__file__).parent / "fonts" / "eombench-lm-math.woff2"
MATH_FONT_FAMILY = "eombench LM Math"


@functools.cache
def math_font_style() -> str:
    """The math font as a ``data:`` @font-face (the page stays one offline file), and MathML set in it."""
    data = base64.b64encode(MATH_FONT.read_bytes()).decode("ascii")
    return (f"@font-face {{ font-family: '{MATH_FONT_FAMILY}'; src: url(data:font/woff2;base64,{data}) "
            f"format('woff2'); }}\nmath {{ font-family: '{MATH_FONT_FAMILY}', math; }}\n")


def html_page(title: str, body: str) -> str:
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{math_font_style()}{PAGE_STYLE}</style></head><body>{body}</body></html>")


def render(d: Derivation, fmt: str) -> str:
    if fmt == "text":
        return render_text(d)
    if fmt == "md":
        return render_markdown(d)
    if fmt == "latex":
        return render_latex(d)
    return html_page(f"{d.title} on {d.robot}", render_html_body(d))


__all__ = ["FORMATS", "Derivation", "Quantity", "Step", "derive", "describe_cuts", "describe_multipliers",
           "display_name", "for_display", "latex_escape", "link_name", "mathml", "render"]
