"""The teaching demonstration: four methods, one form (10.9) — ``eombench demo [--robot planar_2r]``.

For one small robot (parametric, :mod:`eombench.robots.parametric`) the page
shows

1. each method's own intermediate quantities, side by side (general laws:
   ``T_α(i)``, ``Ω_α(i)``, …; d'Alembert: inertial forces and couples;
   Lagrange: ``T``, ``Π`` and their derivatives; Newton–Euler: the two
   recursions) — :mod:`eombench.reports.explain` derives them;
2. the one form (10.9) they all reduce to, ``a``, ``Γ``, ``Q``, with the check
   that the four canonical forms are *symbolically* identical (their
   differences simplify to zero);
3. the verdict of the equivalence check (``eombench verify``: the reduction to
   (10.9), the identities, and exact agreement of every pair of methods at
   rational states);
4. the agreement with Pinocchio, MuJoCo and PyBullet at a sample state: ``M``,
   ``C q̇`` and ``g`` from (10.9) beside each engine's.

Written as ``demo.html`` (equations in MathML, rendered natively by browsers,
no network), ``demo.md`` (LaTeX between ``$$``) and ``demo.tex`` for lecture
notes; :func:`summary_text` is the short text printed on the terminal.
"""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

from . import explain

HANDOUT_ORDER = ("general_laws", "dalembert", "lagrange", "newton_euler")   # §10.1, §10.2, then the others
SAMPLE_Q = (0.4, -0.9, 0.7)
SAMPLE_QD = (0.8, -0.5, 0.3)


@dataclass
class Demo:
    robot: str
    dof: int
    derivations: dict                  # method -> explain.Derivation
    canonical: explain.Step            # the form (10.9), from the first method
    symbolic_equal: dict               # "a-b" -> bool (differences simplify to 0)
    verify: dict                       # the report of eombench verify
    sample: dict                       # q, qd, ours {M, h, g}, engines {name: {M, h, g, rel}}
    failures: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return (all(self.symbolic_equal.values()) and self.verify.get("ok", False)
                and all(e["ok"] for e in self.sample["engines"].values()))


def _matrices(step: explain.Step) -> dict:
    return {q.label: q.value for q in step.quantities}


def _symbolically_equal(first: explain.Step, other: explain.Step) -> bool:
    x, y = _matrices(first), _matrices(other)
    def zero(d) -> bool:
        d = sp.expand(d)
        return d == 0 or sp.simplify(d) == 0

    return x.keys() == y.keys() and all(all(zero(e) for e in sp.Matrix(x[k]) - sp.Matrix(y[k])) for k in x)


def _sample(robot, canonical_formed, n: int, tol: float) -> dict:
    """``M``, ``C q̇``, ``g`` from (10.9) and from each engine at one sample state."""
    from eombench.benchmarks import reduction
    from eombench.benchmarks.compare import relative_difference
    from eombench.benchmarks.engines import ENGINES, get_engine

    numeric = robot.numeric()
    q = np.array(SAMPLE_Q[:n])
    qd = np.array(SAMPLE_QD[:n])
    values = reduction.float_canonical(canonical_formed, q.reshape(1, n))
    ours = {k: v[0] for k, v in values.engine_terms(qd.reshape(1, n)).items() if k != "C"}
    engines = {}
    for name in ENGINES:
        try:
            with get_engine(name)(numeric) as engine:
                r = engine.evaluate(q, qd)
            rel = {k: relative_difference(ours[k], getattr(r, k)) for k in ("M", "h", "g")}
            engines[name] = {"M": r.M, "h": r.h, "g": r.g, "rel": rel, "ok": max(rel.values()) <= tol}
        except Exception as error:  # noqa: BLE001 - an engine that is missing is shown as such
            engines[name] = {"error": f"{type(error).__name__}: {error}", "rel": {}, "ok": False}
    return {"q": q, "qd": qd, "ours": ours, "engines": engines}


def build(robot, methods: list[str] | None = None, tol: float = 1e-9) -> Demo:
    from eombench.benchmarks.verify import failures, verify
    from eombench.methods.registry import get_method, method_names
    from eombench.robots.parametric import parametric

    methods = methods or sorted(method_names(), key=lambda m: (HANDOUT_ORDER.index(m) if m in HANDOUT_ORDER
                                                               else len(HANDOUT_ORDER), m))
    derivations = {m: explain.derive(robot, m) for m in methods}
    canonical = {m: d.steps[-1] for m, d in derivations.items()}
    first = methods[0]
    equal = {f"{first} = {m}": _symbolically_equal(canonical[first], canonical[m]) for m in methods[1:]}
    report = verify(robot, methods, states=5, exact_states=2, timeout=300)
    formed = get_method("newton_euler").form(parametric(robot).numeric(), "sympy")
    sample = _sample(robot, formed, robot.dof, tol)
    demo = Demo(robot.name, robot.dof, derivations, canonical[first], equal, report, sample)
    demo.failures = failures(report) + [f"the canonical forms of {k} differ symbolically" for k, v in equal.items()
                                        if not v]
    return demo


