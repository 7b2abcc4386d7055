"""The report as a PDF for papers and comparison reports: ``report.pdf``, written with reportlab (no LaTeX needed).

:func:`write` lays the report's blocks (:mod:`~eombench.reports.render`) out on **A4 landscape** pages, every
page the same size: the findings (numbered, each with its tables as links and its figure), every table with a
numbered caption above it (rules as booktabs draws them, the header repeated where it breaks across pages), every
figure scaled to the page with a numbered caption below it.  The text is set in DejaVu Sans (the font matplotlib
ships, so it is on every machine that draws the figures), which has the handout's symbols (Γ, τ, q̇, ×, ≤).
"""

from __future__ import annotations

import functools
import io
from pathlib import Path
from types import SimpleNamespace
from xml.sax.saxutils import escape

from eombench.reports.render import Details, Findings, Heading, Items, Picture, Table, Text, shown_columns

PAGE = (841.8897637795277, 595.2755905511812)
"""Every page: A4 landscape, 297 mm × 210 mm, in points (reportlab's ``landscape(A4)``)."""

MARGIN = 1.5 * 72 / 2.54                               # 1.5 cm in points
DPI = 200
"""The figures' resolution in the PDF (the HTML's are 110 dpi)."""

FONT, BOLD = "DejaVuSans", "DejaVuSans-Bold"


@functools.cache
def _reportlab() -> SimpleNamespace:
    """reportlab's classes, with DejaVu Sans (regular and bold, from matplotlib's fonts) registered once."""
    # reportlab and matplotlib: 0.36 s of import, only when a PDF is written (not at every start of the CLI)
    import matplotlib
    from reportlab.lib import colors  # with the rest of reportlab: the 0.36 s above
    from reportlab.lib.enums import TA_LEFT  # the 0.36 s above
    from reportlab.lib.styles import ParagraphStyle  # the 0.36 s above
    from reportlab.pdfbase import pdfmetrics  # the 0.36 s above
    from reportlab.pdfbase.ttfonts import TTFont  # the 0.36 s above
    from reportlab.platypus import (  # the 0.36 s above
        Image,
        KeepTogether,
        ListFlowable,
        ListItem,
        Paragraph,
        SimpleDocTemplate,
        Spacer,
        TableStyle,
    )
    from reportlab.platypus import Table as PdfTable  # the 0.36 s above

    folder = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    pdfmetrics.registerFont(TTFont(FONT, str(folder / "DejaVuSans.ttf")))
    pdfmetrics.registerFont(TTFont(BOLD, str(folder / "DejaVuSans-Bold.ttf")))
    pdfmetrics.registerFontFamily(FONT, normal=FONT, bold=BOLD, italic=FONT, boldItalic=BOLD)
    return SimpleNamespace(colors=colors, TA_LEFT=TA_LEFT, ParagraphStyle=ParagraphStyle, Image=Image,
                           KeepTogether=KeepTogether, ListFlowable=ListFlowable, ListItem=ListItem,
                           Paragraph=Paragraph, SimpleDocTemplate=SimpleDocTemplate, Spacer=Spacer,
                           TableStyle=TableStyle, PdfTable=PdfTable)


