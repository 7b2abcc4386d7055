"""The verbs about robots: ``robots`` (the catalogue) and ``references`` (the engines on one model)."""

from __future__ import annotations

import math
from typing import Annotated

import click
import typer
from rich.markup import escape
from rich.table import Table

from eombench import notation
from eombench.benchmarks.cli.common import (
    JsonOption,
    check_seed,
    check_states,
    check_states_fit,
    load_robot,
    print_json,
    stdout_console,
)
from eombench.benchmarks.engines import EngineUnavailable, engines_for
from eombench.benchmarks.harness.references import DEFAULT_ENGINES, QUANTITIES, cross_check, disagreements
from eombench.benchmarks.harness.states import bytes_held_per_state
from eombench.errors import InputError
from eombench.robots.catalogue import list_robots, robot_files_header, short_name


def robots_command(json_output: JsonOption = False) -> None:
    """List the robots of the catalogue.

    Shows, for every robot, its name, coordinates (DoF of its tree), mobility (DoF of the mechanism: fewer for
    closed chains and coupled joints, form (10.40)), joint types (R revolute, P prismatic) and source, then the
    families of robots with a parameter (chain:N). With --json: {"robots": [...], "families": [...]}; every
    robot has an integer "dof" and "mobility", a family has "dof": null, "family": true and its "parameters".
    """

    catalogue = list_robots()
    if json_output:
        print_json(catalogue)
        return
    console = stdout_console()
    # a source (a citation and a file path) beside four columns needs a wide console; in a narrow one (a pipe is 80
    # columns) its column would be ~24 wide and fold the paths inside their words, so the sources follow the table
    sources_in_table = console.width >= SOURCES_IN_TABLE_WIDTH
    table = Table(title="Robot catalogue", title_justify="left", caption_justify="left",
                  caption="* parametric: symbolic masses and lengths, with default values for the engines\n"
                          "DoF: coordinates of the tree; mobility: fewer where constraints tie them (closed chains, "
                          "coupled joints)\n"
                          "free: a floating base, its free joint's six coordinates (x y z yaw pitch roll) first; "
                          "any robot followed by '+floating' is set free\n"
                          "families: the number of joints is a parameter of the spec")
    table.add_column("name", style="bold", no_wrap=True)
    table.add_column("DoF", justify="right", no_wrap=True)
    table.add_column("mobility", justify="right", no_wrap=True)
    table.add_column("joints", no_wrap=True)
    if sources_in_table:
        table.add_column("source", overflow="fold")
    sources = []
    for robot in catalogue["robots"]:
        name = robot["name"] + (" *" if robot.get("parametric") else "")
        cells = (name, robot.get("dof", "-"), robot.get("mobility", robot.get("dof", "-")),
                 _joints(robot.get("joint_types", ""), robot.get("base") == "floating"))
        sources.append((robot["name"], robot.get("source", "")))
        table.add_row(*(escape(str(cell)) for cell in cells + ((sources[-1][1],) if sources_in_table else ())))
    families = catalogue.get("families", [])
    if families:
        table.add_section()
        for family in families:
            cells = (family["name"], "N", "N", family.get("joint_types", ""))
            sources.append((family["name"], family.get("source", "")))
            table.add_row(*(escape(str(cell)) for cell in cells + ((sources[-1][1],) if sources_in_table else ())),
                          style="italic")
    console.print(table)
    if not sources_in_table:
        grid = Table.grid(padding=(0, 2))
        grid.add_column(style="bold", no_wrap=True)
        grid.add_column(overflow="fold")              # wrapped at spaces; a word folds only if longer than a line
        for name, source in sources:
            grid.add_row(escape(name), escape(source))
        console.print("sources:")
        console.print(grid)


SOURCES_IN_TABLE_WIDTH = 120
"""The console width from which ``eombench robots`` shows each robot's source in its table (below it, after it)."""


RobotArgument = Annotated[str, typer.Argument(
    metavar="ROBOT", show_default=False,
    help="A catalogue name (see 'eombench robots'), chain:N or chain:N:SEED for a random N-link chain, "
         "or the path of a .urdf, .yaml or .toml model file.")]


