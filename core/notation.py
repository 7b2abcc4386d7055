"""The handout's notation for every label a person reads: coordinates and indices ``1..n``.

Python holds ``a_αγ`` in ``a[α - 1][γ - 1]`` (0-based, as Python is); what eombench prints or writes — ``derive``,
``explain``, the teaching pages, the checks' messages, LaTeX — names it as the handout does, from 1: ``a_12``,
``Γ_12,1``, ``Q_1``, ``q_1``.  The labels are made here, from the 0-based indices the code holds, so that no
verb counts from 0 where another counts from 1.  Where an index has two digits (``n ≥ 10``) a group of indices
is written in braces with commas (``a_{10,11}``, ``Γ_{1,10},3``) so that it still reads one way.

Nothing is imported here: every layer may label what it prints.
"""

from __future__ import annotations

from collections.abc import Sequence

INDEX_BASE = 1
"""Indices and coordinates in every text eombench prints or writes count from 1, as in the handout."""

FORM_10_9 = "Σ_α a_αγ q̈^α + Σ_α Σ_β Γ_αβ,γ q̇^α q̇^β = Q_γ + τ_γ"
"""Form (10.9) in the handout's symbols (with the drives ``τ_γ`` on the right), ``α, β, γ = 1..n``."""

FORM_10_9_LATEX = (r"\sum_\alpha a_{\alpha\gamma}\,\ddot q^\alpha + \sum_\alpha\sum_\beta \Gamma_{\alpha\beta,\gamma}"
                   r"\,\dot q^\alpha \dot q^\beta = Q_\gamma + \tau_\gamma")
"""Form (10.9) in LaTeX."""


def _group(indices: Sequence[int], separator: str) -> str:
    """One group of 0-based ``indices`` as the handout's subscript: ``12``, or ``{10,11}`` past one digit."""
    ones = [str(k + INDEX_BASE) for k in indices]
    if all(len(k) == 1 for k in ones):
        return "".join(ones)
    return ones[0] if len(ones) == 1 else "{" + separator.join(ones) + "}"


def label(symbol: str, *groups: Sequence[int]) -> str:
    """The text label of an entry from its 0-based indices, in groups: ``label("a", (0, 1))`` is ``a_12``,
    ``label("Γ", (0, 1), (0,))`` is ``Γ_12,1`` (``Γ_αβ,γ``), ``label("Q", (0,))`` is ``Q_1``."""
    return f"{symbol}_" + ",".join(_group(g, ",") for g in groups)


def latex_label(symbol: str, *groups: Sequence[int]) -> str:
    """:func:`label` in LaTeX: ``a_{12}``, ``\\Gamma_{12,1}``, ``a_{10\\,11}`` (``symbol`` is LaTeX already)."""
    parts = []
    for g in groups:
        text = _group(g, r"\,")
        parts.append(text[1:-1] if text.startswith("{") else text)
    return f"{symbol}_{{{','.join(parts)}}}"


def index(k: int) -> int:
    """The handout's number of the 0-based index ``k`` (coordinate ``q_{k+1}``, equation ``γ = k + 1``)."""
    return k + INDEX_BASE


__all__ = ["FORM_10_9", "FORM_10_9_LATEX", "INDEX_BASE", "index", "label", "latex_label"]
