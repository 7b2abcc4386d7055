"""Each backend writes the four functions through its own printer.

=============  ====================================================  ==========================================
backend        C99                                                   Python (NumPy, batched)
=============  ====================================================  ==========================================
``sympy``      sympy's ``tree_cse`` (the core of ``sympy.cse``)       the same CSE, then sympy's ``NumPyPrinter``
               then sympy's ``C99CodePrinter``
``symengine``  ``symengine.cse`` then ``symengine.ccode``             the same CSE, then symengine's own ``str``
``casadi``     ``casadi.cse`` then casadi's ``CodeGenerator`` (one    casadi's instruction list of the same
               ``casadi_f`` per function, behind a wrapper that        ``Function`` (what its ``CodeGenerator``
               gives it the work arrays)                               prints), one NumPy line per instruction
=============  ====================================================  ==========================================

Sympy: ``sympy.cse`` itself could not be used.  With its default canonical ordering it sorts the
arguments of every node, and on a 7-joint arm's Newton–Euler residuals (a graph of ~1,100 distinct
operations that is ~2·10⁸ written out as a tree) it took 455 s; with ``order="none"`` (0.5 s) its
pass that matches common arguments of sums and products (``opt_cse``) returned wrong expressions for
the PUMA 560's Lagrange Coriolis matrix (0.23 relative; sympy 1.14), found by the check against
Pinocchio and kept as a test.  ``tree_cse`` — the elimination of repeated subexpressions that
``sympy.cse`` runs after that pass — is exact and takes 0.08 s there.

The printers' own choices stay visible in what the benchmark measures: symengine prints
doubles with 15 significant digits (sympy with 17), sympy and symengine write integer
powers as ``pow(x, k)``, casadi writes ``sq(x)`` as ``x*x``.  A joint's dry friction ``f_c sgn q̇`` is each
printer's own sign: sympy's C ``((x > 0) - (x < 0))``, symengine's ``x == 0.0 ? 0.0 : …``, casadi's ``casadi_sign``;
``numpy.sign`` in Python.
"""

from __future__ import annotations

import abc
import os
import re
import tempfile
from dataclasses import dataclass

import casadi
import symengine as se
import sympy as sp
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter
from sympy.simplify.cse_main import tree_cse

from eombench.benchmarks.codegen.terms import Function, Terms


@dataclass
class Source:
    """The text of one target (C or Python) and the bytes of each function in it."""

    text: str
    function_bytes: dict[str, int]


def _c_signature(prefix: str, f: Function) -> str:
    args = ", ".join([f"const double *{a}" for a in f.inputs] + [f"double *{f.output}"])
    return f"void {prefix}_{f.name}({args})"


def c_header(prefix: str, terms: Terms, guard: str) -> str:
    """The declarations of the functions (the same for every backend), and ``<prefix>_dof`` (and, with the base
    regressor, ``<prefix>_base_parameters``)."""
    n = terms.n
    lines = [f"#ifndef {guard}", f"#define {guard}", "", "#ifdef __cplusplus", 'extern "C" {', "#endif", ""]
    for name in terms.names:
        f = terms.functions[name]
        size = f"{f.shape[0]}x{f.shape[1]}, row-major" if len(f.shape) == 2 else f"{n}"
        lines.append(f"/* {f.output}[{size}] */")
        lines.append(_c_signature(prefix, f) + ";")
    lines.append(f"int {prefix}_dof(void);  /* {n} */")
    if terms.base_parameters is not None:
        lines.append(f"int {prefix}_base_parameters(void);  /* {terms.base_parameters}: the columns of Yb */")
    lines += ["", "#ifdef __cplusplus", "}", "#endif", "", f"#endif  /* {guard} */", ""]
    return "\n".join(lines)


class Printer(abc.ABC):
    """The C and Python text of the four functions of :class:`~.terms.Terms`."""

    backend: str = ""
    routes: dict[str, str] = {}
    """Language (``c``, ``python``) -> the route that writes it: the backend's CSE and printer."""

    def route(self, lang: str) -> str:
        """The route that writes ``lang`` (what ``codegen`` names: the C route for C, the NumPy route for Python)."""
        return self.routes[lang]

    @abc.abstractmethod
    def c_functions(self, terms: Terms, prefix: str) -> Source:
        """The function definitions (after ``#include <math.h>`` and the header)."""

    @abc.abstractmethod
    def python_functions(self, terms: Terms) -> Source:
        """Python functions ``inverse_dynamics(q, qd, qdd)`` … on arrays ``(..., n)``."""


# -- sympy and symengine: CSE, then one assignment per subexpression ---------------------------


