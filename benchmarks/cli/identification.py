"""Verbs of identification-ready dynamics: ``regressor`` (the base parameters of ``τ = Y π``) and ``identify`` (an
identification experiment from an engine's torques)."""

from __future__ import annotations

import math
from datetime import UTC, datetime
from typing import Annotated

import numpy as np
import typer
from rich.markup import escape
from rich.table import Table

from eombench.benchmarks.cli.bench import DEFAULT_OUT
from eombench.benchmarks.cli.common import (
    JsonOption,
    check_seed,
    load_robot,
    make_folder,
    print_json,
    stdout_console,
    writable_folder,
)
from eombench.benchmarks.harness import identification
from eombench.benchmarks.harness.base_parameters import RegressorStudy, study
from eombench.benchmarks.results.schema import IDENTIFICATION_FILENAME
from eombench.benchmarks.results.store import Store
from eombench.benchmarks.runner.provenance import environment
from eombench.errors import InputError
from eombench.methods.backends import BACKENDS
from eombench.methods.registry import UnknownMethodError, get_method
from eombench.robots.catalogue import robot_files_header, short_name
from eombench.robots.inertial import PARAMETERS

MethodOption = Annotated[str, typer.Option("--method", "-m", help="The method whose regressor is formed (its own "
                                                                  "route where it has one, else read off its "
                                                                  "equations; see `eombench methods`).")]
BackendOption = Annotated[str, typer.Option("--backend", help="Symbolic backend: sympy, symengine or casadi (CasADi "
                                                              "holds doubles: its base set is found on symengine).")]


def _chosen(method: str, backend: str) -> None:
    try:
        get_method(method)
    except UnknownMethodError as error:
        raise InputError(str(error)) from None
    if backend not in BACKENDS:
        raise InputError(f"--backend '{backend}' is not known; known: {', '.join(BACKENDS)}")


def _open_trees_only(model) -> None:
    if model.constraints:
        raise InputError(f"{model.name}: the regressor's base parameters are those of an open tree; this robot has "
                         "constraints (10.40), whose loops regroup them further along its motion on f(q) = 0, which "
                         "the exact route (random states of the tree) does not find")


def study_report(found: RegressorStudy) -> dict:
    """The JSON of ``regressor``: the standard parameters, the base set with its regrouping, the checks."""
    P, base = found.parameters, found.base
    K = base.K
    values = found.base_values
    return {
        "robot": P.robot.name, "dof": P.robot.dof, "method": found.method, "backend": found.backend,
        "base_backend": found.base_backend, "index_base": 1,
        "convention": "π_i = (" + ", ".join(PARAMETERS) + ") about the body frame's origin O_i, Pinocchio's order",
        "standard_parameters": [{"name": name, "value": float(v)} for name, v in zip(P.names, P.values)],
        "bodies": [i + 1 for i in P.bodies],
        "joints": [{"joint": block.index + 1, "parameters": list(block.names)} for block in P.joints],
        "base_parameters": [{"name": base.base_names[b], "pivot": P.names[j], "value": float(values[b]),
                             "regrouping": {P.names[k]: {"coefficient": float(c), "exact": str(c)}
                                            for k, c in enumerate(K[b]) if c != 0}}
                            for b, j in enumerate(base.base)],
        "count": base.count, "unidentifiable": [P.names[j] for j in base.unidentifiable],
        "states": base.states, "formation_s": found.seconds,
        "pinocchio_rank": found.numeric.rank if found.numeric else None,
        "pinocchio_difference": found.pinocchio_difference,
        "checks": [c.as_dict() for c in found.checks], "ok": found.ok,
    }


def regressor_command(
    robot: Annotated[str, typer.Argument(help="Catalogue name, chain:N[:SEED], or a .urdf/.yaml/.toml/.xml file.")],
    method: MethodOption = "newton_euler",
    backend: BackendOption = "symengine",
    json_output: JsonOption = False,
) -> None:
    """The regressor τ = Y(q, q', q'') π of the bodies' standard parameters and its base parameters.

    π_i = (m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) of each body with mass, about its frame's
    origin (Pinocchio's order). The base parameters are found exactly: Y at random rational states of the exactly
    rigid robot, stacked and reduced over the rationals, each a standard parameter with the dependent ones regrouped
    into it (π_b = K π, K exact). Checked: τ = Y π exactly, Y against Pinocchio's computeJointTorqueRegressor, their
    number against the numeric rank of Pinocchio's regressors at the same states. Exit 1 if a check fails.
    """

    _chosen(method, backend)
    model = load_robot(robot)
    _open_trees_only(model)
    console = stdout_console()
    if json_output:
        found = study(model, method, backend)
        print_json(study_report(found))
    else:
        for line in robot_files_header([robot], {robot: short_name(robot)}):
            console.print(escape(line))
        with console.status(f"{short_name(robot)}: forming Y by {method} on {backend} and its base parameters"):
            found = study(model, method, backend)
        _print_study(console, found, short_name(robot))
    failed = [c for c in found.checks if not c.ok]
    if failed:
        for c in failed:
            typer.echo(f"{c.method}: {c.name} fails: {c.detail}", err=True)
        raise typer.Exit(1)


