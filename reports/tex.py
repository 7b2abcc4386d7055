r"""The report as LaTeX for papers: ``report.tex``, the tables as booktabs tables, the findings as an itemized list.

>>> from eombench.reports import render, tex
>>> print(tex.latex("a_αγ ≤ 1e-8 × Γ, 50 % of q̇"))
... # doctest: +NORMALIZE_WHITESPACE
a\_\ensuremath{\alpha}\ensuremath{\gamma} \ensuremath{\leq} 1e-8 \ensuremath{\times}
\ensuremath{\Gamma}, 50 \% of \ensuremath{\dot{q}}

:func:`document` writes the report's blocks (:mod:`~eombench.reports.render`) as one **standalone** document
(``\documentclass{article}`` on A4 landscape pages, for ``pdflatex``): every heading a section with its
``\label`` (the report's anchors, :func:`~eombench.reports.render.anchor`), every table a ``longtable`` with
booktabs rules and a caption (it breaks across pages, its header repeated), every figure ``figures/<name>.png``
with its caption, and the findings an ``enumerate`` whose items name their tables with ``\hyperref``.  To put
a part of it into a paper, copy the environments between ``\begin{document}`` and ``\end{document}``: they need
``booktabs``, ``longtable``, ``graphicx``, ``amsmath``, ``amssymb`` and ``hyperref``, nothing else.

The source is ASCII: every character of the report's text outside ASCII is written as its LaTeX command
(``Γ`` as ``\ensuremath{\Gamma}``, ``q̇`` as ``\ensuremath{\dot{q}}``, ``×`` as ``\ensuremath{\times}``, ``–``
as ``--``) and the ten special characters are escaped, so it compiles without ``inputenc`` or a Unicode engine.
"""

from __future__ import annotations

import re
import unicodedata

from eombench.reports.render import Details, Findings, Heading, Items, Picture, Table, Text, shown_columns

SPECIAL = {"\\": r"\textbackslash{}", "{": r"\{", "}": r"\}", "$": r"\$", "&": r"\&", "#": r"\#", "_": r"\_",
           "%": r"\%", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "<": r"\textless{}",
           ">": r"\textgreater{}"}
"""The characters LaTeX reads as commands, and how to write them as text."""

MATH = {"α": r"\alpha", "β": r"\beta", "γ": r"\gamma", "δ": r"\delta", "λ": r"\lambda", "ν": r"\nu", "ξ": r"\xi",
        "π": r"\pi", "ρ": r"\rho", "τ": r"\tau", "φ": r"\varphi", "ψ": r"\psi", "θ": r"\theta", "ω": r"\omega",
        "Γ": r"\Gamma", "Π": r"\Pi", "Ω": r"\Omega", "Δ": r"\Delta", "µ": r"\mu", "μ": r"\mu", "×": r"\times",
        "·": r"\cdot", "−": "-", "≤": r"\leq", "≥": r"\geq", "≈": r"\approx", "∂": r"\partial", "★": r"\star",
        "✗": r"\times", "●": r"\bullet", "○": r"\circ", "◆": r"\blacklozenge", "→": r"\to",
        "↔": r"\leftrightarrow", "√": r"\surd", "∞": r"\infty", "±": r"\pm", "½": r"\tfrac{1}{2}",
        "⅓": r"\tfrac{1}{3}", "⅔": r"\tfrac{2}{3}", "¼": r"\tfrac{1}{4}", "¾": r"\tfrac{3}{4}", "ᵀ": r"^{\mathsf{T}}",
        "⁰": "^{0}", "¹": "^{1}", "²": "^{2}", "³": "^{3}", "⁴": "^{4}", "⁵": "^{5}", "⁶": "^{6}", "⁷": "^{7}",
        "⁸": "^{8}", "⁹": "^{9}", "⁻": "^{-}", "₀": "_{0}", "₁": "_{1}", "₂": "_{2}", "₃": "_{3}"}
"""Characters written in math mode (``\\ensuremath`` around each, so they read the same in text and in tables)."""

TEXT = {"–": "--", "—": "---", "“": "``", "”": "''", "‘": "`", "’": "'", "…": r"\ldots{}", "\u00a0": "~",
        "é": r"\'e", "è": r"\`e", "ü": r'\"u', "ö": r'\"o', "ä": r'\"a', "č": r"\v{c}", "ć": r"\'c", "š": r"\v{s}",
        "ž": r"\v{z}", "đ": r"\dj{}", "§": r"\S{}", "°": r"\ensuremath{^\circ}"}
"""Characters with a text command."""

ACCENTS = {"\u0307": r"\dot", "\u0308": r"\ddot", "\u0302": r"\hat", "\u0303": r"\tilde"}
"""Combining accents (``q̇`` is ``q`` and U+0307): written as the accent over the letter before them."""