def _styles() -> dict:
    rl = _reportlab()
    ParagraphStyle, colors, TA_LEFT = rl.ParagraphStyle, rl.colors, rl.TA_LEFT
    base = ParagraphStyle("body", fontName=FONT, fontSize=9, leading=12, alignment=TA_LEFT, spaceAfter=4)
    return {
        "body": base,
        "muted": ParagraphStyle("muted", parent=base, fontSize=8, leading=10.5, textColor=colors.HexColor("#555555")),
        "strong": ParagraphStyle("strong", parent=base, fontName=BOLD),
        "bad": ParagraphStyle("bad", parent=base, textColor=colors.HexColor("#b00020")),
        "warn": ParagraphStyle("warn", parent=base, textColor=colors.HexColor("#8a5a00")),
        "note": ParagraphStyle("note", parent=base, fontSize=8.5),
        "caption": ParagraphStyle("caption", parent=base, fontSize=8.5, leading=11, spaceBefore=2, spaceAfter=10,
                                  textColor=colors.HexColor("#333333")),
        "table caption": ParagraphStyle("table caption", parent=base, fontSize=8.5, leading=11, spaceBefore=4,
                                        spaceAfter=3, keepWithNext=1, textColor=colors.HexColor("#333333")),
        "cell": ParagraphStyle("cell", parent=base, fontSize=6.5, leading=8, spaceAfter=0),
        "head": ParagraphStyle("head", parent=base, fontName=BOLD, fontSize=6.5, leading=8, spaceAfter=0),
        # a heading stays with what follows it (keepWithNext), never the last line of a page
        1: ParagraphStyle("h1", parent=base, keepWithNext=1, fontName=BOLD, fontSize=16, leading=20, spaceAfter=8),
        2: ParagraphStyle("h2", parent=base, keepWithNext=1, fontName=BOLD, fontSize=13, leading=16, spaceBefore=12,
                          spaceAfter=6),
        3: ParagraphStyle("h3", parent=base, keepWithNext=1, fontName=BOLD, fontSize=11, leading=14, spaceBefore=8,
                          spaceAfter=4),
        4: ParagraphStyle("h4", parent=base, keepWithNext=1, fontName=BOLD, fontSize=9.5, leading=12, spaceBefore=6,
                          spaceAfter=3),
    }


def _text(text) -> str:
    return escape(str(text))


def _anchor(name: str | None) -> str:
    return f'<a name="{escape(name)}"/>' if name else ""


class _Numbers:
    """The running numbers of the tables and figures."""

    def __init__(self):
        self.tables = 0
        self.figures = 0


CELL_CHARACTERS = 400
"""At most this much of a cell's text (an error message can run to pages): a row of a table must fit on a page.
The HTML and Markdown reports keep every character."""


def _cell(value) -> str:
    text = str(value)
    return text if len(text) <= CELL_CHARACTERS else text[:CELL_CHARACTERS - 1] + "…"


def _column_widths(rows, columns, width: float) -> list[float]:
    """Widths in proportion to each column's longest cell (header words count), each at least 1.2 cm."""
    longest = []
    for c in columns:
        cells = [len(str(r.get(c, ""))) for r in rows]
        longest.append(min(max([max(len(w) for w in str(c).split()) + 2, *cells]), 60))
    total = sum(longest)
    widths = [max(width * k / total, 1.2 * 72 / 2.54) for k in longest]
    scale = width / sum(widths)
    return [w * scale for w in widths]


def _table(block: Table, styles, numbers: _Numbers, width: float) -> list:
    rl = _reportlab()
    ParagraphStyle, Paragraph, PdfTable, TableStyle, colors = (rl.ParagraphStyle, rl.Paragraph, rl.PdfTable,
                                                                rl.TableStyle, rl.colors)
    if not block.rows:
        return []
    numbers.tables += 1
    columns = shown_columns(block.rows, block.columns)
    right = ParagraphStyle("num", parent=styles["cell"], alignment=2)
    data = [[Paragraph(_text(c), styles["head"]) for c in columns]]
    for row in block.rows:
        data.append([Paragraph(_text(_cell(row.get(c, ""))), right if c in block.numeric else styles["cell"])
                     for c in columns])
    table = PdfTable(data, colWidths=_column_widths(block.rows, columns, width), repeatRows=1, hAlign="LEFT")
    table.setStyle(TableStyle([
        ("LINEABOVE", (0, 0), (-1, 0), 1.0, colors.black),       # booktabs: \toprule
        ("LINEBELOW", (0, 0), (-1, 0), 0.6, colors.black),       # \midrule
        ("LINEBELOW", (0, -1), (-1, -1), 1.0, colors.black),     # \bottomrule
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("TOPPADDING", (0, 0), (-1, -1), 1.5), ("BOTTOMPADDING", (0, 0), (-1, -1), 1.5),
        ("LEFTPADDING", (0, 0), (-1, -1), 2.5), ("RIGHTPADDING", (0, 0), (-1, -1), 2.5),
    ]))
    caption = Paragraph(f"{_anchor(block.id)}<b>Table {numbers.tables}.</b> {_text(block.caption)}",
                        styles["table caption"])
    return [caption, table, rl.Spacer(1, 8)]