def _print_study(console, found: RegressorStudy, name: str) -> None:
    P, base = found.parameters, found.base
    own = "its own route" if "regressor" in get_method(found.method).own_routes else "read off its equations"
    console.print(f"{escape(name)} ({P.robot.dof} DoF): τ = Y(q, q̇, q̈) π with {P.count} standard parameters, ten per "
                  f"body with mass (bodies {', '.join(str(i + 1) for i in P.bodies)}): π_i = ("
                  + ", ".join(PARAMETERS) + ") about the body's origin O_i, Pinocchio's order"
                  + (f"; and the joints' {', '.join(n for b in P.joints for n in b.names)} (armature I_a, viscous "
                     "f_v and dry f_c friction: columns q̈^γ, q̇^γ, sgn q̇^γ)" if P.joints else ""))
    console.print(f"Y formed by {found.method} on {found.backend} ({own}) in {found.seconds:.3g} s")
    where = "" if found.base_backend == found.backend else f" (of {found.method} on {found.base_backend}, exact)"
    numeric = found.numeric
    rank = (f"; Pinocchio's computeJointTorqueRegressor stacked at the same states: numeric rank {numeric.rank} "
            f"(SVD, tolerance {numeric.tolerance:.2g}; singular values {_around(numeric)})") if numeric else ""
    console.print(f"base parameters: {base.count}, the exact rank of Y{where} stacked at {base.states} random rational "
                  f"states{rank}")
    table = Table(title=f"The base parameters of {escape(name)}: π_b = K π (indices from 1; R: regrouped)",
                  title_justify="left")
    for column, justify in (("", "right"), ("base parameter", "left"), ("value (the file's K π)", "right"),
                            ("regrouping", "left")):
        table.add_column(column, justify=justify)
    for b in range(base.count):
        table.add_row(str(b + 1), base.base_names[b], f"{found.base_values[b]:.6g}",
                      escape(base.regrouping(b).split(" = ", 1)[1]))
    console.print(table)
    if base.unidentifiable:
        console.print(f"unidentifiable (their columns of Y are zero for every motion): "
                      f"{', '.join(P.names[j] for j in base.unidentifiable)}")
    for c in found.checks:
        console.print(f"{'ok' if c.ok else '[red]FAILS[/red]'}  {escape(c.name)}: {escape(c.detail)}")


def _around(numeric) -> str:
    """The singular values on both sides of the rank: ``σ_43 = 3.9, σ_44 = 5.3e-14``."""
    r, sigma = numeric.rank, numeric.singular_values
    parts = [f"σ_{r} = {sigma[r - 1]:.2g}"] if r >= 1 else []
    if r < len(sigma):
        parts.append(f"σ_{r + 1} = {sigma[r]:.2g}")
    return ", ".join(parts)


def _noise(text: str) -> tuple[float, ...]:
    try:
        levels = tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise InputError(f"--noise {text!r}: give levels as numbers separated by commas, e.g. 0,0.01") from None
    if not levels or any(not (math.isfinite(x) and 0 <= x < 1) for x in levels):
        raise InputError(f"--noise {text!r}: each level is a share of the RMS torque from 0 to below 1, e.g. 0,0.01")
    return levels


