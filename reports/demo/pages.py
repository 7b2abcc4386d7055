"""The teaching demonstration written out: the terminal summary, the page (HTML with MathML and inline SVG),
Markdown and LaTeX, for a tree (10.9) and for a mechanism (10.40)."""

from __future__ import annotations

import html
import re
from pathlib import Path

import numpy as np
import sympy as sp

from eombench.notation import label
from eombench.reports import explain
from eombench.reports.demo.model import Demo, matrices

NUMBERS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")


def count(demo: Demo) -> str:
    """The number of methods shown, in words ("four")."""
    n = len(demo.derivations)
    return NUMBERS[n] if n < len(NUMBERS) else str(n)

# ---------------------------------------------------------------------------
# Text summary
# ---------------------------------------------------------------------------


def _entry_lines(form: dict, rows: list[str] | None = None) -> list[str]:
    """``a``, ``Q`` (and ``J`` of (10.40), each row with its label) entry by entry in the handout's notation, from 1:
    one line per row ``a_11 = …, a_12 = …``."""
    a, Q = form["a"], form["Q"]
    lines = ["    " + ",  ".join(f"{label('a', (i, j))} = {a[i, j]}" for j in range(a.cols)) for i in range(a.rows)]
    lines.append("    " + ",  ".join(f"{label('Q', (g,))} = {Q[g]}" for g in range(len(Q))))
    if rows is not None:
        J = form["J"]
        lines += ["    " + ",  ".join(f"{label('J', (nu, g))} = {J[nu, g]}" for g in range(J.cols)) + f"   ({name})"
                  for nu, name in enumerate(rows)]
    return lines


def _open_summary_text(demo: Demo) -> str:
    v = demo.verify
    lines = [f"eombench demo: {demo.robot} ({demo.dof} DoF) — {count(demo)} methods, one form (10.9)", ""]
    for m, d in demo.derivations.items():
        shown = [s.title for s in d.steps[:-1]]
        lines.append(f"  {m:13s} {len(shown)} steps: " + "; ".join(shown))
    lines.append("")
    lines.append("  the form (10.9):  Σ a_αγ q̈^α + ΣΣ Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ")
    lines += _entry_lines(matrices(demo.canonical))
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
    lines += _engine_lines(s)
    lines.append("")
    lines.append("  verdict: " + (f"the {count(demo)} methods reduce to the same form (10.9), and it agrees with "
                                  "Pinocchio, MuJoCo and PyBullet"
                                  if demo.ok else "FAILED: " + "; ".join(demo.failures)))
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# HTML, Markdown, LaTeX
# ---------------------------------------------------------------------------


def _numbers(x) -> str:
    return np.array2string(np.asarray(x), precision=6, suppress_small=True, max_line_width=60)


def _open_to_html(demo: Demo) -> str:
    v = demo.verify
    parts = [f"<h1>{count(demo).capitalize()} methods, one form (10.9): {html.escape(demo.robot)} "
             f"({demo.dof} DoF)</h1>",
             "<p>Each classical method — the general laws of mechanics, d'Alembert's principle, Lagrange's "
             "equations, Newton–Euler — derives the equations of motion its own way. Below, each column shows a "
             "method's own quantities, in the handout's symbols and equation numbers; all of them end in "
             "Σ a<sub>αγ</sub> q̈<sup>α</sup> + ΣΣ Γ<sub>αβ,γ</sub> q̇<sup>α</sup> q̇<sup>β</sup> = "
             "Q<sub>γ</sub> + τ<sub>γ</sub> (10.9).</p>",
             "<h2>1. Each method's own quantities</h2><div class='columns'>"]
    parts += _columns_html(demo)
    parts += _form_html(demo, "")
    parts.append("<h2>3. The equivalence check</h2>")
    parts.append(f"<p>eombench verify: every method's equations, evaluated exactly in rational arithmetic at "
                 f"{v['exact_states']} rational states, have the structure of (10.9); a, Γ, Q read off them satisfy "
                 "the identities; every pair of methods gives the same a, Γ, Q exactly.</p>")
    parts += _checks_html(v)
    s = demo.sample
    parts.append(f"<h2>4. Agreement with the engines at a sample state</h2><p>q = {html.escape(_numbers(s['q']))}, "
                 f"q̇ = {html.escape(_numbers(s['qd']))}; M, C q̇ and g from (10.9) and from each engine, and the "
                 "largest relative difference.</p>")
    parts.append(_engine_table(s, "(10.9)"))
    verdict = (f"The {count(demo)} methods reduce to the same form (10.9), and it agrees with Pinocchio, MuJoCo "
               "and PyBullet."
               if demo.ok else "FAILED: " + "; ".join(demo.failures))
    parts.append(f"<h2>Verdict</h2><p class='{'ok' if demo.ok else 'bad'}'>{html.escape(verdict)}</p>")
    return explain.html_page(f"eombench demo: {demo.robot}", "\n".join(parts))