def _picture(figure, name: str | None, caption: str, styles, numbers: _Numbers, width: float, height: float):
    rl = _reportlab()
    numbers.figures += 1
    image = rl.Image(io.BytesIO(figure.png))
    scale = min(width / image.imageWidth, height / image.imageHeight, 72 / DPI * 1.6)
    image.drawWidth, image.drawHeight = image.imageWidth * scale, image.imageHeight * scale
    image.hAlign = "LEFT"
    text = f"{_anchor(name)}<b>Figure {numbers.figures}.</b> {_text(caption)}"
    return rl.KeepTogether([image, rl.Paragraph(text, styles["caption"])])


def _flowables(blocks, styles, numbers: _Numbers, width: float, height: float) -> list:
    rl = _reportlab()
    Paragraph, ListFlowable, ListItem = rl.Paragraph, rl.ListFlowable, rl.ListItem
    out = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append(Paragraph(_anchor(b.id) + _text(b.text), styles[min(max(b.level, 1), 4)]))
        elif isinstance(b, Text):
            out.append(Paragraph(_text(b.text), styles.get(b.kind or "body", styles["body"])))
        elif isinstance(b, Items):
            style = styles.get(b.kind or "body", styles["body"])
            out.append(ListFlowable([ListItem(Paragraph(_text(t), style), leftIndent=12) for t in b.items],
                                    bulletType="bullet", start="•", leftIndent=12, bulletFontName=FONT))
        elif isinstance(b, Table):
            out += _table(b, styles, numbers, width)
        elif isinstance(b, Picture):
            out.append(_picture(b.figure, b.id, b.figure.title, styles, numbers, width, height))
        elif isinstance(b, Findings):
            for f in b.findings:
                rows = ", ".join(f'<a href="#{escape(a)}" color="#1a4f9c">{_text(label)}</a>' for a, label in f.rows)
                text = f"<b>{f.number}.</b> {_text(f.text)}" + (f" <i>Rows:</i> {rows}." if rows else "")
                out.append(Paragraph(text, styles["body"]))
                if f.figure is not None:
                    out.append(_picture(f.figure, f"finding-figure-{f.number}", f"Finding {f.number}: "
                                        f"{f.figure.title}", styles, numbers, width, height * 0.6))
        elif isinstance(b, Details):
            out.append(Paragraph(_text(b.summary) + ".", styles["muted"]))
            out += _flowables(b.blocks, styles, numbers, width, height)
    return out


def write(blocks, path: str | Path, title: str = "eombench comparison report") -> Path:
    """Write ``blocks`` (their figures drawn to PNG) as a PDF of A4 landscape pages at ``path``.

    Parameters
    ----------
    blocks : list
        The report's blocks (:mod:`~eombench.reports.render`).
    path : str or Path
        The file to write.
    title : str
        The document's title (its metadata).

    Returns
    -------
    Path
    """
    rl = _reportlab()
    path = Path(path)
    doc = rl.SimpleDocTemplate(str(path), pagesize=PAGE, leftMargin=MARGIN, rightMargin=MARGIN, topMargin=MARGIN,
                            bottomMargin=MARGIN, title=title, author="eombench")
    styles = _styles()
    story = _flowables(blocks, styles, _Numbers(), doc.width, doc.height * 0.8)

    def number_page(canvas, document):
        canvas.saveState()
        canvas.setFont(FONT, 7)
        canvas.drawRightString(PAGE[0] - MARGIN, MARGIN / 2, f"eombench report · page {document.page}")
        canvas.restoreState()

    doc.build(story, onFirstPage=number_page, onLaterPages=number_page)
    return path


__all__ = ["DPI", "PAGE", "write"]
