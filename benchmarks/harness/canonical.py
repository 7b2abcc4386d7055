"""The canonical form (10.9) as expressions: ``a``, symmetrized ``Γ`` and ``Q`` of a formed result.

Where the method formed ``a``, ``Γ``, ``Q`` itself (general laws), those are
used; otherwise they are read off the residuals symbolically on the method's
backend: ``a_αγ = ∂E_γ/∂q̈^α``, ``Γ^s_αβ,γ = ½ ∂²E_γ/∂q̇^α∂q̇^β``,
``Q_γ = −E_γ(q, 0, 0, 0)``.  (:mod:`eombench.benchmarks.harness.reduction` has already
checked that ``E`` has form (10.9), so these do not depend on ``q̇``, ``q̈``.)

A robot with joint friction has ``E − D`` of form (10.9), ``D_γ = f_v q̇^γ + f_c sgn q̇^γ``
(:func:`~eombench.methods.kinematics.joint_friction`; the reduction checks that ``D`` is the model's): the
read-off above gives ``a``, ``Γ``, ``Q`` all the same — ``D`` is linear in ``q̇`` where it is smooth, so its second
derivative is zero (``sgn`` has derivative zero on every backend), it vanishes at ``q̇ = 0`` (``sgn 0 = 0``), and
it has no ``q̈`` — and :func:`mhg_terms` puts it in ``h``, every force that depends on ``q̇``:
``M q̈ + h + g = τ`` with ``h = C q̇ + D``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import sympy as sp

from eombench import notation
from eombench.graph import dag, sympy_reader
from eombench.methods.base import MHG, Formed
from eombench.methods.kinematics import joint_friction
from eombench.methods.steps import for_display, rows_text


@dataclass
class CanonicalForm:
    """``a[α][γ]``, ``gamma[α][β][γ]`` (symmetric in α, β) and ``Q[γ]`` as backend expressions."""

    formed: Formed
    a: list
    gamma: list
    Q: list
    J: list | None = None
    """(10.40) ``J[ν][γ] = ∂f^ν/∂q^γ`` as the method formed it: ``−∂E_γ/∂λ_ν`` (``None`` without constraints)."""

    def expressions(self) -> list:
        n = len(self.Q)
        return ([self.a[i][j] for i in range(n) for j in range(n)]
                + [self.gamma[i][j][k] for i in range(n) for j in range(n) for k in range(n)] + list(self.Q))


def canonical_form(formed: Formed, simplify: bool = False) -> CanonicalForm:
    """Form ``a``, ``Γ^s``, ``Q`` symbolically (see the module docstring)."""
    b, x, n = formed.backend, formed.coordinates, formed.robot.dof
    E = formed.residuals
    with b.formation_context():
        if formed.metric_tensor is not None:
            a = formed.metric_tensor
        else:
            dE_dqdd = b.jacobian(E, x.qdd)                    # [γ][α]
            a = [[dE_dqdd[g][al] for g in range(n)] for al in range(n)]
        if formed.christoffel is not None:
            G = formed.christoffel
            gamma = [[[(G[i][j][k] + G[j][i][k]) / 2 for k in range(n)] for j in range(n)] for i in range(n)]
        else:
            dE_dqd = b.jacobian(E, x.qd)                      # [γ][α]
            second = b.jacobian([dE_dqd[g][al] for al in range(n) for g in range(n)], x.qd)
            gamma = [[[second[al * n + g][be] / 2 for g in range(n)] for be in range(n)] for al in range(n)]
        if formed.generalized_forces is not None:
            Q = list(formed.generalized_forces)
        else:
            rest = {s: b.zero for s in list(x.qd) + list(x.qdd) + list(x.tau) + list(x.lam)}
            Q = [-b.substitute(E[g], rest) for g in range(n)]
        J = None
        if x.lam:
            dE_dlam = b.jacobian(formed.residuals, x.lam)       # [γ][ν]
            J = [[-dE_dlam[g][nu] for g in range(n)] for nu in range(len(x.lam))]
        if simplify:
            if J is not None:
                J = [[b.simplify(e) for e in row] for row in J]
            a = [[b.simplify(e) for e in row] for row in a]
            gamma = [[[b.simplify(e) for e in row] for row in plane] for plane in gamma]
            Q = [b.simplify(e) for e in Q]
    return CanonicalForm(formed, a, gamma, Q, J)


def inverse_dynamics(formed: Formed) -> list:
    """``τ_γ(q, q̇, q̈) = E_γ(q, q̇, q̈, τ = 0)``: the residuals without the drives (and, for a constrained robot,
    without the multipliers: the inverse dynamics of its tree), on the formed result's backend."""
    b, x = formed.backend, formed.coordinates
    idle = {s: b.zero for s in list(x.tau) + list(x.lam)}
    with b.formation_context():
        return [b.substitute(e, idle) for e in formed.residuals]