# ---------------------------------------------------------------------------
# Text summary
# ---------------------------------------------------------------------------


def summary_text(demo: Demo) -> str:
    v = demo.verify
    lines = [f"eombench demo: {demo.robot} ({demo.dof} DoF) — four methods, one form (10.9)", ""]
    for m, d in demo.derivations.items():
        shown = [s.title for s in d.steps[:-1]]
        lines.append(f"  {m:13s} {len(shown)} steps: " + "; ".join(shown))
    lines.append("")
    lines.append("  the form (10.9):  Σ a_αγ q̈^α + ΣΣ Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ")
    a = _matrices(demo.canonical)["a"]
    for i in range(a.rows):
        lines.append(f"    a[{i + 1},:] = " + ", ".join(str(a[i, j]) for j in range(a.cols)))
    lines.append(f"    Q = {list(_matrices(demo.canonical)['Q'])}")
    lines.append("")
    lines.append("  symbolically identical canonical forms: " + ", ".join(
        f"{k} {'yes' if ok else 'NO'}" for k, ok in demo.symbolic_equal.items()))
    methods = {m["name"]: m for m in v["methods"]}
    checks = [c for c in v["identities"] if c["name"] != "formation"]
    lines.append(f"  verify: {len(methods)} methods formed, {sum(c['ok'] for c in checks)}/{len(checks)} structure "
                 f"and identity checks pass, {sum(p['equal'] for p in v['pairs'])}/{len(v['pairs'])} pairs of methods "
                 f"agree exactly (rational arithmetic, {v['exact_states']} states)")
    s = demo.sample
    lines.append(f"  at q = {np.round(s['q'], 3).tolist()}, q̇ = {np.round(s['qd'], 3).tolist()}:")
    for name, e in s["engines"].items():
        if "error" in e:
            lines.append(f"    {name:9s} unavailable: {e['error']}")
        else:
            lines.append(f"    {name:9s} M {e['rel']['M']:.1e}, C q̇ {e['rel']['h']:.1e}, g {e['rel']['g']:.1e} "
                         f"(largest relative difference) {'agree' if e['ok'] else 'DISAGREE'}")
    lines.append("")
    lines.append("  verdict: " + ("the four methods reduce to the same form (10.9), and it agrees with "
                                  "Pinocchio, MuJoCo and PyBullet" if demo.ok else "FAILED: " + "; ".join(demo.failures)))
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# HTML, Markdown, LaTeX
# ---------------------------------------------------------------------------


def _numbers(x) -> str:
    return np.array2string(np.asarray(x), precision=6, suppress_small=True, max_line_width=60)


