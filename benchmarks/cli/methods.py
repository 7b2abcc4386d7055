"""Verbs about the derivation methods: ``methods``, ``derive``, ``verify``."""

from __future__ import annotations

import math
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from eombench.benchmarks.cli.common import (
    JsonOption,
    check_seed,
    check_states,
    check_states_fit,
    load_robot,
    method_list,
    print_json,
    stdout_console,
)
from eombench.benchmarks.engines import CELL_ENGINES
from eombench.benchmarks.harness.canonical import canonical_form, render
from eombench.benchmarks.harness.states import bytes_held_per_state
from eombench.benchmarks.harness.verify import failures, verify
from eombench.benchmarks.peers import PEERS
from eombench.benchmarks.results.schema import TARGETS, TERMS
from eombench.errors import InputError
from eombench.methods.algebra import Backend, BackendLimitation
from eombench.methods.backends import BACKENDS
from eombench.methods.registry import UnknownMethodError, get_method, method_entries, method_names
from eombench.robots.catalogue import robot_file, robot_files_header, short_name

# ---------------------------------------------------------------------------
# eombench methods
# ---------------------------------------------------------------------------


def peer_entries() -> list[dict]:
    """The peers as `eombench methods` lists them: name, title, backends, terms, installed or why not (found without
    importing the tools: :meth:`~eombench.benchmarks.peers.base.Peer.not_installed`)."""

    rows = []
    for name, cls in PEERS.items():
        reason = cls.not_installed()
        rows.append({"name": name, "title": cls.title, "kind": "peer", "backends": list(cls.backends),
                     "targets": [t for t in TARGETS if t in cls.routes],
                     "terms": "; ".join(f"{t}: {TERMS[t]}" for t in TARGETS if t in cls.routes),
                     "routes": dict(cls.routes), "default": cls.default, "available": reason is None,
                     "error": reason})
    return rows


def methods_command(json_output: JsonOption = False) -> None:
    """List the derivation methods and the peers: name, title, the backends each runs on, the handout's equations
    or the peer's terms, available or not (and why).

    A peer is "installed" when its tool's package is found; the tool itself is imported only when a cell runs it
    (a tool that then fails to import is a row 'unavailable' with the reason).
    """
    rows = [{**e.describe(), "kind": "method"} for e in method_entries()]
    peers = peer_entries()
    if json_output:
        print_json(rows + peers)
        return
    table = Table(title="Derivation methods (each forms (10.9) its own way)")
    for column in ("name", "title", "equations", "backends", "available"):
        table.add_column(column)
    for r in rows:
        table.add_row(r["name"], r["title"], ", ".join(r["equations"]), ", ".join(r["backends"]),
                      "yes" if r["available"] else f"no: {r['error']}")
    stdout_console().print(table)
    table = Table(title="Peers (the tools in use today, each by its experts' route; their results go through the "
                        "same check)", caption="*: a common route that is a trap, run only when named in --methods; "
                                               "installed: the tool's package is found (imported when a cell runs it)")
    for column in ("name", "title", "backend", "targets: the tool's calls", "installed"):
        table.add_column(column)
    for r in peers:
        table.add_row(r["name"] + ("" if r["default"] else " *"), r["title"], ", ".join(r["backends"]),
                      "\n".join(f"{t}: {call}" for t, call in r["routes"].items()),
                      "yes" if r["available"] else f"[yellow]no[/yellow]: {r['error']}")
    stdout_console().print(table)


# ---------------------------------------------------------------------------
# eombench derive
# ---------------------------------------------------------------------------