def mhg_terms(formed: Formed) -> MHG:
    """``M``, ``h = C(q, q̇) q̇ + D(q̇)``, ``g`` of a formed result, from its own equations (the ``mhg`` target):
    ``M q̈ + h + g = τ``, with ``h`` every force that depends on ``q̇`` — the Coriolis and centrifugal forces and,
    where the joints have friction, ``D_γ = f_v q̇^γ + f_c sgn q̇^γ`` (MuJoCo's ``qfrc_bias − qfrc_passive`` is
    ``h + g``).

    A tool that forms them itself (:attr:`Formed.mhg`) gives its own.  What a method forms itself it gives
    itself: ``M = aᵀ`` from its ``a``, ``h_γ = ΣΣ Γ_αβ,γ q̇^α q̇^β`` (10.9) from its ``Γ`` (and ``D`` of the model,
    which the reduction checked its residuals carry), ``g = −Q`` (10.10) from its ``Q``.  The rest is read off the
    inverse dynamics ``τ`` (:func:`inverse_dynamics`) on the method's backend: ``M_γα = ∂τ_γ/∂q̈^α``,
    ``g_γ = τ_γ(q, 0, 0)`` and ``h_γ = τ_γ(q, q̇, 0) − g_γ``.
    """
    if formed.mhg is not None:
        return formed.mhg
    b, x, n = formed.backend, formed.coordinates, formed.robot.dof
    tau = None if formed.forms_canonical else inverse_dynamics(formed)
    M, g = mass_and_gravity(formed, tau)
    with b.formation_context():
        if formed.christoffel is not None:
            G = formed.christoffel
            h = [sum((G[al][be][k] * x.qd[al] * x.qd[be] for al in range(n) for be in range(n)
                      if not b.is_zero(G[al][be][k])), b.zero) for k in range(n)]
            for k, drag in joint_friction(formed.robot, b, x.qd).items():        # h = C q̇ + D
                h[k] = h[k] + drag
        else:
            h = [b.substitute(e, {s: b.zero for s in x.qdd}) - gk for e, gk in zip(tau, g)]
    return MHG(M, h, g)


def mass_and_gravity(formed: Formed, tau: list | None) -> tuple[list, list]:
    """``M[γ][α]`` and ``g[γ]`` of a formed result: its own ``a`` and ``−Q`` where it forms them (the general laws
    both, the composite rigid bodies both, ...), else ``∂τ_γ/∂q̈^α`` and ``τ_γ(q, 0, 0)`` of its inverse dynamics
    ``tau`` (:func:`inverse_dynamics`)."""
    b, x, n = formed.backend, formed.coordinates, formed.robot.dof
    with b.formation_context():
        if formed.metric_tensor is not None:
            a = formed.metric_tensor
            M = [[a[al][g] for al in range(n)] for g in range(n)]
        else:
            M = b.jacobian(tau, x.qdd)
        if formed.generalized_forces is not None:
            return M, [-Q for Q in formed.generalized_forces]
        rest = {s: b.zero for s in list(x.qd) + list(x.qdd)}
        return M, [b.substitute(e, rest) for e in tau]


