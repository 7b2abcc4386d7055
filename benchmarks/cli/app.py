"""The ``eombench`` command line.

One :mod:`typer` app, ``app``, holds every verb, registered here in one place (:data:`VERBS`): each verb is a
function of one module of this package (``robots``, ``methods``, ``bench``, ``codegen``, ``reports``), and the
options they share are in :mod:`.common`.  This module adds the shared error handling and the entry point.

Streams and exit codes, for every verb:

* results go to stdout -- a human table, or with ``--json`` JSON and nothing else;
* errors go to stderr;
* exit 0: success; 1: the check that was asked for failed (e.g. engines disagree);
  2: bad input or usage.  Bad input (:class:`~eombench.robots.model.ModelError`,
  a missing file, an invalid option value, see :data:`INPUT_ERRORS`) is reported
  as one line ``eombench: error: <message>``, never as a traceback.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
from collections.abc import Sequence
from typing import Annotated

import click
import typer
import typer.core

from eombench.benchmarks.cli import bench, codegen, identification, methods, reports, robots
from eombench.errors import InputError
from eombench.robots import snapping

INPUT_ERRORS: tuple[type[Exception], ...] = (InputError, FileNotFoundError, IsADirectoryError,
                                             NotADirectoryError, PermissionError)
"""Errors that mean "the input is wrong", not "eombench is wrong"."""


def _one_line(error: Exception) -> str:
    """The message of an input error, on one line."""
    if isinstance(error, OSError) and error.filename is not None:
        message = f"{error.filename}: {error.strerror or error}"
    else:
        message = str(error) or type(error).__name__
    return _joined(message)


def _joined(text: str) -> str:
    return " ".join(line.strip() for line in text.splitlines() if line.strip())


try:                            # newer Typer (0.29 here) parses with its own copy of click and raises its exceptions
    from typer._click import exceptions as _parser_errors
except ImportError:             # pragma: no cover - an older Typer raises click's
    from click import exceptions as _parser_errors
UsageError = _parser_errors.UsageError
_HELP_INSTEAD = getattr(_parser_errors, "NoArgsIsHelpError", ())
"""What click >= 8.2 raises to print the help of a bare ``eombench``: help, not an error."""


def _usage_line(error: UsageError, group: click.Context | None = None) -> str:
    """click's usage error (an unknown option or verb, a missing argument, a value of the wrong type) as
    one line: the command, click's message and where the help is.  ``group``: the app's context, whose
    verb the error is about when click hands the error the group's context."""
    ctx = error.ctx
    command = ctx.command_path if ctx is not None else "eombench"
    if group is not None and (ctx is None or ctx is group) and group.invoked_subcommand:
        command = f"{group.command_path} {group.invoked_subcommand}"
    message = _joined(error.format_message()).rstrip(".")
    return f"{command}: {message}; see '{command} --help'"


class _Verbs(typer.core.TyperGroup):
    """The app's command group: turns input errors raised by any verb, and click's usage errors, into one
    line on stderr and exit 2."""

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except UsageError as error:                      # an unknown verb or option of eombench itself
            _refuse_usage(error)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except INPUT_ERRORS as error:
            click.echo(f"eombench: error: {_one_line(error)}", err=True)
            raise typer.Exit(2) from None
        except UsageError as error:                      # the verb's options and arguments
            _refuse_usage(error, ctx)


def _refuse_usage(error: UsageError, group: click.Context | None = None):
    """Say click's usage error in one line (:func:`_usage_line`) and exit with its code; the help that a
    bare ``eombench`` asks for goes on to click."""
    if isinstance(error, _HELP_INSTEAD):
        raise error
    click.echo(f"eombench: error: {_usage_line(error, group)}", err=True)
    raise typer.Exit(error.exit_code) from None


app = typer.Typer(
    name="eombench",
    cls=_Verbs,
    help="Benchmark the automatic formation of robot equations of motion. Every method ends in the form "
         "(10.9): M(q) q'' + C(q, q') q' + g(q) = tau; eombench forms it, checks it against numeric "
         "reference engines and times it.",
    epilog="Exit codes: 0 success, 1 a requested check failed, 2 bad input or usage.",
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    add_completion=False,
)


def _version_callback(show: bool) -> None:
    if show:
        typer.echo(f"eombench {importlib.metadata.version('eombench')}")
        raise typer.Exit()


@app.callback()
def _application(
    version: Annotated[bool, typer.Option("--version", callback=_version_callback, is_eager=True, metavar="",
                                          help="Print the version of eombench and exit.")] = False,
    no_snap: Annotated[bool, typer.Option("--no-snap",
                                          help="Read robot files as written: do not put the rotation entries "
                                               "and lengths within 1e-10 (1e-12 m) of an exact value on it "
                                               "(EOMBENCH_SNAP=off; the cells of the run inherit it).")] = False,
) -> None:
    """Benchmark the automatic formation of robot equations of motion."""
    if no_snap:
        os.environ[snapping.VARIABLE] = "off"


# ---------------------------------------------------------------------------
# Output helpers shared by the verbs
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# Checks of the inputs, shared by the verbs (each verb runs them before any work)
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# eombench robots
# ---------------------------------------------------------------------------


# ---------------------------------------------------------------------------
# eombench references
# ---------------------------------------------------------------------------


VERBS = (("robots", robots.robots_command), ("references", robots.references_command),
         ("methods", methods.methods_command), ("derive", methods.derive_command), ("verify", methods.verify_command),
         ("regressor", identification.regressor_command), ("identify", identification.identify_command),
         ("bench", bench.bench_command), ("scale", bench.scale_command),
         ("codegen", codegen.codegen_command), ("evaluate", codegen.evaluate_command),
         ("report", reports.report_command), ("explain", reports.explain_command), ("demo", reports.demo_command))
"""Every verb of ``eombench``, in the order of its help."""

for _name, _verb in VERBS:
    app.command(_name)(_verb)


# ---------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``); return the exit status.

    The console script ``eombench`` calls this.  Input errors are turned into
    one line and exit 2 by the app's command group (:class:`_Verbs`), so that
    ``main``, the console script and ``CliRunner(app)`` all behave the same;
    so are click's usage errors (exit 2); anything else is a bug and keeps its traceback.
    """
    try:
        app(args=None if argv is None else list(argv), prog_name="eombench")
    except SystemExit as exit_:
        code = exit_.code
        if code is None:
            return 0
        if isinstance(code, int):
            return code
        click.echo(code, err=True)
        return 1
    return 0



__all__ = ["INPUT_ERRORS", "VERBS", "app", "main"]
