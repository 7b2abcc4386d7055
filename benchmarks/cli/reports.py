"""Verbs of the reports: ``report`` (and, with the teaching demonstration, ``explain`` and ``demo``)."""

from __future__ import annotations

from typing import Annotated

import typer

from eombench.benchmarks.cli.common import make_folder, method_list, stdout_console, writable_folder
from eombench.benchmarks.results.load import results_to_report
from eombench.errors import InputError
from eombench.methods.registry import UnknownMethodError, get_method
from eombench.reports import demo, explain
from eombench.reports.site import FORMATS, write_report
from eombench.robots.catalogue import get_robot, robot_file, robot_names
from eombench.robots.model import ModelError
from eombench.robots.parametric import MAX_DOF


def _formats(text: str) -> list[str]:
    chosen = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in chosen if t not in FORMATS]
    if not chosen or unknown:
        raise InputError(f"--format {text!r}: give some of {', '.join(FORMATS)}, separated by commas")
    return chosen


def report_command(
    stores: Annotated[list[str] | None, typer.Argument(metavar="[STORE]...", show_default=False,
                                                       help="Result folders (or their results.jsonl or "
                                                            "evaluation.jsonl); default: results")] = None,
    out: Annotated[str, typer.Option("--out", metavar="DIR", help="Folder for the report.")] = "report",
    formats: Annotated[str, typer.Option("--format", metavar="LIST",
                                         help="Some of html, md, tex, pdf: index.html, report.md (with figures/), "
                                              "report.tex (booktabs tables, the findings itemized; a standalone "
                                              "document), report.pdf (A4 landscape).")] = "html,md",
) -> None:
    """Write a comparison report of benchmark stores, opening with its findings: a static site (index.html, opens
    from disk), Markdown, LaTeX and PDF for papers.

    The findings are computed from the rows, each with its figure and the tables it rests on. Several stores are
    merged; the newest row of each cell is shown and the older ones are listed. A line of a store that is not
    valid JSON is reported and skipped.
    """

    chosen = _formats(formats)
    folder = writable_folder(out)
    stores = list(dict.fromkeys(stores or ["results"]))
    frame = results_to_report(stores)
    for problem in frame.attrs.get("problems", []):
        typer.echo(f"eombench: warning: {problem}", err=True)
    make_folder(folder)
    written = write_report(frame, folder, chosen)
    console = stdout_console()
    for kind, path in written.items():
        console.print(f"{kind}: {path}")


def _teaching_robot(spec: str):
    """A robot for explain/demo: any robot with at most 3 DoF (made parametric)."""

    try:
        robot = get_robot(spec)
    except ModelError as error:
        raise InputError(str(error)) from None
    if robot.dof > MAX_DOF:
        small = [n for n in robot_names() if get_robot(n).dof <= MAX_DOF]
        raise InputError(f"robot '{spec}' has {robot.dof} DoF; explain and demo show derivations of robots with "
                               f"at most {MAX_DOF} DoF: {', '.join(small)}, chain:1, chain:2, chain:3")
    return robot


def _method(name: str) -> str:
    try:
        get_method(name)
    except UnknownMethodError as error:
        raise InputError(str(error)) from None
    return name


def explain_command(
    robot: Annotated[str, typer.Argument(metavar="ROBOT", help="A robot with at most 3 DoF (e.g. planar_2r).")],
    method: Annotated[str, typer.Option("--method", "-m", help="The derivation method (see 'eombench methods').")],
    output_format: Annotated[str, typer.Option("--format", help="text, md, html or latex.")] = "text",
) -> None:
    """Show a method's derivation step by step, in the handout's order, symbols and equation numbers.

    The robot is made parametric (m_1, c_1x, I_1zz, p_1x, ... with its numbers as defaults) and every quantity is
    simplified. Ends in the form (10.9): a, Γ, Q.
    """

    if output_format not in explain.FORMATS:
        raise InputError(f"--format '{output_format}' is not one of {', '.join(explain.FORMATS)}")
    model = _teaching_robot(robot)
    typer.echo(explain.render(explain.derive(model, _method(method)), output_format))


def demo_command(
    robot: Annotated[str, typer.Option("--robot", metavar="ROBOT", help="A robot with at most 3 DoF.")] = "planar_2r",
    out: Annotated[str, typer.Option("--out", metavar="DIR", help="Folder for demo.html, demo.md, demo.tex, "
                                                                  "demo.ipynb.")]
    = "demo",
    methods: Annotated[str | None, typer.Option(
        "--methods", metavar="LIST", show_default=False,
        help="Comma-separated methods (default: those with a place in the handout's order, in it).")] = None,
) -> None:
    """The teaching demonstration: the methods' own quantities side by side, one form (10.9).

    Derives ROBOT with each method (by default the handout's: general laws, d'Alembert, Lagrange, Newton–Euler,
    and any installed method that declares its place), checks that they reduce to the same (10.9) (symbolically,
    and exactly with
    'verify'), compares it with Pinocchio, MuJoCo and PyBullet at a sample state, writes DIR/demo.html (MathML),
    DIR/demo.md, DIR/demo.tex and DIR/demo.ipynb (the same derivation made live through eombench's Python API, for
    Jupyter; needs the notebook extra), and prints a short summary. Exit 1 if a check fails.
    """

    model = _teaching_robot(robot)
    chosen = method_list(methods, demo.default_methods())
    if len(chosen) < 2:
        raise InputError(f"--methods {methods!r}: the page sets methods side by side; give at least two, e.g. "
                         "kane,newton_euler")
    folder = writable_folder(out)
    make_folder(folder)                      # the last check, before the derivations
    result = demo.build(model, chosen)
    written = demo.write_demo(result, folder)
    file = robot_file(robot)                 # the notebook runs in DIR: a robot file by its absolute path
    try:
        written["notebook"] = demo.write_notebook(str(file) if file else robot, model.name, chosen,
                                                  {m: get_method(m).title for m in chosen}, bool(model.constraints),
                                                  folder)
    except demo.NotebookUnavailable as error:
        typer.echo(f"eombench: warning: {error}", err=True)
    typer.echo(demo.summary_text(result))
    typer.echo("")
    for kind, path in written.items():
        typer.echo(f"{kind}: {path}")
    if not result.ok:
        raise typer.Exit(1)