def mhg_expressions(terms: MHG) -> list:
    """``M`` (row-major, ``n²``), then ``h``, then ``g``: the order of the ``mhg`` target's graph and values."""
    return [e for row in terms.M for e in row] + list(terms.h) + list(terms.g)


def indexed_entries(form: CanonicalForm):
    """``(symbol, index groups, expression)`` of every distinct entry, 0-based as Python holds them: ``a_αγ``, the
    symmetrized ``Γ_αβ,γ`` for ``α ≤ β`` (``Γ_βα,γ`` is the same expression), ``Q_γ``."""
    n = len(form.Q)
    for i in range(n):
        for j in range(n):
            yield "a", ((i, j),), form.a[i][j]
    for i in range(n):
        for j in range(i, n):
            for k in range(n):
                yield "Γ", ((i, j), (k,)), form.gamma[i][j][k]
    for k in range(n):
        yield "Q", ((k,),), form.Q[k]


def form_entries(form: CanonicalForm):
    """``(label, expression)`` of every distinct entry (:func:`indexed_entries`), labelled in the handout's
    notation, from 1: ``a_12``, ``Γ_12,1``, ``Q_1``."""
    for symbol, groups, e in indexed_entries(form):
        yield notation.label(symbol, *groups), e


def _twins(symbol: str, groups: tuple) -> list[tuple]:
    """The index groups an entry stands for: ``Γ_αβ,γ`` and ``Γ_βα,γ`` for ``α ≠ β`` (one symmetric value, two
    terms of the sum in (10.9)); every other entry, itself."""
    if symbol == "Γ" and groups[0][0] != groups[0][1]:
        (al, be), rest = groups[0], groups[1:]
        return [groups, ((be, al), *rest)]
    return [groups]


LARGE = 4000  # operations (written out) above which text output uses shared subexpressions

INDICES_NOTE = ("indices 1..n as in the handout; Γ is symmetric in α, β and each entry with α ≠ β is listed under "
                "both its names, Γ_αβ,γ = Γ_βα,γ, so that the sum over all α, β of the listed entries is (10.9)'s")
"""What ``derive`` says of its entries: how they are numbered and how to sum them."""