def _form_html(demo: Demo, what: str) -> list[str]:
    """Section 2: the one form the methods reduce to, and whether their forms are symbolically identical."""
    return ([f"<h2>2. The one form {demo.form} they all reduce to</h2>", f"<p>{html.escape(demo.canonical.text)}</p>"]
            + [explain.html_quantity(q) for q in demo.canonical.quantities]
            + ["<p>Symbolically identical" + what + " (the differences simplify to zero): " + ", ".join(
                f"{html.escape(k)} <span class='{'ok' if ok else 'bad'}'>{'yes' if ok else 'NO'}</span>"
                for k, ok in demo.symbolic_equal.items()) + "</p>"])


def _engine_lines(s: dict) -> list[str]:
    """Each engine's largest relative differences of ``M``, ``C q̇``, ``g`` at the sample state, one line each."""
    lines = []
    for name, e in s["engines"].items():
        if "error" in e:
            lines.append(f"    {name:9s} unavailable: {e['error']}")
        else:
            lines.append(f"    {name:9s} M {e['rel']['M']:.1e}, C q̇ {e['rel']['h']:.1e}, g {e['rel']['g']:.1e} "
                         f"(largest relative difference) {'agree' if e['ok'] else 'DISAGREE'}")
    return lines


def _engine_table(s: dict, form: str) -> str:
    """``M``, ``C q̇``, ``g`` of the formed equations (labelled ``form``) and of each engine at the sample state."""
    head = "<tr><th>source</th><th>M</th><th>C q̇</th><th>g</th><th>largest relative difference</th></tr>"
    body = [f"<tr><td>{form}</td><td><pre>{_numbers(s['ours']['M'])}</pre></td><td><pre>{_numbers(s['ours']['h'])}"
            f"</pre></td><td><pre>{_numbers(s['ours']['g'])}</pre></td><td></td></tr>"]
    for name, e in s["engines"].items():
        if "error" in e:
            body.append(f"<tr><td>{name}</td><td colspan='4' class='bad'>{html.escape(e['error'])}</td></tr>")
            continue
        rel = ", ".join(f"{k if k != 'h' else 'C q̇'} {x:.1e}" for k, x in e["rel"].items())
        body.append(f"<tr><td>{name}</td><td><pre>{_numbers(e['M'])}</pre></td><td><pre>{_numbers(e['h'])}</pre></td>"
                    f"<td><pre>{_numbers(e['g'])}</pre></td><td class='{'ok' if e['ok'] else 'bad'}'>{rel}</td></tr>")
    return f"<table>{head}{''.join(body)}</table>"


def _markdown_derivations(demo: Demo) -> list[str]:
    """Each method's steps (without its last, the form), then the one form they reduce to."""
    out = []
    for d in demo.derivations.values():
        out.append(explain.render_markdown(explain.Derivation(d.robot, d.method, d.title, d.steps[:-1], d.parameters)))
        out.append("")
    out += [f"## The form {demo.form} they all reduce to", "", demo.canonical.text, ""]
    for q in demo.canonical.quantities:
        out += ["$$", f"{q.latex} = {sp.latex(q.value)}", "$$", ""]
    return out


