"""The canonical form (10.9) as expressions: ``a``, symmetrized ``Γ`` and ``Q`` of a formed result.

Where the method formed ``a``, ``Γ``, ``Q`` itself (general laws), those are
used; otherwise they are read off the residuals symbolically on the method's
backend: ``a_αγ = ∂E_γ/∂q̈^α``, ``Γ^s_αβ,γ = ½ ∂²E_γ/∂q̇^α∂q̇^β``,
``Q_γ = −E_γ(q, 0, 0, 0)``.  (:mod:`eombench.benchmarks.reduction` has already
checked that ``E`` has form (10.9), so these do not depend on ``q̇``, ``q̈``.)
"""

from __future__ import annotations

from dataclasses import dataclass

from eombench.methods import dag
from eombench.methods.base import Formed


@dataclass
class CanonicalForm:
    """``a[α][γ]``, ``gamma[α][β][γ]`` (symmetric in α, β) and ``Q[γ]`` as backend expressions."""

    formed: Formed
    a: list
    gamma: list
    Q: list

    def expressions(self) -> list:
        n = len(self.Q)
        return ([self.a[i][j] for i in range(n) for j in range(n)]
                + [self.gamma[i][j][k] for i in range(n) for j in range(n) for k in range(n)] + list(self.Q))


def canonical_form(formed: Formed, simplify: bool = False) -> CanonicalForm:
    """Form ``a``, ``Γ^s``, ``Q`` symbolically (see the module docstring)."""
    b, x, n = formed.backend, formed.coordinates, formed.robot.dof
    with b.formation_context():
        if formed.forms_canonical:
            a = formed.metric_tensor
            G = formed.christoffel
            gamma = [[[(G[i][j][k] + G[j][i][k]) / 2 for k in range(n)] for j in range(n)] for i in range(n)]
            Q = list(formed.generalized_forces)
        else:
            E = formed.residuals
            dE_dqdd = b.jacobian(E, x.qdd)                    # [γ][α]
            a = [[dE_dqdd[g][al] for g in range(n)] for al in range(n)]
            dE_dqd = b.jacobian(E, x.qd)                      # [γ][α]
            second = b.jacobian([dE_dqd[g][al] for al in range(n) for g in range(n)], x.qd)
            gamma = [[[second[al * n + g][be] / 2 for g in range(n)] for be in range(n)] for al in range(n)]
            rest = {s: b.zero for s in list(x.qd) + list(x.qdd) + list(x.tau)}
            Q = [-b.substitute(E[g], rest) for g in range(n)]
        if simplify:
            a = [[b.simplify(e) for e in row] for row in a]
            gamma = [[[b.simplify(e) for e in row] for row in plane] for plane in gamma]
            Q = [b.simplify(e) for e in Q]
    return CanonicalForm(formed, a, gamma, Q)


def _entries(form: CanonicalForm):
    n = len(form.Q)
    for i in range(n):
        for j in range(n):
            yield f"a[{i},{j}]", form.a[i][j]
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                yield f"Γ[{i},{j},{k}]", form.gamma[i][j][k]
    for k in range(n):
        yield f"Q[{k}]", form.Q[k]


LARGE = 4000  # operations (written out) above which text output uses shared subexpressions


def render(form: CanonicalForm, fmt: str = "text", title: str = "") -> str:
    """``text``, ``latex`` or ``json`` of the non-zero entries."""
    import json

    import sympy as sp

    b = form.formed.backend
    entries = [(label, b.to_sympy(e)) for label, e in _entries(form)]
    entries = [(label, e) for label, e in entries if e != 0]
    if fmt == "json":
        return json.dumps({"robot": form.formed.robot.name, "method": form.formed.method,
                           "entries": {label: str(e) for label, e in entries}}, indent=2, ensure_ascii=False)
    graph = dag.from_sympy([e for _, e in entries])
    before, after = dag.count_operations(graph)
    head = [title, f"form (10.9): sum_a a[a,g] q''_a + sum_ab Γ[a,b,g] q'_a q'_b = Q[g] + tau[g]"
            f"   ({before} operations written out, {after} with shared subexpressions)", ""]
    if fmt == "latex":
        sym = {"a": "a", "Γ": r"\Gamma", "Q": "Q"}
        lines = [r"\begin{align*}"]
        for label, e in entries:
            kind, idx = label.split("[")
            lines.append(f"{sym[kind]}_{{{idx.rstrip(']').replace(',', '')}}} &= {sp.latex(e)} \\\\")
        lines.append(r"\end{align*}")
        return "\n".join(["% " + h for h in head if h] + lines)
    if before > LARGE:
        return "\n".join(head + dag.to_program(graph, [label for label, _ in entries]))
    return "\n".join(head + [f"{label} = {e}" for label, e in entries])
