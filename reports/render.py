"""What every page of the report renders the same way: the report as a list of blocks (headings, text, tables,
figures, the findings), and numbers, tables and figures in HTML and Markdown; shared by the comparison report
(:mod:`.site`), its evaluation section (:mod:`.evaluation`) and the papers' formats (:mod:`.tex`, :mod:`.pdf`).

The report is built once as blocks (:class:`Heading`, :class:`Text`, :class:`Items`, :class:`Table`,
:class:`Picture`, :class:`Findings`, :class:`Details`) and each format walks the same list: what a reader is told
is the same in every format, and a block has one id (:func:`anchor`) that every format can link to.
"""

from __future__ import annotations

import base64
import html
import math
import re
from dataclasses import dataclass, field


@dataclass
class Figure:
    """A matplotlib figure of the report: ``name`` (its file in ``figures/``), ``title`` (its caption), the
    figure, and its PNG once drawn."""

    name: str
    title: str
    figure: object
    png: bytes = b""


@dataclass
class Heading:
    level: int                                   # 1: the title, 2: a section, 3: a subsection, 4: below it
    text: str
    id: str | None = None


@dataclass
class Text:
    text: str
    kind: str = ""                               # "", "muted", "strong", "warn", "bad"


@dataclass
class Items:
    items: list[str]
    kind: str = ""


@dataclass
class Table:
    rows: list[dict]
    columns: tuple | list | None = None
    numeric: frozenset | set | tuple = ()
    id: str | None = None
    caption: str = ""                            # for the papers (tex, pdf): what the table holds


@dataclass
class Picture:
    figure: Figure
    id: str | None = None


@dataclass
class Findings:
    findings: list                               # of :class:`~eombench.reports.findings.Finding`


@dataclass
class Details:
    summary: str
    blocks: list = field(default_factory=list)


def figures_of(blocks) -> list[Figure]:
    """Every figure of ``blocks`` in the order a reader meets them (those of the findings first where they
    stand first), each once."""
    out: dict[int, Figure] = {}
    for block in blocks:
        if isinstance(block, Picture):
            out.setdefault(id(block.figure), block.figure)
        elif isinstance(block, Findings):
            for f in block.findings:
                if f.figure is not None:
                    out.setdefault(id(f.figure), f.figure)
        elif isinstance(block, Details):
            for f in figures_of(block.blocks):
                out.setdefault(id(f), f)
    return list(out.values())


def fmt(value, spec=".3g") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    return format(value, spec) if isinstance(value, (int, float)) else str(value)


def anchor(*parts) -> str:
    """The id of a table or section of the report, the same in every format: ``anchor("planar_2r", "mhg")`` is
    ``planar_2r-mhg``, ``anchor("chain:3", "tau")`` is ``chain_3-tau`` (letters, digits and ``_`` of each part,
    joined by ``-``).  The findings name the rows they rest on by it (:mod:`.findings`)."""
    return "-".join(re.sub(r"[^A-Za-z0-9_]+", "_", str(p)).strip("_") for p in parts if p not in (None, ""))


def shown_columns(rows: list[dict], columns=None) -> list[str]:
    """The columns of ``rows`` to show: ``columns`` (default: the first row's, less those starting with ``_``) less
    any whose cell is empty or ``–`` (not measured) in every row: a "note" column with no note."""
    columns = list(columns or [c for c in rows[0] if not c.startswith("_")])
    return [c for c in columns if any(str(r.get(c, "")).strip() not in ("", "–") for r in rows)]


NOWRAP = {"check", "status", "equivalent"}
"""Columns whose cells must not break inside a value (``ok (0.00617 s)``)."""


