"""Step-by-step derivations in the handout's order and symbols: ``eombench explain ROBOT --method M``.

Each method is formed on sympy for a *parametric* robot (``m_1``, ``c_1x``,
``I_1zz``, … instead of numbers; :mod:`eombench.robots.parametric`), and its
own intermediate quantities (``Formed.intermediates``) are shown in the order
of the handout, with its equation numbers, simplified:

* general laws (10.1)–(10.10): per body the vectors ``T_α(i)``, ``Ω_α(i)``,
  ``Γ_αβ(i)``, ``b_α(i)``, ``d_αβ(i)``; the projections (10.3); then ``a``
  (10.8), ``Γ`` (10.6) and ``Q`` (10.10);
* d'Alembert (10.11)–(10.26): the inertial forces and couples, the active
  forces, the virtual displacements and the virtual-work projection;
* Lagrange: ``T``, ``Π`` and the derivatives of Lagrange's equations;
* Newton–Euler: the outward and the inward recursions;

and every derivation ends in the same form (10.9).  Indices are 1-based, as in
the handout.  Renderers: text (sympy's pretty printer), Markdown (LaTeX
between ``$$``), LaTeX, HTML (MathML, which browsers render natively).
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field

import sympy as sp

from eombench.methods.registry import get_method

FORMATS = ("text", "md", "html", "latex")


@dataclass
class Quantity:
    """One named quantity: ``label`` for text, ``latex`` for formulas, ``value`` a sympy expression or Matrix."""

    label: str
    latex: str
    value: object


@dataclass
class Step:
    title: str
    equations: str            # the handout's equation numbers, e.g. "(10.8)"
    text: str
    quantities: list[Quantity] = field(default_factory=list)


@dataclass
class Derivation:
    robot: str
    method: str
    title: str
    steps: list[Step]
    parameters: dict


# ---------------------------------------------------------------------------
# Display symbols: q_1, q̇_1, q̈_1, τ_1, m_1 …
# ---------------------------------------------------------------------------

_COORDINATE = re.compile(r"^(ddq|dq|q|tau)(\d+)$")
_INDEXED = re.compile(r"^([A-Za-z]+)(\d+)$")
_DISPLAY_PREFIX = {"q": "q", "dq": "qdot", "ddq": "qddot", "tau": "tau"}


def display_name(name: str) -> str:
    m = _COORDINATE.match(name)
    if m:
        return f"{_DISPLAY_PREFIX[m.group(1)]}_{m.group(2)}"
    m = _INDEXED.match(name)
    return f"{m.group(1)}_{m.group(2)}" if m else name


def for_display(value):
    """``value`` with the coordinate and parameter symbols renamed for printing (``dq1`` → ``qdot_1``)."""
    value = sp.sympify(value)
    mapping = {s: sp.Symbol(display_name(s.name), real=True) for s in value.free_symbols}
    return value.xreplace(mapping)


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


def _vector(v) -> sp.Matrix:
    return sp.Matrix([sp.sympify(c) for c in v])


def _nonzero(v) -> bool:
    return any(sp.sympify(c) != 0 for c in v)


# ---------------------------------------------------------------------------
# The steps of each method, from its intermediates
# ---------------------------------------------------------------------------


def _general_laws(formed) -> list[Step]:
    it, n = formed.intermediates, formed.robot.dof
    T, Omega, Gamma, b, d, F = (it[k] for k in ("T_alpha(i)", "Omega_alpha(i)", "Gamma_alphabeta(i)", "b_alpha(i)",
                                                "d_alphabeta(i)", "F_R(i)"))
    steps = [
        Step("Base vectors of the centres of mass", "(10.1)",
             "T_α(i) = ∂r_i/∂q^α for every coordinate α that moves body i (zero otherwise).",
             [Quantity(f"T_{a + 1}({i + 1})", rf"\vec T_{{{a + 1}({i + 1})}}", _vector(T[i][a]))
              for i in range(n) for a in range(n) if _nonzero(T[i][a])]),
        Step("Angular-velocity coefficients", "(10.2)",
             "Ω_α(i): the unit axis e_α of each revolute joint α that moves body i, so ω_i = Σ_α Ω_α(i) q̇^α.",
             [Quantity(f"Ω_{a + 1}({i + 1})", rf"\vec\Omega_{{{a + 1}({i + 1})}}", _vector(Omega[i][a]))
              for i in range(n) for a in range(n) if _nonzero(Omega[i][a])]),
        Step("Second derivatives of the centres of mass", "(10.1)",
             "Γ_αβ(i) = ∂T_α(i)/∂q^β, so that r̈_i = Σ T_α(i) q̈^α + ΣΣ Γ_αβ(i) q̇^α q̇^β.",
             [Quantity(f"Γ_{a + 1}{c + 1}({i + 1})", rf"\vec\Gamma_{{{a + 1}{c + 1}({i + 1})}}", _vector(Gamma[i][a][c]))
              for i in range(n) for a in range(n) for c in range(a, n) if _nonzero(Gamma[i][a][c])]),
        Step("Angular-momentum coefficients", "(10.2), (10.7)",
             "b_α(i) = J_Ci Ω_α(i), so that L_Ci = Σ b_α(i) q̇^α; "
             "d_αβ(i) = J_Ci ∂Ω_α(i)/∂q^β + Ω_α(i) × J_Ci Ω_β(i), so that dL_Ci/dt = Σ b_α(i) q̈^α + ΣΣ d_αβ(i) q̇^α q̇^β.",
             [Quantity(f"b_{a + 1}({i + 1})", rf"\vec b_{{{a + 1}({i + 1})}}", _vector(b[i][a]))
              for i in range(n) for a in range(n) if _nonzero(b[i][a])]
             + [Quantity(f"d_{a + 1}{c + 1}({i + 1})", rf"\vec d_{{{a + 1}{c + 1}({i + 1})}}", _vector(d[i][a][c]))
                for i in range(n) for a in range(n) for c in range(n) if _nonzero(d[i][a][c])]),
        Step("Active forces", "(10.10)", "Gravity: F_R(i) = m_i g, and no active moment about C_i.",
             [Quantity(f"F_R({i + 1})", rf"\vec F_{{R({i + 1})}}", _vector(F[i])) for i in range(n)]),
        Step("Projections", "(10.3)",
             "Dot the momentum theorem (10.1) of body i with T_γ(i), the angular-momentum theorem (10.2) with Ω_γ(i), "
             "and sum over the bodies: the reactions drop out (ideal constraints), and the coefficients of q̈^α, "
             "q̇^α q̇^β and the free term are the sums below.", []),
        Step("Metric tensor", "(10.8)", "a_αγ = Σ_i ( m_i T_α(i)·T_γ(i) + b_α(i)·Ω_γ(i) ).",
             [Quantity("a", "a", sp.Matrix(formed.metric_tensor).T)]),
        Step("Christoffel symbols of the first kind", "(10.6)",
             "Γ_αβ,γ = Σ_i ( m_i Γ_αβ(i)·T_γ(i) + d_αβ(i)·Ω_γ(i) ), one matrix [Γ_αβ,γ]_αβ per γ.",
             [Quantity(f"[Γ_αβ,{g + 1}]", rf"\left[\Gamma_{{\alpha\beta,{g + 1}}}\right]",
                       sp.Matrix(n, n, lambda a, c: formed.christoffel[a][c][g])) for g in range(n)]),
        Step("Generalized forces", "(10.10)", "Q_γ = Σ_i ( F_R(i)·T_γ(i) + M^a_Ci·Ω_γ(i) ).",
             [Quantity("Q", "Q", sp.Matrix(formed.generalized_forces))]),
    ]
    return steps


def _dalembert(formed) -> list[Step]:
    it, n = formed.intermediates, formed.robot.dof
    return [
        Step("Accelerations of the centres of mass", "", "r̈_i, the second time derivative of r_i(q).",
             [Quantity(f"r̈_{i + 1}", rf"\ddot{{\vec r}}_{{{i + 1}}}", _vector(v)) for i, v in enumerate(it["r_ddot(i)"])]),
        Step("Angular velocities and accelerations", "", "ω_i = Σ_α Ω_α(i) q̇^α and ω̇_i.",
             [Quantity(f"ω_{i + 1}", rf"\vec\omega_{{{i + 1}}}", _vector(v)) for i, v in enumerate(it["omega(i)"])]
             + [Quantity(f"ω̇_{i + 1}", rf"\dot{{\vec\omega}}_{{{i + 1}}}", _vector(v))
                for i, v in enumerate(it["omega_dot(i)"])]),
        Step("Inertial forces", "(10.20), (10.24)", "F^in(i) = −dK_i/dt = −m_i r̈_i.",
             [Quantity(f"F^in({i + 1})", rf"\vec F^{{in}}_{{({i + 1})}}", _vector(v)) for i, v in enumerate(it["F_in(i)"])]),
        Step("Inertial couples", "(10.21), (10.26)", "M^in(i) = −dL_Ci/dt = −( J_Ci ω̇_i + ω_i × J_Ci ω_i ).",
             [Quantity(f"M^in({i + 1})", rf"\vec M^{{in}}_{{C_{i + 1}}}", _vector(v)) for i, v in enumerate(it["M_in(i)"])]),
        Step("Active forces", "(10.16), (10.17)", "F_R(i) = m_i g; no active moment about C_i.",
             [Quantity(f"F_R({i + 1})", rf"\vec F_{{R({i + 1})}}", _vector(v)) for i, v in enumerate(it["F_R(i)"])]),
        Step("Virtual displacements", "(10.3)",
             "δr_i = Σ_γ T_γ(i) δq^γ and δθ_i = Σ_γ Ω_γ(i) δq^γ; the reactions do no virtual work.",
             [Quantity(f"T_{g + 1}({i + 1})", rf"\vec T_{{{g + 1}({i + 1})}}", _vector(it["delta_r(i)"][i][g]))
              for i in range(n) for g in range(n) if _nonzero(it["delta_r(i)"][i][g])]
             + [Quantity(f"Ω_{g + 1}({i + 1})", rf"\vec\Omega_{{{g + 1}({i + 1})}}", _vector(it["delta_theta(i)"][i][g]))
                for i in range(n) for g in range(n) if _nonzero(it["delta_theta(i)"][i][g])]),
        Step("Virtual work per δq^γ", "(10.13), (10.25), (10.26), (10.10)",
             "Active, reaction and inertial forces are in equilibrium (10.13); their virtual work on δr_i, δθ_i is "
             "δA_γ = Σ_i ( (F_R(i) + F^in(i))·T_γ(i) + M^in(i)·Ω_γ(i) ) per δq^γ (the reactions do none, (10.10)), "
             "so δA_γ + τ_γ = 0 for every γ.",
             [Quantity(f"δA_{g + 1}", rf"\delta A_{{{g + 1}}}", v) for g, v in enumerate(it["virtual_work"])]),
    ]


def _lagrange(formed) -> list[Step]:
    it, n = formed.intermediates, formed.robot.dof
    return [
        Step("Velocities", "", "ṙ_i of the centres of mass and ω_i of the bodies.",
             [Quantity(f"ṙ_{i + 1}", rf"\dot{{\vec r}}_{{{i + 1}}}", _vector(v)) for i, v in enumerate(it["r_dot(i)"])]
             + [Quantity(f"ω_{i + 1}", rf"\vec\omega_{{{i + 1}}}", _vector(v)) for i, v in enumerate(it["omega(i)"])]),
        Step("Kinetic and potential energy", "",
             "T = ½ Σ_i ( m_i ṙ_i·ṙ_i + ω_i·J_Ci ω_i ) = ½ a_αβ q̇^α q̇^β and Π = −Σ_i m_i g·r_i.",
             [Quantity("T", "T", it["T"]), Quantity("Π", r"\Pi", it["Pi"])]),
        Step("Derivatives of T", "", "∂T/∂q̇^γ, its time derivative d/dt ∂T/∂q̇^γ, and ∂T/∂q^γ.",
             [Quantity(f"∂T/∂q̇_{g + 1}", rf"\frac{{\partial T}}{{\partial \dot q_{{{g + 1}}}}}", v)
              for g, v in enumerate(it["dT_dqd"])]
             + [Quantity(f"d/dt ∂T/∂q̇_{g + 1}", rf"\frac{{d}}{{dt}}\frac{{\partial T}}{{\partial \dot q_{{{g + 1}}}}}", v)
                for g, v in enumerate(it["d/dt dT_dqd"])]
             + [Quantity(f"∂T/∂q_{g + 1}", rf"\frac{{\partial T}}{{\partial q_{{{g + 1}}}}}", v)
                for g, v in enumerate(it["dT_dq"])]),
        Step("Generalized forces of gravity", "(8.38)", "Q_γ = −∂Π/∂q^γ.",
             [Quantity(f"∂Π/∂q_{g + 1}", rf"\frac{{\partial \Pi}}{{\partial q_{{{g + 1}}}}}", v)
              for g, v in enumerate(it["dPi_dq"])]),
        Step("Lagrange's equations of the second kind", "→ (8.7)",
             "d/dt ∂T/∂q̇^γ − ∂T/∂q^γ + ∂Π/∂q^γ = τ_γ, which is the form (8.7) = (10.9).", []),
    ]


def _newton_euler(formed) -> list[Step]:
    it, n = formed.intermediates, formed.robot.dof
    body = lambda key, fmt, tex: [Quantity(fmt.format(i + 1), tex.format(i + 1), _vector(v))  # noqa: E731
                                  for i, v in enumerate(it[key])]
    return [
        Step("Outward recursion: angular velocities and accelerations", "(10.2)",
             "ω_i = Rᵀ ω_p + z q̇^i, ω̇_i = Rᵀ ω̇_p + (Rᵀ ω_p) × z q̇^i + z q̈^i, in the axes of body i.",
             body("omega(i)", "ω_{}", r"\vec\omega_{{{}}}") + body("omega_dot(i)", "ω̇_{}", r"\dot{{\vec\omega}}_{{{}}}")),
        Step("Outward recursion: linear accelerations", "(10.1)",
             "v̇_i = Rᵀ( v̇_p + ω̇_p × p_i + ω_p × (ω_p × p_i) ), with gravity as the base acceleration v̇_0 = −g.",
             body("v_dot(i)", "v̇_{}", r"\dot{{\vec v}}_{{{}}}")),
        Step("Forces and moments on the bodies", "(10.1), (10.2)",
             "F_i = m_i v̇_Ci and N_i = J_Ci ω̇_i + ω_i × J_Ci ω_i.",
             body("F(i)", "F_{}", r"\vec F_{{{}}}") + body("N(i)", "N_{}", r"\vec N_{{{}}}")),
        Step("Inward recursion: joint forces and moments", "(10.1), (10.2)",
             "f_i = F_i + Σ_k R_k f_k and n_i = N_i + c_i × F_i + Σ_k ( R_k n_k + p_k × R_k f_k ).",
             body("f(i)", "f_{}", r"\vec f_{{{}}}") + body("n(i)", "n_{}", r"\vec n_{{{}}}")),
        Step("Joint drives", "(10.9)", "τ_γ = z·n_γ (revolute) or z·f_γ (prismatic): the inverse dynamics.",
             [Quantity(f"τ_{g + 1}", rf"\tau_{{{g + 1}}}", v) for g, v in enumerate(it["tau"])]),
    ]


STEPS = {"general_laws": _general_laws, "dalembert": _dalembert, "lagrange": _lagrange,
         "newton_euler": _newton_euler}


def canonical_steps(formed) -> list[Step]:
    """The form (10.9) every method ends in: ``a``, the symmetrized ``Γ``, ``Q``."""
    from eombench.benchmarks.canonical import canonical_form

    form = canonical_form(formed)
    n = formed.robot.dof
    return [Step("The form (10.9)", "(10.9)",
                 "Σ_α a_αγ q̈^α + Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ, with a = ∂E/∂q̈, Γ (symmetrized) = ½ ∂²E/∂q̇∂q̇ and "
                 "Q = −E at q̇ = q̈ = τ = 0 of the method's equations E.",
                 [Quantity("a", "a", sp.Matrix(n, n, lambda al, g: form.a[al][g]))]
                 + [Quantity(f"[Γ_αβ,{g + 1}]", rf"\left[\Gamma_{{\alpha\beta,{g + 1}}}\right]",
                             sp.Matrix(n, n, lambda al, be: form.gamma[al][be][g])) for g in range(n)]
                 + [Quantity("Q", "Q", sp.Matrix(form.Q))])]


def derive(robot, method: str) -> Derivation:
    """The steps of ``method`` on ``robot`` (made parametric), each quantity simplified."""
    from eombench.robots.parametric import parametric

    model = parametric(robot)
    chosen = get_method(method)
    formed = chosen.form(model, "sympy")
    builder = STEPS.get(method)
    steps = builder(formed) if builder else []
    steps = steps + canonical_steps(formed)
    for step in steps:
        for quantity in step.quantities:
            quantity.value = for_display(simplified(quantity.value))
    parameters = {display_name(str(k)): v for k, v in model.parameters.items()}
    return Derivation(model.name, method, chosen.title, steps, parameters)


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


_LABEL = re.compile(r"^(?P<base>[^_^\s]+)(?:\^(?P<sup>[a-z]+))?(?:_(?P<sub>\S+))?(?P<rest>.*)$")


def html_label(label: str) -> str:
    """``T_1(2)`` → T<sub>1(2)</sub>, ``F^in(1)`` → F<sup>in</sup>(1) (labels of quantities, in HTML)."""
    m = _LABEL.match(label)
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
        out.append(rf"\paragraph{{{k}. {step.title} {step.equations}}} {_latex_escape(step.text)}")
        if step.quantities:
            out.append(r"\begin{align*}")
            out += [rf"{q.latex} &= {sp.latex(q.value)} \\" for q in step.quantities]
            out.append(r"\end{align*}")
    return "\n".join(out)


def _latex_escape(text: str) -> str:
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


def html_page(title: str, body: str) -> str:
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{PAGE_STYLE}</style></head><body>{body}</body></html>")


def render(d: Derivation, fmt: str) -> str:
    if fmt == "text":
        return render_text(d)
    if fmt == "md":
        return render_markdown(d)
    if fmt == "latex":
        return render_latex(d)
    return html_page(f"{d.title} on {d.robot}", render_html_body(d))


__all__ = ["Derivation", "FORMATS", "Quantity", "Step", "derive", "display_name", "for_display", "mathml", "render"]