def _open_to_markdown(demo: Demo) -> str:
    out = [f"# {count(demo).capitalize()} methods, one form (10.9): {demo.robot}", ""]
    out += _markdown_derivations(demo)
    out += ["```", summary_text(demo), "```"]
    return "\n".join(out)


def _open_to_latex(demo: Demo) -> str:
    out = [f"% eombench demo: {demo.robot} -- {count(demo)} methods, one form (10.9)"] + _latex_derivations(demo)
    return "\n".join(out)


def _latex_derivations(demo: Demo) -> list[str]:
    """Each method's steps (without its last, the form), then the one form they reduce to."""
    out = []
    for d in demo.derivations.values():
        out.append(rf"\subsection*{{{d.title}}}")
        out.append(explain.render_latex(explain.Derivation(d.robot, d.method, d.title, d.steps[:-1], d.parameters)))
    out.append(rf"\subsection*{{The form {demo.form}}}")
    out.append(r"\begin{align*}")
    out += [rf"{q.latex} &= {sp.latex(q.value)} \\" for q in demo.canonical.quantities]
    out.append(r"\end{align*}")
    return out


def write_demo(demo: Demo, out: str | Path) -> dict[str, Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = {"html": out / "demo.html", "md": out / "demo.md", "latex": out / "demo.tex",
               "text": out / "summary.txt"}
    written["html"].write_text(to_html(demo), encoding="utf-8")
    written["md"].write_text(to_markdown(demo), encoding="utf-8")
    written["latex"].write_text(to_latex(demo), encoding="utf-8")
    written["text"].write_text(summary_text(demo) + "\n", encoding="utf-8")
    if demo.motion is not None:
        written["animation"] = out / "mechanism.svg"
        written["frames"] = out / "mechanism-frames.svg"
        written["animation"].write_text(demo.motion["animation_svg"] + "\n", encoding="utf-8")
        written["frames"].write_text(demo.motion["strip_svg"] + "\n", encoding="utf-8")
    return written


def summary_text(demo: Demo) -> str:
    """The short text printed on the terminal."""
    return _constrained_summary_text(demo) if demo.constrained else _open_summary_text(demo)


def to_html(demo: Demo) -> str:
    """The page: one offline file (MathML, an embedded math font, inline SVG)."""
    return _constrained_to_html(demo) if demo.constrained else _open_to_html(demo)


def to_markdown(demo: Demo) -> str:
    return _constrained_to_markdown(demo) if demo.constrained else _open_to_markdown(demo)


def to_latex(demo: Demo) -> str:
    return _constrained_to_latex(demo) if demo.constrained else _open_to_latex(demo)


# ---------------------------------------------------------------------------
# Constrained robots: the renderers of form (10.40)
# ---------------------------------------------------------------------------

FORM_1040 = "Σ a_αγ q̈^α + ΣΣ Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ + λ_ν ∂f^ν/∂q^γ"
FORM_1040_HTML = ("Σ a<sub>αγ</sub> q̈<sup>α</sup> + ΣΣ Γ<sub>αβ,γ</sub> q̇<sup>α</sup> q̇<sup>β</sup> = "
                  "Q<sub>γ</sub> + τ<sub>γ</sub> + λ<sub>ν</sub> ∂f<sup>ν</sup>/∂q<sup>γ</sup>")


def _value(x: float) -> str:
    return f"{x:.10g}"


def _headline(demo: Demo) -> str:
    m = len(demo.multipliers["rows"])
    return (f"{demo.robot} ({demo.dof} coordinates, {m} multiplier{'s' if m != 1 else ''}, "
            f"mobility {demo.dof - m})")


def _verdict(demo: Demo) -> str:
    if not demo.ok:
        return "FAILED: " + "; ".join(demo.failures)
    return (f"the {count(demo)} methods reduce to the same form (10.40) — "
            "a, Γ, Q and the constraint Jacobian J — and it agrees "
            "with Pinocchio, MuJoCo and PyBullet (M, C q̇, g) and with Pinocchio's and MuJoCo's constrained dynamics "
            "(q̈, λ)")


def _verify_counts(v: dict) -> str:
    methods = {m["name"]: m for m in v["methods"]}
    checks = [c for c in v["identities"] if c["name"] != "formation"]
    return (f"{len(methods)} methods formed, {sum(c['ok'] for c in checks)}/{len(checks)} structure, identity and "
            f"multiplier checks pass, {sum(p['equal'] for p in v['pairs'])}/{len(v['pairs'])} pairs of methods agree "
            f"exactly (rational arithmetic, {v['exact_states']} states)")


def _verified_motion(motion: dict) -> str:
    """The verify report's simulated motion and its drifts, in one phrase."""
    return (f"motion under gravity, {motion['seconds']:g} s ({motion['method']}): energy drift "
            f"{motion['energy_drift']:.1e} (bound {motion['energy_bound']:g}), constraint drift "
            f"{motion['constraint_drift']:.1e} (bound {motion['drift_bound']:g})")


def _constrained_verify_lines(v: dict) -> list[str]:
    """The constrained section of the verify report as lines: methods' KKT q̈, λ, engines, the motion."""
    c = v.get("constrained") or {}
    lines = [f"(10.40) at {c.get('states', 0)} consistent states, KKT of each method's own equations "
             f"(rows {', '.join(c.get('rows', []))}, mobility {c.get('mobility', '?')}):"]
    for r in c.get("methods", []):
        lines.append(f"  {r['method']:13s} vs {r['against']:13s} q̈ {r['qdd']:.1e}, λ {r['lam']:.1e} (tol {r['tol']:g}) "
                     f"{'agree' if r['ok'] else 'DISAGREE'}")
    for e in c.get("engines", []):
        if e["status"] != "ok":
            lines.append(f"  {e['engine']:13s} {e['status']}: {e.get('detail', '')}")
            continue
        lam = f", λ {e['lam']:.1e}" + ("" if e["engine"] == "pinocchio" else " (not judged)")
        lines.append(f"  {e['method']:13s} vs {e['engine']:13s} q̈ {e['qdd']:.1e}{lam} (tol {e['tol']:g}) "
                     f"{'agree' if e['ok'] else 'DISAGREE'}")
    motion = c.get("motion")
    if motion:
        lines.append(f"  {_verified_motion(motion)}")
    return lines


def _constrained_summary_text(demo: Demo) -> str:
    v, mult, form = demo.verify, demo.multipliers, matrices(demo.canonical)
    lines = [f"eombench demo: {_headline(demo)} — {count(demo)} methods, one form (10.40)", f"  {demo.cuts}", ""]
    for m, d in demo.derivations.items():
        shown = [s.title for s in d.steps[:-1]]
        lines.append(f"  {m:13s} {len(shown)} steps: " + "; ".join(shown))
    lines.append("")
    lines.append(f"  the form (10.40):  {FORM_1040}")
    lines += _entry_lines(form, [row["label"] for row in mult["rows"]])
    lines.append("")
    lines.append("  symbolically identical canonical forms (a, Γ, Q and J): " + ", ".join(
        f"{k} {'yes' if ok else 'NO'}" for k, ok in demo.symbolic_equal.items()))
    lines.append("  verify: " + _verify_counts(v))
    lines += ["  " + line for line in _constrained_verify_lines(v)]
    lines.append("")
    lines.append(f"  the multipliers at q = {np.round(mult['q'], 4).tolist()}, q̇ = {np.round(mult['qd'], 4).tolist()}, "
                 "τ = 0:")
    for k, row in enumerate(mult["rows"]):
        values = [f"{m} {_value(x['lam'][k])}" for m, x in mult["methods"].items()]
        values += [f"{name} {_value(e['lam'][k])}" for name, e in mult["engines"].items() if e["status"] == "ok"]
        lines.append(f"    {row['symbol']} ({row['label']}): " + ", ".join(values))
        lines.append(f"      = {row['text']}")
    for name, e in mult["engines"].items():
        if e["status"] != "ok":
            lines.append(f"    {name}: {e['status']} ({e['detail']})")
    for c in mult["comparisons"]:
        if c["against"] in ("pinocchio", "mujoco"):
            lines.append(f"    {c['method']:13s} vs {c['against']:9s} q̈ {c['qdd']:.1e}, λ {c['lam']:.1e} "
                         f"(tol {c['tol']:g}{'' if c['lam_judged'] else ', on q̈'}) "
                         f"{'agree' if c['ok'] else 'DISAGREE'}")
    s = demo.sample
    lines.append("  M, C q̇, g of the tree at the same state:")
    lines += _engine_lines(s)
    mo = demo.motion
    lines.append(f"  the motion: {_motion_sentence(mo)}")
    lines.append("")
    lines.append("  verdict: " + _verdict(demo))
    lines.append(f"  (built in {demo.seconds:.1f} s)")
    return "\n".join(lines)


def _motion_sentence(mo: dict) -> str:
    swing = (f"from rest to rest in {mo['period'] / 2:.2f} s, played out and back (one period, {mo['period']:.2f} s)"
             if mo["out_and_back"] else f"{mo['period']:.2f} s, repeating")
    return (f"under gravity with no drives, {swing}; simulated with {mo['method']}'s equations by the KKT system of "
            f"(10.40) (DOP853, no stabilization): energy drift {mo['energy_drift']:.1e}, constraint drift "
            f"{mo['constraint_drift']:.1e}; {mo['view']}")


DEMO_STYLE = """<style>
.figure { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: flex-start; margin: 1em 0; }
.figure .text { flex: 1 1 24em; } .strip { margin: 0.5em 0 1em; }
.method h4.cut { border-left: 4px solid #c0102a; padding-left: 0.4em; }
td.num { font-family: ui-monospace, monospace; text-align: right; white-space: nowrap; }
</style>"""


def _checks_html(v: dict) -> list[str]:
    """verify's checks (folded) and its exact agreement of every pair of methods."""
    rows = "".join(f"<tr><td>{html.escape(c['method'])}</td><td>{html.escape(c['name'])}</td>"
                   f"<td class='{'ok' if c['ok'] else 'bad'}'>{'pass' if c['ok'] else 'FAIL'}</td></tr>"
                   for c in v["identities"])
    pairs = "".join(f"<tr><td>{html.escape(p['a'])}</td><td>{html.escape(p['b'])}</td>"
                    f"<td class='{'ok' if p['equal'] else 'bad'}'>{'identical' if p['equal'] else 'DIFFER'}</td></tr>"
                    for p in v["pairs"])
    return [f"<details><summary>{len(v['identities'])} checks</summary><table><tr><th>method</th><th>check</th>"
            f"<th>result</th></tr>{rows}</table></details>",
            f"<table><tr><th>method</th><th>method</th><th>a, Γ, Q (exact)</th></tr>{pairs}</table>"]


def _columns_html(demo) -> list[str]:
    """One column per method: its own steps, in the handout's symbols (the last step, the form, apart)."""
    parts = []
    for d in demo.derivations.values():
        body = [f"<div class='method'><h3>{html.escape(d.title)}</h3>"]
        for k, step in enumerate(d.steps[:-1], start=1):
            body += _step_html(k, step)
        body.append("</div>")
        parts.append("\n".join(body))
    return parts + ["</div>"]


def _step_html(k: int, step) -> list[str]:
    cls = " class='cut'" if step.equations == "(10.40)" else ""
    return ([f"<h4{cls}>{k}. {html.escape(step.title)} <span class='eqno'>{html.escape(step.equations)}</span></h4>"
             f"<p class='muted'>{html.escape(step.text)}</p>"] + [explain.html_quantity(q) for q in step.quantities])


def _prose(text: str) -> str:
    """Escaped text with ``l_2`` → l<sub>2</sub> and ``f^1`` → f<sup>1</sup>."""
    out = re.sub(r"(?<=[A-Za-zλτ′])_([0-9]+|ν|γ)", r"<sub>\1</sub>", html.escape(text))
    return re.sub(r"\^([0-9]+|ν|γ)", r"<sup>\1</sup>", out)


def _multiplier_section_html(demo: Demo) -> list[str]:
    mult = demo.multipliers
    parts = ["<h2 id='multipliers'>3. The multipliers: the reaction at the cut</h2>",
             f"<p>The chain is cut open into a tree: {_prose(demo.cuts)}. The multipliers λ<sub>ν</sub> of "
             "(10.40) are the reaction of the cut, the force (and couple) the cut joint would carry:</p><ul>"]
    for row in mult["rows"]:
        parts.append(f"<li><b>{_prose(row['symbol'])}</b> "
                     f"(<code>{html.escape(row['label'])}</code>): {_prose(row['text'])}.</li>")
    parts.append("</ul>")
    engines = {k: e for k, e in mult["engines"].items() if e["status"] == "ok"}
    parts.append(f"<p>At one consistent state — q = {html.escape(_numbers(mult['q']))}, q̇ = "
                 f"{html.escape(_numbers(mult['qd']))} (admissible: J q̇ = 0), τ = 0, the linkage moving freely "
                 "under gravity — each method's q̈ and λ from the KKT system of its own (10.40): its a, Γ, Q and its "
                 "own multiplier terms J<sub>m</sub> (read off its equations at the state), with the constraint at "
                 "acceleration level J q̈ = −J̇ q̇; beside the engines' constrained dynamics (their generalized "
                 "reaction written as Jᵀλ in these rows):</p>")
    head = ("<tr><th></th>" + "".join(f"<th>{html.escape(m)}</th>" for m in mult["methods"])
            + "".join(f"<th>{html.escape(name)}</th>" for name in engines) + "</tr>")
    body = []
    for k, row in enumerate(mult["rows"]):
        cells = ([_value(v["lam"][k]) for v in mult["methods"].values()]
                 + [_value(e["lam"][k]) for e in engines.values()])
        body.append(f"<tr class='lam'><th>{_prose(row['symbol'])} "
                    f"({html.escape(row['label'])})</th>"
                    + "".join(f"<td class='num'>{c}</td>" for c in cells) + "</tr>")
    for g in range(demo.dof):
        cells = ([_value(v["qdd"][g]) for v in mult["methods"].values()]
                 + [_value(e["qdd"][g]) for e in engines.values()])
        body.append(f"<tr class='qdd'><th>q̈<sub>{g + 1}</sub></th>"
                    + "".join(f"<td class='num'>{c}</td>" for c in cells) + "</tr>")
    parts.append(f"<table id='multiplier-values'>{head}{''.join(body)}</table>")
    how = [f"{html.escape(name)}: {html.escape(e['how'])}" for name, e in engines.items()]
    how += [f"{html.escape(name)}: {html.escape(e['status'])} ({html.escape(e['detail'])})"
            for name, e in mult["engines"].items() if e["status"] != "ok"]
    parts.append("<p class='muted'>" + "; ".join(how) + ".</p>")
    rows = "".join(f"<tr><td>{html.escape(c['method'])}</td><td>{html.escape(c['against'])}</td>"
                   f"<td class='num'>{c['qdd']:.1e}</td><td class='num'>{c['lam']:.1e}"
                   f"{'' if c['lam_judged'] else ' (not judged)'}</td><td>{c['tol']:g}</td>"
                   f"<td class='{'ok' if c['ok'] else 'bad'}'>{'agree' if c['ok'] else 'DISAGREE'}</td></tr>"
                   for c in mult["comparisons"])
    parts.append("<table><tr><th>method</th><th>against</th><th>q̈</th><th>λ</th><th>tol</th><th>largest relative "
                 f"difference</th></tr>{rows}</table>")
    parts.append("<p class='muted'>MuJoCo's equality constraints are soft (a small regularization), so its q̈ is "
                 "judged within a looser tolerance and its λ is shown, not judged.</p>")
    return parts


def _motion_html(demo: Demo) -> list[str]:
    mo = demo.motion
    text = (f"<p>The {html.escape(demo.robot)} let go from rest under gravity, no drives: q(t) integrated with "
            f"(10.40) from {html.escape(mo['method'])}'s equations (the KKT system of its own (10.40), the "
            "constraint at acceleration level from the harness's J; DOP853, no constraint stabilization). Bars join "
            "each link's joint to what it carries, dots mark the centres of mass, the red ring the cut point P, where "
            "the loop was cut and the multipliers act.</p>"
            f"<p class='muted'>{html.escape(_motion_sentence(mo))}.</p>")
    return ["<h2 id='mechanism'>The mechanism moving</h2>",
            f"<div class='figure'>{mo['animation_svg']}<div class='text'>{text}</div></div>",
            f"<div class='strip'>{mo['strip_svg']}</div>"]


def _constrained_to_html(demo: Demo) -> str:
    v = demo.verify
    parts = [DEMO_STYLE,
             f"<h1>{count(demo).capitalize()} methods, one form (10.40): {html.escape(_headline(demo))}</h1>",
             "<p>A closed chain: its loop is cut open into a tree, whose coordinates q are tied by the constraint "
             "equations f<sup>ν</sup>(q) = 0. Each classical method — the general laws of mechanics, d'Alembert's "
             "principle, Lagrange's equations, Newton–Euler — derives the tree's equations of motion its own way and "
             "brings in the reaction of the cut its own way (marked in red below); all of them end in "
             f"{FORM_1040_HTML} (10.40).</p>"]
    parts += _motion_html(demo)
    parts.append("<h2>1. Each method's own quantities</h2><div class='columns'>")
    parts += _columns_html(demo)
    parts += _form_html(demo, ", a, Γ, Q and J")
    parts += _multiplier_section_html(demo)
    parts.append("<h2>4. The equivalence check</h2>")
    parts.append(f"<p>eombench verify: every method's equations, evaluated exactly in rational arithmetic at "
                 f"{v['exact_states']} rational states, have the structure of (10.40) — (10.9) plus terms affine in λ "
                 "— whose coefficients of λ<sub>ν</sub> are exactly −∂f<sup>ν</sup>/∂q<sup>γ</sup> of the harness's "
                 "own constraint functions; a, Γ, Q satisfy the identities; every pair of methods gives the same a, "
                 f"Γ, Q exactly. {html.escape(_verify_counts(v))}.</p>")
    parts += _checks_html(v)
    c = v.get("constrained") or {}
    rows = []
    for r in c.get("methods", []):
        rows.append(f"<tr><td>{html.escape(r['method'])}</td><td>{html.escape(r['against'])}</td>"
                    f"<td class='num'>{r['qdd']:.1e}</td><td class='num'>{r['lam']:.1e}</td><td>{r['tol']:g}</td>"
                    f"<td class='{'ok' if r['ok'] else 'bad'}'>{'agree' if r['ok'] else 'DISAGREE'}</td></tr>")
    for e in c.get("engines", []):
        if e["status"] != "ok":
            rows.append(f"<tr><td>–</td><td>{html.escape(e['engine'])}</td><td colspan='4' class='muted'>"
                        f"{html.escape(e['status'])}: {html.escape(e.get('detail', ''))}</td></tr>")
            continue
        rows.append(f"<tr><td>{html.escape(e['method'])}</td><td>{html.escape(e['engine'])}</td>"
                    f"<td class='num'>{e['qdd']:.1e}</td><td class='num'>{e['lam']:.1e}"
                    f"{'' if e['engine'] == 'pinocchio' else ' (not judged)'}</td><td>{e['tol']:g}</td>"
                    f"<td class='{'ok' if e['ok'] else 'bad'}'>{'agree' if e['ok'] else 'DISAGREE'}</td></tr>")
    parts.append(f"<p>Constrained dynamics (10.40) at {c.get('states', 0)} consistent states: each method's q̈ and λ by "
                 "the KKT system of its own equations, against the first method's and the engines' (largest relative "
                 "difference):</p>")
    parts.append("<table id='verify-constrained'><tr><th>method</th><th>against</th><th>q̈</th><th>λ</th><th>tol</th>"
                 f"<th>verdict</th></tr>{''.join(rows)}</table>")
    motion = c.get("motion")
    if motion:
        parts.append(f"<p>A {html.escape(_verified_motion(motion))}.</p>")
    s = demo.sample
    parts.append(f"<h2>5. The tree's terms against the engines</h2><p>At the same state, q = "
                 f"{html.escape(_numbers(s['q']))}, q̇ = {html.escape(_numbers(s['qd']))}: M, C q̇ and g of the tree "
                 "from (10.40) and from each engine, and the largest relative difference.</p>")
    parts.append(_engine_table(s, "(10.40)"))
    verdict = _verdict(demo)
    parts.append(f"<h2>Verdict</h2><p id='verdict' class='{'ok' if demo.ok else 'bad'}'>"
                 f"{html.escape(verdict[0].upper() + verdict[1:])}.</p>")
    parts.append(f"<p class='muted'>Built in {demo.seconds:.1f} s.</p>")
    return explain.html_page(f"eombench demo: {demo.robot}", "\n".join(parts))


def _constrained_to_markdown(demo: Demo) -> str:
    mult = demo.multipliers
    out = [f"# {count(demo).capitalize()} methods, one form (10.40): {_headline(demo)}", "",
           demo.cuts[0].upper() + demo.cuts[1:] + ".", "",
           "## The mechanism moving", "", "![the mechanism moving (SMIL animation)](mechanism.svg)", "",
           "![frames of the motion](mechanism-frames.svg)", "", _motion_sentence(demo.motion) + ".", ""]
    out += _markdown_derivations(demo)
    out += ["## The multipliers: the reaction at the cut", ""]
    out += [f"* ${sp.latex(sp.Symbol(row['symbol'].replace('_', '_{') + '}'))}$ (`{row['label']}`): {row['text']}."
            for row in mult["rows"]] + [""]
    engines = {k: e for k, e in mult["engines"].items() if e["status"] == "ok"}
    out.append(f"At q = {np.round(mult['q'], 6).tolist()}, q̇ = {np.round(mult['qd'], 6).tolist()}, τ = 0:")
    out.append("")
    out.append("| | " + " | ".join(list(mult["methods"]) + list(engines)) + " |")
    out.append("|---" * (1 + len(mult["methods"]) + len(engines)) + "|")
    for k, row in enumerate(mult["rows"]):
        cells = ([_value(v["lam"][k]) for v in mult["methods"].values()]
                 + [_value(e["lam"][k]) for e in engines.values()])
        out.append(f"| {row['symbol']} ({row['label']}) | " + " | ".join(cells) + " |")
    out += ["", "```", summary_text(demo), "```"]
    return "\n".join(out)


def _constrained_to_latex(demo: Demo) -> str:
    mult = demo.multipliers
    out = [f"% eombench demo: {demo.robot} -- {count(demo)} methods, one form (10.40)",
           "% the motion: mechanism.svg (animation) and mechanism-frames.svg (frames)"] + _latex_derivations(demo)
    out.append(r"\subsection*{The multipliers: the reaction at the cut}")
    out.append(r"\begin{itemize}")
    out += [rf"\item ${sp.latex(sp.Symbol(row['symbol'].replace('_', '_{') + '}'))}$ "
            rf"(\texttt{{{row['label']}}}): {explain.latex_escape(row['text'])}." for row in mult["rows"]]
    out.append(r"\end{itemize}")
    engines = {k: e for k, e in mult["engines"].items() if e["status"] == "ok"}
    names = list(mult["methods"]) + list(engines)
    out.append(r"\begin{tabular}{l" + "r" * len(names) + "}")
    out.append(" & ".join([""] + [n.replace("_", r"\_") for n in names]) + r" \\ \hline")
    for k in range(len(mult["rows"])):
        cells = ([_value(v["lam"][k]) for v in mult["methods"].values()]
                 + [_value(e["lam"][k]) for e in engines.values()])
        out.append(f"$\\lambda_{{{k + 1}}}$ & " + " & ".join(cells) + r" \\")
    out.append(r"\end{tabular}")
    return "\n".join(out)