def html_table(rows: list[dict], columns=None, numeric=(), table_id: str | None = None) -> str:
    if not rows:
        return "<p class='muted'>none</p>"
    columns = shown_columns(rows, columns)
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = []
    for r in rows:
        cells = []
        for c in columns:
            value = str(r.get(c, ""))
            klass = "num" if c in numeric else ("note" if c == "note" else "")
            if c in ("status", "equivalent"):
                klass = "ok" if value in ("ok", "yes") else ("bad" if value in ("NO",) or "error" in value
                                                             else ("warn" if value not in ("–", "") else ""))
            if c in NOWRAP:
                klass += " nowrap"
            cells.append(f"<td class='{klass.strip()}'>{html.escape(value)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    ident = f" id='{html.escape(table_id)}'" if table_id else ""
    return f"<table{ident}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def html_figure(f: Figure) -> str:
    data = base64.b64encode(f.png).decode("ascii")
    return f"<img alt='{html.escape(f.title)}' src='data:image/png;base64,{data}'>"


def md_table(rows: list[dict], columns=None) -> str:
    if not rows:
        return "_none_\n"
    columns = shown_columns(rows, columns)
    clean = lambda v: str(v).replace("|", "\\|").replace("\n", " ")  # noqa: E731
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(clean(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def md_anchor(name: str) -> str:
    """An anchor a Markdown link can jump to (``[rows](#planar_2r-mhg)``): an empty HTML element with the id, which
    GitHub's and most renderers keep."""
    return f'<a id="{name}"></a>\n\n'


# ---------------------------------------------------------------------------
# The blocks as HTML and as Markdown
# ---------------------------------------------------------------------------

def _html_finding(f) -> str:
    rows = ", ".join(f"<a href='#{html.escape(a)}'>{html.escape(label)}</a>" for a, label in f.rows)
    parts = [f"<li id='finding-{f.number}'><p>{html.escape(f.text)}</p>"]
    if rows:
        parts.append(f"<p class='rows'>Rows: {rows}</p>")
    if f.figure is not None:
        parts.append(f"<figure>{html_figure(f.figure)}<figcaption>Figure for finding {f.number}: "
                     f"{html.escape(f.figure.title)}</figcaption></figure>")
    return "".join(parts) + "</li>"


def to_html(blocks) -> str:
    """The blocks as the body of an HTML page (figures as PNG data, so the page is one file)."""
    parts = []
    for b in blocks:
        if isinstance(b, Heading):
            ident = f" id='{html.escape(b.id)}'" if b.id else ""
            parts.append(f"<h{b.level}{ident}>{html.escape(b.text)}</h{b.level}>")
        elif isinstance(b, Text):
            text = html.escape(b.text)
            parts.append(f"<p><strong>{text}</strong></p>" if b.kind == "strong" else
                         f"<p class='{b.kind}'>{text}</p>" if b.kind else f"<p>{text}</p>")
        elif isinstance(b, Items):
            klass = f" class='{b.kind}'" if b.kind else ""
            parts.append("<ul>" + "".join(f"<li{klass}>{html.escape(t)}</li>" for t in b.items) + "</ul>")
        elif isinstance(b, Table):
            parts.append(html_table(b.rows, b.columns, b.numeric, b.id))
        elif isinstance(b, Picture):
            ident = f" id='{html.escape(b.id)}'" if b.id else ""
            parts.append(f"<figure{ident}>{html_figure(b.figure)}<figcaption>{html.escape(b.figure.title)}"
                         "</figcaption></figure>")
        elif isinstance(b, Findings):
            parts.append("<ol class='findings'>" + "".join(_html_finding(f) for f in b.findings) + "</ol>")
        elif isinstance(b, Details):
            parts.append(f"<details><summary>{html.escape(b.summary)}</summary>{to_html(b.blocks)}</details>")
    return "\n".join(parts)


def _md_finding(f) -> str:
    text = f"{f.number}. {f.text}"
    if f.rows:
        text += " Rows: " + ", ".join(f"[{label}](#{a})" for a, label in f.rows) + "."
    if f.figure is not None:
        text += f"\n\n   ![Figure for finding {f.number}: {f.figure.title}](figures/{f.figure.name}.png)"
    return text + "\n"


def to_markdown(blocks) -> str:
    """The blocks as Markdown; figures are ``figures/<name>.png`` beside the file."""
    parts = []
    for b in blocks:
        if isinstance(b, Heading):
            parts.append((md_anchor(b.id) if b.id else "") + "#" * b.level + " " + b.text + "\n")
        elif isinstance(b, Text):
            parts.append((f"**{b.text}**" if b.kind == "strong" else b.text) + "\n")
        elif isinstance(b, Items):
            parts.append("".join(f"- {t}\n" for t in b.items))
        elif isinstance(b, Table):
            parts.append((md_anchor(b.id) if b.id else "") + md_table(b.rows, b.columns))
        elif isinstance(b, Picture):
            parts.append((md_anchor(b.id) if b.id else "") + f"![{b.figure.title}](figures/{b.figure.name}.png)\n")
        elif isinstance(b, Findings):
            parts.append("\n".join(_md_finding(f) for f in b.findings))
        elif isinstance(b, Details):
            parts.append(f"{b.summary}:\n\n" + to_markdown(b.blocks))
    return "\n".join(parts)


__all__ = ["NOWRAP", "Details", "Figure", "Findings", "Heading", "Items", "Picture", "Table", "Text", "anchor",
           "figures_of", "fmt", "html_figure", "html_table", "md_anchor", "md_table", "shown_columns", "to_html",
           "to_markdown"]