def references_command(
    robot: RobotArgument,
    states: Annotated[int, typer.Option("--states", metavar="N",
                                        help="Number of seeded random states (q, q') to compare at.")] = 20,
    seed: Annotated[int, typer.Option("--seed", metavar="S", help="Seed of the random states.")] = 0,
    tol: Annotated[float, typer.Option("--tol", metavar="TOL",
                                       help="Largest relative difference (infinity norm, relative to the larger "
                                            "of the two results) two engines may have and still agree.")] = 1e-9,
    json_output: JsonOption = False,
) -> None:
    """Check that the reference engines agree on a robot.

    Evaluates Pinocchio, MuJoCo, PyBullet and Drake on ROBOT at N seeded random states and reports, for each
    pair of engines, the largest relative difference in the mass matrix M, the velocity term C q' and the gravity
    term g. An engine that cannot take ROBOT (PyBullet past 128 coordinates, Pinocchio past the memory its data
    needs, Drake when it is not installed) is left out and the report says why; fewer than two left is exit 2.
    Exits with 1 (naming the pair and the term) if a pair differs by more than TOL.
    """
    check_states(states)
    check_seed(seed)
    if not (math.isfinite(tol) and tol >= 0):
        raise InputError(f"--tol must be a finite non-negative number, got {tol}")
    model = load_robot(robot)  # before the engine libraries are imported: a bad ROBOT fails fast

    taking, _ = engines_for(model, DEFAULT_ENGINES)
    check_states_fit(states, bytes_held_per_state(model.dof, engine_results=len(taking)), robot)

    try:
        report = cross_check(model, states=states, seed=seed, tol=tol)
    except EngineUnavailable as error:
        raise InputError(str(error)) from error
    problems = disagreements(report)
    if json_output:
        print_json(report)
        for problem in problems:
            click.echo(f"eombench: {problem}", err=True)
    else:
        _print_references(report, problems, robot)
    if problems:
        raise typer.Exit(1)


def _print_constrained_references(console, c: dict) -> None:
    """The engines' q̈ and λ of (10.40) side by side at the first consistent state, and the pairs."""
    state = c["states"][0]
    names = list(state["engines"])
    table = Table(title=f"Constrained dynamics (10.40) at consistent state 0 (mobility {c['mobility']})",
                  title_justify="left")
    table.add_column("")
    for name in names:
        table.add_column(name, justify="right")
    for k in range(len(state["q"])):
        table.add_row(notation.label("q̈", (k,)), *(f"{state['engines'][name]['qdd'][k]:.10g}" for name in names))
    for k, label in enumerate(c["rows"]):
        table.add_row(f"λ {escape(label)}", *(f"{state['engines'][name]['lam'][k]:.10g}" for name in names))
    console.print(table)
    for pair in c["pairs"]:
        console.print(f"{pair['a']} / {pair['b']}: q'' {pair['max_rel_qdd']:.1e}, λ {pair['max_rel_lam']:.1e} over "
                      f"{len(c['states'])} consistent states (tol {pair['tol']:g}) — "
                      + ("[green]agree[/green]" if pair["ok"] else "[red]DISAGREE[/red]"))
    for name, how in c["how"].items():
        console.print(f"  {name}: {escape(how)}")
    for name, why in c["unsupported"].items():
        console.print(f"  {name}: not applicable ({escape(why)})")


def _joints(joint_types: str, floating: bool, longest: int = 12) -> str:
    """Joint types as written (``RRPRRR``), or in runs (``3P 33R``) where they are longer than ``longest``; a
    floating robot's free joint (its first six) as ``free``."""
    if floating:
        rest = joint_types[6:]
        return "free" + (f" + {_joints(rest, False, longest)}" if rest else "")
    if len(joint_types) <= longest:
        return joint_types
    runs = [[joint_types[0], 0]]
    for kind in joint_types:
        if kind == runs[-1][0]:
            runs[-1][1] += 1
        else:
            runs.append([kind, 1])
    return " ".join(f"{count}{kind}" for kind, count in runs)


def _print_references(report: dict, problems: list[str], spec: str) -> None:
    tol = report["tol"]
    console = stdout_console()
    for line in robot_files_header([spec], {spec: short_name(spec)}):
        console.print(escape(line))
    table = Table(title=f"Reference engines on {escape(short_name(spec))} ({report['dof']} DoF)",
                  caption=f"largest relative difference over {report['states']} random states (seed {report['seed']})",
                  title_justify="left", caption_justify="left")
    table.add_column("engines")
    for label in QUANTITIES.values():
        table.add_column(label, justify="right")
    table.add_column("verdict")
    for pair in report["pairs"]:
        cells = []
        for quantity in QUANTITIES:
            value = pair[f"max_rel_{quantity}"]
            cells.append(f"{value:.1e}" if value <= tol else f"[red]{value:.1e}[/red]")
        verdict = "[green]agree[/green]" if pair["ok"] else "[red]DISAGREE[/red]"
        table.add_row(f"{pair['a']} / {pair['b']}", *cells, verdict)
    console.print(table)
    if report["base"]:
        console.print(escape(report["base"]))
    console.print("versions: " + ", ".join(f"{engine['name']} {engine['version']}" for engine in report["engines"]))
    for name, why in report.get("skipped", {}).items():
        console.print(f"{name}: left out ({escape(why)})")
    if report.get("constrained"):
        _print_constrained_references(console, report["constrained"])
    if problems:
        for problem in problems:
            console.print(f"[red]{escape(problem)}[/red]")
    else:
        console.print(f"all engine pairs agree within tol {tol:g}")