class _CSEPrinter(Printer):
    """A backend whose CSE returns ``(replacements, reduced)`` and whose printers print one expression."""

    temporary = "x"

    @abc.abstractmethod
    def cse(self, exprs: list) -> tuple[list, list]:
        """``[(symbol, expression)]`` and the reduced outputs."""

    @abc.abstractmethod
    def c(self, expr) -> str:
        ...

    @abc.abstractmethod
    def py(self, expr) -> str:
        ...

    python_preamble = ""

    def _reduced(self, terms: Terms, f: Function):
        taken = {str(s) for symbols in terms.symbols.values() for s in symbols}
        key = (self.backend, f.name)
        if key not in terms.eliminated:
            terms.eliminated[key] = self.cse(list(f.expressions))
        replacements, reduced = terms.eliminated[key]
        clash = taken & {str(s) for s, _ in replacements}
        if clash:
            raise ValueError(f"{self.backend}: a CSE temporary is named like an input ({sorted(clash)[0]})")
        return replacements, reduced

    def _inputs(self, terms: Terms, f: Function, reference, used: set[str]) -> list[str]:
        """One binding per input entry the function uses."""
        return [reference(array, k, str(s)) for array in f.inputs for k, s in enumerate(terms.symbols[array])
                if str(s) in used]

    @staticmethod
    def _used(replacements, reduced) -> set[str]:
        return {str(s) for e in [*(e for _, e in replacements), *reduced] for s in getattr(e, "free_symbols", ())}

    def c_functions(self, terms: Terms, prefix: str) -> Source:
        parts, sizes = [], {}
        for name in terms.names:
            f = terms.functions[name]
            replacements, reduced = self._reduced(terms, f)
            used = self._used(replacements, reduced)
            body = self._inputs(terms, f, lambda array, k, s: f"   const double {s} = {array}[{k}];", used)
            body += [f"   const double {s} = {self.c(e)};" for s, e in replacements]
            body += [f"   {f.output}[{k}] = {self.c(e)};" for k, e in enumerate(reduced)]
            text = "\n".join([_c_signature(prefix, f) + " {", *body, "}", ""])
            parts.append(text)
            sizes[name] = len(text.encode())
        return Source("\n".join(parts), sizes)

    def python_functions(self, terms: Terms) -> Source:
        parts, sizes = [], {}
        for name in terms.names:
            f = terms.functions[name]
            replacements, reduced = self._reduced(terms, f)
            body = [f"    {a} = _as_states({a}, {terms.n})" for a in f.inputs]
            body += self._inputs(terms, f, lambda array, k, s: f"    {s} = {array}[..., {k}]",
                                 self._used(replacements, reduced))
            body.append(f"    {f.output} = _empty({', '.join(f.inputs)}, {f.shape!r})")
            flat = f"{f.output}.reshape({f.output}.shape[:-{len(f.shape)}] + (-1,))" if len(f.shape) == 2 else f.output
            body.append(f"    flat = {flat}")
            body += [f"    {s} = {self.py(e)}" for s, e in replacements]
            body += [f"    flat[..., {k}] = {self.py(e)}" for k, e in enumerate(reduced)]
            body.append(f"    return {f.output}")
            text = "\n".join([f"def {name}({', '.join(f.inputs)}):", *body, "", ""])
            parts.append(text)
            sizes[name] = len(text.encode())
        return Source(self.python_preamble + "\n".join(parts), sizes)


class SympyPrinter(_CSEPrinter):
    backend = "sympy"
    routes = {"c": "sympy tree_cse + sympy C99CodePrinter", "python": "sympy tree_cse + sympy NumPyPrinter"}
    python_preamble = "import numpy\n\n\n"

    def __init__(self):
        self._c, self._py = C99CodePrinter(), NumPyPrinter()

    def cse(self, exprs):
        return tree_cse([sp.sympify(e) for e in exprs], sp.numbered_symbols(self.temporary), opt_subs={},
                        order="none")

    def c(self, expr):
        return self._c.doprint(expr)

    def py(self, expr):
        return self._py.doprint(expr)


class SymEnginePrinter(_CSEPrinter):
    backend = "symengine"
    routes = {"c": "symengine.cse + symengine.ccode", "python": "symengine.cse + symengine's str (NumPy)"}
    python_preamble = "from numpy import cos, sign, sin\n\n\n"

    def cse(self, exprs):

        return se.cse([se.sympify(e) for e in exprs])

    def c(self, expr):

        return se.ccode(expr)

    def py(self, expr):
        return str(expr)


# -- casadi: its CodeGenerator, and its instruction list for Python -----------------------------