def to_html(demo: Demo) -> str:
    v = demo.verify
    parts = [f"<h1>Four methods, one form (10.9): {html.escape(demo.robot)} ({demo.dof} DoF)</h1>",
             "<p>Each classical method — the general laws of mechanics, d'Alembert's principle, Lagrange's "
             "equations, Newton–Euler — derives the equations of motion its own way. Below, each column shows a "
             "method's own quantities, in the handout's symbols and equation numbers; all of them end in "
             "Σ a<sub>αγ</sub> q̈<sup>α</sup> + ΣΣ Γ<sub>αβ,γ</sub> q̇<sup>α</sup> q̇<sup>β</sup> = "
             "Q<sub>γ</sub> + τ<sub>γ</sub> (10.9).</p>",
             "<h2>1. Each method's own quantities</h2><div class='columns'>"]
    for m, d in demo.derivations.items():
        body = [f"<div class='method'><h3>{html.escape(d.title)}</h3>"]
        for k, step in enumerate(d.steps[:-1], start=1):
            body.append(f"<h4>{k}. {html.escape(step.title)} <span class='eqno'>{html.escape(step.equations)}</span>"
                        f"</h4><p class='muted'>{html.escape(step.text)}</p>")
            body += [explain.html_quantity(q) for q in step.quantities]
        body.append("</div>")
        parts.append("\n".join(body))
    parts.append("</div>")
    parts.append("<h2>2. The one form (10.9) they all reduce to</h2>")
    parts.append(f"<p>{html.escape(demo.canonical.text)}</p>")
    parts += [explain.html_quantity(q) for q in demo.canonical.quantities]
    parts.append("<p>Symbolically identical (the differences simplify to zero): " + ", ".join(
        f"{html.escape(k)} <span class='{'ok' if ok else 'bad'}'>{'yes' if ok else 'NO'}</span>"
        for k, ok in demo.symbolic_equal.items()) + "</p>")
    parts.append("<h2>3. The equivalence check</h2>")
    parts.append(f"<p>eombench verify: every method's equations, evaluated exactly in rational arithmetic at "
                 f"{v['exact_states']} rational states, have the structure of (10.9); a, Γ, Q read off them satisfy "
                 "the identities; every pair of methods gives the same a, Γ, Q exactly.</p>")
    rows = "".join(f"<tr><td>{html.escape(c['method'])}</td><td>{html.escape(c['name'])}</td>"
                   f"<td class='{'ok' if c['ok'] else 'bad'}'>{'pass' if c['ok'] else 'FAIL'}</td></tr>"
                   for c in v["identities"])
    parts.append(f"<details><summary>{len(v['identities'])} checks</summary><table><tr><th>method</th><th>check</th>"
                 f"<th>result</th></tr>{rows}</table></details>")
    pairs = "".join(f"<tr><td>{html.escape(p['a'])}</td><td>{html.escape(p['b'])}</td>"
                    f"<td class='{'ok' if p['equal'] else 'bad'}'>{'identical' if p['equal'] else 'DIFFER'}</td></tr>"
                    for p in v["pairs"])
    parts.append(f"<table><tr><th>method</th><th>method</th><th>a, Γ, Q (exact)</th></tr>{pairs}</table>")
    s = demo.sample
    parts.append(f"<h2>4. Agreement with the engines at a sample state</h2><p>q = {html.escape(_numbers(s['q']))}, "
                 f"q̇ = {html.escape(_numbers(s['qd']))}; M, C q̇ and g from (10.9) and from each engine, and the "
                 "largest relative difference.</p>")
    head = "<tr><th>source</th><th>M</th><th>C q̇</th><th>g</th><th>largest relative difference</th></tr>"
    body = [f"<tr><td>(10.9)</td><td><pre>{_numbers(s['ours']['M'])}</pre></td><td><pre>{_numbers(s['ours']['h'])}"
            f"</pre></td><td><pre>{_numbers(s['ours']['g'])}</pre></td><td></td></tr>"]
    for name, e in s["engines"].items():
        if "error" in e:
            body.append(f"<tr><td>{name}</td><td colspan='4' class='bad'>{html.escape(e['error'])}</td></tr>")
            continue
        rel = ", ".join(f"{k if k != 'h' else 'C q̇'} {x:.1e}" for k, x in e["rel"].items())
        body.append(f"<tr><td>{name}</td><td><pre>{_numbers(e['M'])}</pre></td><td><pre>{_numbers(e['h'])}</pre></td>"
                    f"<td><pre>{_numbers(e['g'])}</pre></td><td class='{'ok' if e['ok'] else 'bad'}'>{rel}</td></tr>")
    parts.append(f"<table>{head}{''.join(body)}</table>")
    verdict = ("The four methods reduce to the same form (10.9), and it agrees with Pinocchio, MuJoCo and PyBullet."
               if demo.ok else "FAILED: " + "; ".join(demo.failures))
    parts.append(f"<h2>Verdict</h2><p class='{'ok' if demo.ok else 'bad'}'>{html.escape(verdict)}</p>")
    return explain.html_page(f"eombench demo: {demo.robot}", "\n".join(parts))


def to_markdown(demo: Demo) -> str:
    out = [f"# Four methods, one form (10.9): {demo.robot}", ""]
    for d in demo.derivations.values():
        out.append(explain.render_markdown(explain.Derivation(d.robot, d.method, d.title, d.steps[:-1], d.parameters)))
        out.append("")
    out += ["## The form (10.9) they all reduce to", "", demo.canonical.text, ""]
    for q in demo.canonical.quantities:
        out += ["$$", f"{q.latex} = {sp.latex(q.value)}", "$$", ""]
    out += ["```", summary_text(demo), "```"]
    return "\n".join(out)


def to_latex(demo: Demo) -> str:
    out = [f"% eombench demo: {demo.robot} -- four methods, one form (10.9)"]
    for d in demo.derivations.values():
        out.append(rf"\subsection*{{{d.title}}}")
        out.append(explain.render_latex(explain.Derivation(d.robot, d.method, d.title, d.steps[:-1], d.parameters)))
    out.append(r"\subsection*{The form (10.9)}")
    out.append(r"\begin{align*}")
    out += [rf"{q.latex} &= {sp.latex(q.value)} \\" for q in demo.canonical.quantities]
    out.append(r"\end{align*}")
    return "\n".join(out)


def write_demo(demo: Demo, out: str | Path) -> dict[str, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = {"html": out / "demo.html", "md": out / "demo.md", "latex": out / "demo.tex",
               "text": out / "summary.txt"}
    written["html"].write_text(to_html(demo), encoding="utf-8")
    written["md"].write_text(to_markdown(demo), encoding="utf-8")
    written["latex"].write_text(to_latex(demo), encoding="utf-8")
    written["text"].write_text(summary_text(demo) + "\n", encoding="utf-8")
    return written


__all__ = ["Demo", "build", "summary_text", "to_html", "to_latex", "to_markdown", "write_demo"]