def derive_command(
    robot: Annotated[str, typer.Argument(help="Catalogue name, chain:N[:SEED], or a .urdf/.yaml/.toml file.")],
    method: Annotated[str, typer.Option("--method", "-m", help="The derivation method (see `eombench methods`).")],
    output_format: Annotated[str, typer.Option("--format", help="text, latex or json.")] = "text",
    simplify: Annotated[bool, typer.Option("--simplify/--no-simplify",
                                           help="Simplify the entries (default: on for robots up to 3 DoF, "
                                                "on sympy).")] = None,
    backend: Annotated[str, typer.Option("--backend", help="Symbolic backend: sympy, symengine or casadi.")]
    = "sympy",
) -> None:
    """Print the form (10.9) a method formed: a, the non-zero Christoffel symbols Γ, and Q.

    Entries are numbered from 1, as in the handout: a_αγ, Γ_αβ,γ (symmetrized in α, β; an entry with α ≠ β is
    printed under both its names, Γ_12,1 = Γ_21,1, so that summing the printed entries gives the terms of (10.9)),
    Q_γ. JSON: the same labels (each Γ under both names) and "index_base": 1.
    """

    if output_format not in ("text", "latex", "json"):
        raise InputError(f"--format '{output_format}' is not one of text, latex, json")
    try:
        chosen = get_method(method)
    except UnknownMethodError as error:
        raise InputError(str(error)) from None

    if backend not in BACKENDS:
        raise InputError(f"--backend '{backend}' is not known; known: {', '.join(BACKENDS)}")
    if simplify and BACKENDS[backend].simplify is Backend.simplify:      # refused before the formation
        raise InputError(f"--simplify: the {backend} backend cannot simplify expressions exactly; "
                               "use --no-simplify or --backend sympy")
    model = load_robot(robot)
    formed = chosen.form(model, backend)
    if simplify is None:
        simplify = model.dof <= 3 and backend == "sympy"
    try:
        form = canonical_form(formed, simplify=simplify)
    except BackendLimitation as error:
        raise InputError(f"--simplify: {error}; use --no-simplify or --backend sympy") from None
    file = robot_file(robot)
    title = f"{chosen.title} on {short_name(robot)}" + (f" ({file})" if file else "")    # the path once, in the header
    typer.echo(render(form, output_format, title=title))


# ---------------------------------------------------------------------------
# eombench verify
# ---------------------------------------------------------------------------


def verify_command(
    robot: Annotated[str, typer.Argument(help="Catalogue name, chain:N[:SEED], or a .urdf/.yaml/.toml file.")],
    methods: Annotated[str | None, typer.Option("--methods", show_default=False,
                                                help="Comma-separated methods (default: all available).")] = None,
    states: Annotated[int, typer.Option("--states", help="Random states for the engine comparison.")] = 10,
    exact_states: Annotated[int, typer.Option("--exact-states", help="Exact rational states for the "
                                                                     "method-vs-method checks.")] = 2,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random states.")] = 0,
    tol: Annotated[float, typer.Option("--tol", help="Relative tolerance against the engines.")] = 1e-9,
    timeout: Annotated[float, typer.Option("--timeout", help="Time limit per method, in seconds.")] = 300.0,
    json_output: JsonOption = False,
) -> None:
    """Check that every method reduces to form (10.9), that they agree, and agree with the engines.

    For each method: the structure of (10.9) (affine in q'', no q'-linear or q'q'' terms, quadratic in q'),
    a symmetric and positive definite, Γ the Christoffel symbols of a (8.20), M' − 2C skew-symmetric, its own
    a, Γ, Q equal to the reduction.  Methods are compared exactly at rational states; each method with
    Pinocchio, MuJoCo and PyBullet in double precision.  Exit 0 only if everything holds, 1 otherwise.
    """

    check_states(states)
    check_states(exact_states, "--exact-states")
    check_seed(seed)
    if not (math.isfinite(tol) and tol > 0):
        raise InputError(f"--tol must be a finite positive number, got {tol:g}")
    if not (math.isfinite(timeout) and timeout > 0):
        raise InputError(f"--timeout must be a finite positive number of seconds, got {timeout:g}")
    names = method_list(methods, method_names())
    model = load_robot(robot)

    check_states_fit(states, bytes_held_per_state(model.dof, copies=2, engine_results=len(CELL_ENGINES),
                                                  canonicals=len(names)), robot)
    console = stdout_console()
    if json_output:
        report = verify(model, names, states=states, exact_states=exact_states, seed=seed, tol=tol, timeout=timeout)
        print_json(report)
    else:
        name = short_name(robot)
        for line in robot_files_header([robot], {robot: name}):
            console.print(escape(line))
        with console.status("") as status:
            report = verify(model, names, states=states, exact_states=exact_states, seed=seed, tol=tol,
                            timeout=timeout, progress=lambda text: status.update(f"{name}: {text}"))
        _print_verify(report, name)
    problems = failures(report)
    if problems:
        for p in problems:
            typer.echo(p, err=True)
        raise typer.Exit(1)