def identify_command(
    robot: Annotated[str, typer.Argument(help="Catalogue name, chain:N[:SEED], or a .urdf/.yaml/.toml/.xml file.")],
    method: MethodOption = "newton_euler",
    backend: BackendOption = "symengine",
    noise: Annotated[str, typer.Option("--noise", metavar="LEVELS",
                                       help="Gaussian noise on the torques, each level a share of each joint's RMS "
                                            "torque, comma-separated.")] = "0,0.01",
    samples: Annotated[int, typer.Option("--samples", help="Samples of the trajectory (one period).")]
    = identification.SAMPLES,
    harmonics: Annotated[int, typer.Option("--harmonics", help="Harmonics of each joint's Fourier series.")]
    = identification.HARMONICS,
    period: Annotated[float, typer.Option("--period", help="The trajectory's period, in seconds.")]
    = identification.PERIOD,
    optimize: Annotated[bool, typer.Option("--optimize/--no-optimize",
                                           help="Minimize the condition number of Y_b along the trajectory.")] = True,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the trajectory's start and of the noise.")] = 0,
    out: Annotated[str, typer.Option("--out", metavar="DIR", help="Folder of the identification store "
                                                                  f"({IDENTIFICATION_FILENAME}), which `eombench "
                                                                  "report DIR` shows.")] = DEFAULT_OUT,
    json_output: JsonOption = False,
) -> None:
    """Identify the base parameters from an engine's torques along an exciting trajectory.

    A finite Fourier series per joint, its coefficients chosen to minimize the condition number of Y_b stacked along
    it (SLSQP, within the joints' limits); Pinocchio's inverse dynamics of the file's robot there, with Gaussian
    noise; least squares for the base parameters; each one's error against its true value K π of the file. Writes a
    row to DIR/identification.jsonl for the report. Exit 1 if at zero noise a base parameter is not recovered to
    1e-9 (relative to its true value; to the largest one where it is zero), or a check of the regressor fails.
    """

    _chosen(method, backend)
    levels = _noise(noise)
    check_seed(seed)
    if samples < 2:
        raise InputError(f"--samples must be at least 2, got {samples}")
    if harmonics < 1:
        raise InputError(f"--harmonics must be at least 1, got {harmonics}")
    if not (math.isfinite(period) and period > 0):
        raise InputError(f"--period must be a positive number of seconds, got {period:g}")
    folder = writable_folder(out, store=IDENTIFICATION_FILENAME)
    model = load_robot(robot)
    _open_trees_only(model)
    make_folder(folder)
    console = stdout_console()
    with console.status(f"{short_name(robot)}: the regressor, the trajectory, the torques, the least squares"):
        result = identification.identify(model, method, backend, noise=levels, samples=samples, harmonics=harmonics,
                                         period=period, seed=seed, optimize=optimize)
    recovered = result.zero_noise()
    row = {**result.as_dict(), "spec": robot, "seed": seed, "zero_noise": recovered,
           "finished": datetime.now(UTC).isoformat(timespec="seconds"), **environment()}
    with Store(folder, IDENTIFICATION_FILENAME, identification_key) as store:
        store.append(row)
    if json_output:
        print_json(row)
    else:
        _print_identification(console, result, short_name(robot), folder / IDENTIFICATION_FILENAME, recovered)
    failed = [c for c in result.study.checks if not c.ok]
    if failed or (recovered is not None and not recovered["ok"]):
        for c in failed:
            typer.echo(f"{c.method}: {c.name} fails: {c.detail}", err=True)
        if recovered is not None and not recovered["ok"]:
            typer.echo(f"at zero noise the base parameters are not recovered to {identification.ZERO_NOISE_TOL:g}: "
                       f"{recovered['detail']}", err=True)
        raise typer.Exit(1)


def identification_key(row: dict) -> tuple:
    """The key of a row of the identification store."""
    return (row.get("robot"), row.get("method"), row.get("backend"), row.get("seed"))


def _print_identification(console, result, name: str, store, recovered: dict | None) -> None:
    found, base = result.study, result.study.base
    console.print(f"{escape(name)}: {base.count} base parameters of {found.parameters.count} (Y by {found.method} on "
                  f"{found.backend}); trajectory: {result.trajectory.a.shape[1]} harmonics per joint, period "
                  f"{2 * math.pi / result.trajectory.omega:g} s, {result.samples} samples; condition number of Y_b "
                  f"along it {result.condition_initial:.4g} before, {result.condition:.4g} after "
                  f"({escape(result.optimizer)}); torques: Pinocchio's rnea")
    table = Table(title=f"Identified against true (K π of the file), {escape(name)}", title_justify="left")
    table.add_column("", justify="right")
    table.add_column("base parameter")
    table.add_column("true", justify="right")
    for e in result.estimates:
        table.add_column(f"noise {e.noise:.3g}: identified", justify="right")
        table.add_column("rel. error", justify="right")
    for b in range(base.count):
        cells = [str(b + 1), base.base_names[b], f"{result.truth[b]:.6g}"]
        for e in result.estimates:
            error = e.relative_errors[b]
            cells += [f"{e.identified[b]:.6g}", f"{error:.2g}" if math.isfinite(error) else
                      f"abs {abs(e.identified[b] - result.truth[b]):.2g}"]
        table.add_row(*cells)
    console.print(table)
    for e in result.estimates:
        console.print(f"noise {e.noise:.3g}: largest error {e.largest_error:.3g} of the largest true value; median "
                      f"relative error {float(np.median(e.relative_errors[np.isfinite(e.relative_errors)])):.3g}; "
                      f"torque residual RMS per joint {', '.join(f'{r:.3g}' for r in e.residual_rms)} (of RMS torques "
                      f"{', '.join(f'{r:.3g}' for r in e.torque_rms)})")
    if recovered is not None:
        console.print(f"{'ok' if recovered['ok'] else '[red]FAILS[/red]'}  zero noise recovers the base parameters "
                      f"to {recovered['tol']:g} of the largest true value: {escape(recovered['detail'])}")
    for c in found.checks:
        console.print(f"{'ok' if c.ok else '[red]FAILS[/red]'}  {escape(c.name)}: {escape(c.detail)}")
    console.print(f"store: {store} (eombench report {store.parent} shows it)")


__all__ = ["identification_key", "identify_command", "regressor_command", "study_report"]