def latex(text) -> str:
    """``text`` as LaTeX source in ASCII: specials escaped, every other character its command.

    Parameters
    ----------
    text : object
        Shown as ``str(text)``.

    Returns
    -------
    str
        ASCII; a character with no command here is decomposed (``NFKD``) and its ASCII part kept, else written
        as ``?`` (nothing the report writes is left so).
    """
    out = []
    chars = list(str(text))
    for k, c in enumerate(chars):
        if c in ACCENTS:
            continue                                   # written with the letter before it
        accent = ACCENTS.get(chars[k + 1]) if k + 1 < len(chars) else None
        if accent:
            base = MATH.get(c, c)
            out.append(rf"\ensuremath{{{accent}{{{base}}}}}")
        elif c in SPECIAL:
            out.append(SPECIAL[c])
        elif c in MATH:
            out.append(rf"\ensuremath{{{MATH[c]}}}")
        elif c in TEXT:
            out.append(TEXT[c])
        elif ord(c) < 128:
            out.append(c)
        else:
            plain = unicodedata.normalize("NFKD", c).encode("ascii", "ignore").decode("ascii")
            out.append(latex(plain) if plain else "?")
    return "".join(out)


def _label(name: str | None) -> str:
    return rf"\label{{{name}}}" if name else ""


def _link(name: str, label: str) -> str:
    return rf"\hyperref[{name}]{{{latex(label)}}}"


WIDE = re.compile(r"note|check|source|peers|error|versions|cpu|finished|cell|multiplications|additions|fastest$")
"""Columns whose cells are sentences: set in a paragraph column that wraps."""


def table(block: Table, number: int) -> str:
    """One table: a ``longtable`` with booktabs rules, its caption and label, numbers right-aligned."""
    if not block.rows:
        return ""
    columns = shown_columns(block.rows, block.columns)
    spec = "".join("r" if c in block.numeric else ("p{4.2cm}" if WIDE.search(c) else "l") for c in columns)
    head = " & ".join(rf"\textbf{{{latex(c)}}}" for c in columns) + r" \\"
    caption = latex(block.caption or f"Table {number}")
    lines = [r"{\footnotesize", r"\setlength{\tabcolsep}{3pt}", rf"\begin{{longtable}}{{{spec}}}",
             rf"\caption{{{caption}}}{_label(block.id)}\\", r"\toprule", head, r"\midrule", r"\endfirsthead",
             r"\toprule", head, r"\midrule", r"\endhead", r"\bottomrule", r"\endfoot"]
    for row in block.rows:
        lines.append(" & ".join(latex(row.get(c, "")) for c in columns) + r" \\")
    lines += [r"\end{longtable}}", ""]
    return "\n".join(lines)


def picture(figure, name: str | None, caption: str) -> str:
    """One figure, ``figures/<name>.png`` at the text's width (at most most of a page high), with its caption."""
    return "\n".join([r"\begin{figure}[htbp]\centering",
                      rf"\includegraphics[width=\linewidth,height=0.78\textheight,keepaspectratio]"
                      rf"{{figures/{figure.name}.png}}",
                      rf"\caption{{{latex(caption)}}}{_label(name)}", r"\end{figure}", ""])


def findings(block: Findings) -> str:
    """The findings as an ``enumerate``: each item its sentence, the tables it rests on, and its figure (placed
    after the list, referred to by number)."""
    items, figures = [], []
    for f in block.findings:
        text = latex(f.text)
        if f.rows:
            text += " Rows: " + ", ".join(_link(a, label) for a, label in f.rows) + "."
        if f.figure is not None:
            name = f"finding-figure-{f.number}"
            text += rf" See Figure~\ref{{{name}}}."
            figures.append(picture(f.figure, name, f"Finding {f.number}: {f.figure.title}"))
        items.append(rf"\item {text}")
    return "\n".join([r"\begin{enumerate}", *items, r"\end{enumerate}", "", *figures])


SECTION = {1: None, 2: "section", 3: "subsection", 4: "subsubsection"}


def body(blocks) -> str:
    """The blocks as LaTeX, without the preamble."""
    parts, tables = [], 0
    for b in blocks:
        if isinstance(b, Heading):
            command = SECTION.get(b.level, "paragraph")
            parts.append(rf"\begin{{center}}\Large\bfseries {latex(b.text)}\end{{center}}" if command is None else
                         rf"\{command}{{{latex(b.text)}}}{_label(b.id)}")
        elif isinstance(b, Text):
            text = latex(b.text)
            parts.append((rf"\textbf{{{text}}}" if b.kind == "strong" else
                          rf"{{\small {text}}}" if b.kind == "muted" else text) + "\n")
        elif isinstance(b, Items):
            parts.append("\n".join([r"\begin{itemize}", *(rf"\item {latex(t)}" for t in b.items),
                                    r"\end{itemize}", ""]))
        elif isinstance(b, Table):
            tables += 1
            parts.append(table(b, tables))
        elif isinstance(b, Picture):
            parts.append(picture(b.figure, b.id, b.figure.title))
        elif isinstance(b, Findings):
            parts.append(findings(b))
        elif isinstance(b, Details):
            parts.append(latex(b.summary) + ".\n\n" + body(b.blocks))
    return "\n".join(parts)


PREAMBLE = r"""\documentclass[10pt]{article}
% eombench's comparison report (eombench report --format tex): a standalone document for pdflatex; the figures
% are in figures/ beside this file.
\usepackage[T1]{fontenc}
\usepackage[a4paper,landscape,margin=1.6cm]{geometry}
\usepackage{booktabs,longtable,graphicx,amsmath,amssymb}
\usepackage[hidelinks]{hyperref}
\setcounter{secnumdepth}{2}
\begin{document}
"""


def document(blocks) -> str:
    """The report's blocks as one standalone LaTeX document (ASCII)."""
    return PREAMBLE + body(blocks) + "\n\\end{document}\n"


__all__ = ["document", "latex", "table"]