def render(form: CanonicalForm, fmt: str = "text", title: str = "") -> str:
    """``text``, ``latex`` or ``json`` of the non-zero entries of ``a``, ``Γ`` and ``Q``, labelled from 1
    (:mod:`eombench.notation`), each ``Γ_αβ,γ`` with ``α ≠ β`` under both its names (:data:`INDICES_NOTE`)."""
    b = form.formed.backend
    entries = [(symbol, groups, b.to_sympy(e)) for symbol, groups, e in indexed_entries(form)]
    entries = [(symbol, groups, e) for symbol, groups, e in entries if e != 0]
    constraint = _constraint_entries(form)
    if fmt == "json":
        out = {"robot": form.formed.robot.name, "method": form.formed.method,
               "index_base": notation.INDEX_BASE, "form": notation.FORM_10_9, "indices": INDICES_NOTE,
               "entries": {notation.label(symbol, *twin): str(e) for symbol, groups, e in entries
                           for twin in _twins(symbol, groups)}}
        if constraint:
            out["constraint_jacobian"] = {label: str(e) for label, e in constraint[0]}
            out["multiplier_terms"] = {label: str(e) for label, e in constraint[1]}
        friction = friction_entries(form)
        if friction:
            out["friction"] = {notation.label("D", (g,)): str(e) for g, e in friction}
        return json.dumps(out, indent=2, ensure_ascii=False)
    graph = sympy_reader.from_sympy([e for _, _, e in entries])
    before, after = dag.count_operations(graph)
    head = [title, f"form (10.9): {notation.FORM_10_9}   ({before} operations written out, {after} with shared "
                   "subexpressions)", INDICES_NOTE, ""]
    if fmt == "latex":
        symbols = {"a": "a", "Γ": r"\Gamma", "Q": "Q"}
        lines = [r"\begin{align*}"]
        for symbol, groups, e in entries:
            names = " = ".join(notation.latex_label(symbols[symbol], *twin) for twin in _twins(symbol, groups))
            lines.append(f"{names} &= {sp.latex(for_display(e))} \\\\")
        lines.append(r"\end{align*}")
        if constraint:
            lines += [r"\begin{align*}"] + [f"{latex} &= {sp.latex(for_display(e))} \\\\"
                                              for latex, e in constraint[2]] + [r"\end{align*}"]
        friction = friction_entries(form)
        if friction:
            lines += [r"\begin{align*}"] + [f"{notation.latex_label('D', (g,))} &= {sp.latex(for_display(e))} \\\\"
                                              for g, e in friction] + [r"\end{align*}"]
        return "\n".join(["% " + h for h in head if h] + lines)
    labels = [" = ".join(notation.label(symbol, *twin) for twin in _twins(symbol, groups))
              for symbol, groups, _ in entries]
    tail = _friction_lines(form)
    if constraint:
        tail += ["", "(10.40): + λ_ν ∂f^ν/∂q^γ on the right; the constraint Jacobian J_νγ = ∂f^ν/∂q^γ as the method "
                    "formed it (−∂E_γ/∂λ_ν), rows " + rows_text(form.formed.robot)]
        tail += [f"{label} = {e}" for label, e in constraint[0]]
        tail += ["", "multiplier terms of each equation, Q^r_γ = Σ_ν λ_ν J_νγ (the reaction of the cut):"]
        tail += [f"{label} = {e}" for label, e in constraint[1]]
    if before > LARGE:
        return "\n".join(head + dag.to_program(graph, labels) + tail)
    return "\n".join(head + [f"{label} = {e}" for label, (_, _, e) in zip(labels, entries)] + tail)


def friction_entries(form: CanonicalForm) -> list[tuple[int, object]]:
    """``(γ, sympy expression)`` of each joint's friction ``D_γ = f_v q̇^γ + f_c sgn q̇^γ`` of the model (what
    the reduction checked the method's residuals carry besides form (10.9)), ``γ`` 0-based; empty without."""
    b, x = form.formed.backend, form.formed.coordinates
    return [(g, b.to_sympy(e)) for g, e in sorted(joint_friction(form.formed.robot, b, x.qd).items())]


def _friction_lines(form: CanonicalForm) -> list[str]:
    entries = friction_entries(form)
    if not entries:
        return []
    return (["", "the joints' friction (10.10), non-potential: Σ a q̈ + ΣΣ Γ q̇ q̇ + D = Q + τ, D_γ = f_v q̇^γ + "
                 "f_c sgn q̇^γ (sgn 0 = 0):"] + [f"{notation.label('D', (g,))} = {e}" for g, e in entries])


def _constraint_entries(form: CanonicalForm):
    """``(J entries, multiplier terms, LaTeX of both)``: sympy ``(label, expr)`` pairs labelled from 1 (``J_21`` is
    ``∂f^2/∂q^1``, ``Q^r_1``), or ``None``."""
    if form.J is None:
        return None
    b, x = form.formed.backend, form.formed.coordinates
    n = len(form.Q)
    J = [[b.to_sympy(e) for e in row] for row in form.J]
    lam = [b.to_sympy(v) for v in x.lam]
    jacobian = [((nu, g), J[nu][g]) for nu in range(len(J)) for g in range(n) if J[nu][g] != 0]
    terms = [(g, sum((lam[nu] * J[nu][g] for nu in range(len(J))), 0)) for g in range(n)]
    latex = ([(notation.latex_label("J", (nu, g)), e) for (nu, g), e in jacobian]
             + [(notation.latex_label("Q^r", (g,)), e) for g, e in terms])
    return ([(notation.label("J", (nu, g)), e) for (nu, g), e in jacobian],
            [(notation.label("Q^r", (g,)), e) for g, e in terms], latex)