class CasadiPrinter(Printer):
    backend = "casadi"
    routes = {"c": "casadi.cse + casadi CodeGenerator", "python": "casadi.cse + casadi's instruction list (NumPy)"}

    def __init__(self):
        self._ca = casadi

    def _function(self, terms: Terms, f: Function, name: str):
        ca = self._ca
        inputs = [ca.vertcat(*terms.symbols[a]) for a in f.inputs]
        out = ca.cse(ca.densify(ca.vertcat(*[ca.SX(e) for e in f.expressions])))
        return ca.Function(name, inputs, [out], list(f.inputs), [f.output])

    def c_functions(self, terms: Terms, prefix: str) -> Source:
        ca = self._ca
        functions = {name: self._function(terms, terms.functions[name], f"{prefix}_casadi_{name}")
                     for name in terms.names}
        generator = ca.CodeGenerator(f"{prefix}_casadi.c", {"with_header": False, "with_export": False,
                                                            "casadi_int": "int", "main": False})
        for fn in functions.values():
            generator.add(fn)
        with tempfile.TemporaryDirectory() as folder:
            here = os.getcwd()
            os.chdir(folder)                     # CodeGenerator.generate writes into the working folder
            try:
                generator.generate()
                with open(f"{prefix}_casadi.c", encoding="utf-8") as handle:
                    generated = handle.read()
            finally:
                os.chdir(here)
        wrappers, sizes = [], {}
        for name in terms.names:
            f, fn = terms.functions[name], functions[name]
            args = ", ".join(f.inputs)
            text = "\n".join([
                _c_signature(prefix, f) + " {",
                f"   const casadi_real *arg[{max(1, fn.sz_arg())}] = {{{args}}};",
                f"   casadi_real *res[{max(1, fn.sz_res())}] = {{{f.output}}};",
                f"   casadi_int iw[{max(1, fn.sz_iw())}];",
                f"   casadi_real w[{max(1, fn.sz_w())}];",
                f"   {prefix}_casadi_{name}(arg, res, iw, w, 0);",
                "}", ""])
            wrappers.append(text)
            sizes[name] = len(text.encode()) + _casadi_body_bytes(generated, f"{prefix}_casadi_{name}")
        text = ("/* casadi CodeGenerator output */\n" + generated + "\n/* the documented signatures */\n"
                + "\n".join(wrappers))
        return Source(text, sizes)

    def python_functions(self, terms: Terms) -> Source:
        parts, sizes = [], {}
        for name in terms.names:
            f = terms.functions[name]
            text = _casadi_python(self._ca, self._function(terms, f, name), f, terms.n)
            parts.append(text)
            sizes[name] = len(text.encode())
        return Source("from numpy import cos, sign, sin\n\n\n" + "\n".join(parts), sizes)


def _casadi_body_bytes(source: str, symbol: str) -> int:
    """Bytes of the casadi function that ``symbol`` calls (its ``casadi_f*`` body), best effort."""

    m = re.search(rf"int {re.escape(symbol)}\(const casadi_real\*\* arg.*?return (casadi_f\d+)\(", source, re.S)
    if not m:
        return 0
    body = re.search(rf"static int {m.group(1)}\(.*?\n}}\n", source, re.S)
    return len(body.group(0).encode()) if body else 0


def _casadi_python(ca, fn, f: Function, n: int) -> str:
    """One NumPy line per instruction of ``fn`` (``w<slot>`` are casadi's work entries)."""
    binary = {ca.OP_ADD: "{} + {}", ca.OP_SUB: "{} - {}", ca.OP_MUL: "{} * {}", ca.OP_DIV: "{} / {}",
              ca.OP_POW: "{} ** {}", ca.OP_CONSTPOW: "{} ** {}"}
    unary = {ca.OP_SIN: "sin({})", ca.OP_COS: "cos({})", ca.OP_SIGN: "sign({})", ca.OP_NEG: "-{}",
             ca.OP_SQ: "{0} * {0}", ca.OP_TWICE: "2.0 * {}", ca.OP_INV: "1.0 / {}", ca.OP_ASSIGN: "{}"}
    body = [f"    {a} = _as_states({a}, {n})" for a in f.inputs]
    body.append(f"    {f.output} = _empty({', '.join(f.inputs)}, {f.shape!r})")
    flat = f"{f.output}.reshape({f.output}.shape[:-{len(f.shape)}] + (-1,))" if len(f.shape) == 2 else f.output
    body.append(f"    flat = {flat}")
    for k in range(fn.n_instructions()):
        op, i, o = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_INPUT:
            body.append(f"    w{o[0]} = {f.inputs[i[0]]}[..., {i[1]}]")
        elif op == ca.OP_OUTPUT:
            body.append(f"    flat[..., {o[1]}] = w{i[0]}")
        elif op == ca.OP_CONST:
            body.append(f"    w{o[0]} = {fn.instruction_constant(k)!r}")
        elif op in binary:
            body.append(f"    w{o[0]} = " + binary[op].format(f"w{i[0]}", f"w{i[1]}"))
        elif op in unary:
            body.append(f"    w{o[0]} = " + unary[op].format(f"w{i[0]}"))
        else:
            raise ValueError(f"casadi operation {op} of {f.name} has no NumPy form here; formed expressions "
                             "use + - * /, integer powers, sin, cos and sign")
    body.append(f"    return {f.output}")
    return "\n".join([f"def {f.name}({', '.join(f.inputs)}):", *body, "", ""])


PRINTERS: dict[str, type[Printer]] = {"sympy": SympyPrinter, "symengine": SymEnginePrinter, "casadi": CasadiPrinter}


def get_printer(backend: str) -> Printer:
    try:
        return PRINTERS[backend]()
    except KeyError:
        raise ValueError(f"no printer for backend '{backend}'; known: {', '.join(PRINTERS)}") from None