def _print_verify(report: dict, name: str) -> None:
    console = stdout_console()
    t = Table(title=f"Methods on {escape(name)} ({report['dof']} DoF, sympy)")
    for column in ("method", "status", "form (s)", "checks"):
        t.add_column(column)
    for m in report["methods"]:
        mine = [c for c in report["identities"] if c["method"] == m["name"]]
        passed = sum(c["ok"] for c in mine)
        t.add_row(m["name"], m["status"], f"{m['formation_s']:.2f}" if m["status"] == "ok" else "-",
                  f"{passed}/{len(mine)} pass")
    console.print(t)
    if report["base"]:
        console.print(escape(report["base"]))
    if report["pairs"]:
        t = Table(title=f"Agreement between methods (exact, {report['exact_states']} rational states)")
        for column in ("a", "b", "a, Γ, Q"):
            t.add_column(column)
        for p in report["pairs"]:
            t.add_row(p["a"], p["b"], "identical" if p["equal"] else f"differ ({p['max_rel_error']:.2g})")
        console.print(t)
    if report["engines"]:
        friction = report.get("friction")
        t = Table(title=f"Agreement with the engines ({report['states']} states, largest relative difference)")
        columns = ("method", "engine", "M", "C q'", "g", "C") + (("D",) if friction else ()) + ("verdict",)
        for column in columns:
            t.add_column(column, justify="right" if column in ("M", "C q'", "g", "C", "D") else "left")
        for e in report["engines"]:
            r = e["max_rel"]
            t.add_row(e["method"], e["engine"], f"{r['M']:.1e}", f"{r['h']:.1e}", f"{r['g']:.1e}",
                      f"{r['C']:.1e}" if "C" in r else "-", *((f"{r['D']:.1e}" if "D" in r else "-",) if friction
                                                              else ()), "agree" if e["ok"] else "DISAGREE")
        console.print(t)
        if report.get("armature"):
            console.print("armature: the rotors' I_a on the diagonal of a (10.8), compared in M")
        for engine, note in (friction or {}).items():
            compared = " + ".join(note["compared"]) or "nothing"
            left = (f"; left out: {' + '.join(note['left out'])} ({escape(note['why'])})" if note["left out"] else "")
            console.print(f"friction D against {engine}: {compared}{left}")
    for name, why in report.get("engines_skipped", {}).items():
        console.print(f"{name}: left out ({escape(why)})")
    if report.get("constrained"):
        _print_constrained(console, report["constrained"])
    console.print("all checks hold" if report["ok"] else "SOME CHECKS FAIL (see stderr)")


def _print_constrained(console, c: dict) -> None:
    """The (10.40) part of a verify report: each method's q̈ and λ against the others and the engines."""
    t = Table(title=f"Constrained dynamics (10.40): {len(c['rows'])} multipliers ({', '.join(c['rows'])}), mobility "
                    f"{c['mobility']}, {c['states']} consistent states, largest relative difference")
    for column in ("method", "against", "q''", "λ", "tol", "verdict"):
        t.add_column(column, justify="right" if column in ("q''", "λ", "tol") else "left")
    how = {}
    for r in c["methods"]:
        t.add_row(r["method"], r["against"], f"{r['qdd']:.1e}", f"{r['lam']:.1e}", f"{r['tol']:g}",
                  "agree" if r["ok"] else "DISAGREE")
        how.setdefault(r["against"], r["how"])
    for e in c["engines"]:
        how.setdefault(e["engine"], e.get("how") or e.get("detail", ""))
        if e["status"] != "ok":
            t.add_row("-", e["engine"], "-", "-", "-", e["status"])
            continue
        t.add_row(e["method"], e["engine"], f"{e['qdd']:.1e}", f"{e['lam']:.1e}", f"{e['tol']:g}",
                  "agree" if e["ok"] else "DISAGREE")
    console.print(t)
    for against, text in how.items():
        console.print(f"  {against}: {text}")
    if c.get("motion"):
        m = c["motion"]
        console.print(f"motion under gravity, no drives, {m['seconds']:g} s ({m['method']}): energy drift "
                      f"{m['energy_drift']:.1e} (bound {m['energy_bound']:g}), constraint drift "
                      f"{m['constraint_drift']:.1e} (bound {m['drift_bound']:g})")
