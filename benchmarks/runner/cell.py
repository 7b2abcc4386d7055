"""One benchmark cell, in a fresh Python process: ``python -m eombench.benchmarks.runner.cell``.

The parent (:mod:`eombench.benchmarks.runner.supervisor`, for either runner) writes the cell's spec as JSON
to stdin and reads one line ``EOMBENCH-RESULT {...}`` from stdout.  The child is
a process of its own — its own interpreter, or (opt-in, ``EOMBENCH_FORK_SERVER=1``)
forked from the fork server (:func:`serve`), which has imported what every cell
imports and formed nothing — so that nothing formed before (SymPy's cache, a
warm CasADi) makes a repetition meaningless.

What a cell does, for ``(robot, method, backend, repetition, target)``, in two
phases with limits of their own (the parent reads the phase lines
``EOMBENCH-PHASE {...}`` as they come):

*Formation* — what ``--timeout`` bounds, and the only times a row reports as
the method's:

1. form the equations (10.9) of the robot (float parameters) on the backend — a
   peer, the target's terms by its tool's own route (:mod:`eombench.benchmarks.peers`):
   ``equations_s``;
2. the target's terms (:mod:`eombench.benchmarks.results.schema`), on the same backend:
   ``canonical`` — the full canonical form ``a``, ``Γ``, ``Q``
   (:func:`~eombench.benchmarks.harness.canonical.canonical_form`), ``canonical_s`` the time of 1 and 2
   together; ``mhg`` — ``M``, ``h = C q̇``, ``g`` (:func:`~eombench.benchmarks.harness.canonical.mhg_terms`;
   a peer's are its own, formed in 1), ``mhg_s``; ``tau`` stops at 1: the inverse dynamics
   ``τ = E|τ=0`` are the equations;
3. peak memory of the process so far (``ru_maxrss``).

*Check* — the harness's own work, bounded by ``--check-timeout`` and timed
apart (``check_s``, of which ``count_s`` is the counting):

4. operation counts, the same way for every backend, in one pass over the
   hash-consed graph (:mod:`eombench.graph.dag`), each sent to the parent as
   soon as it is known: ``τ`` always, and the target's terms;
5. the check, in float64 at seeded states: the residuals reduce to form (10.9)
   (derivative tests by probes), and the values to compare — ``a``, ``Γ^s``,
   ``Q`` read off the residuals and those of step 2; for ``mhg`` the formed ``M``, ``h``, ``g``
   and for ``tau`` the inverse dynamics at seeded ``(q, q̇, q̈)`` — are sent back for the parent
   to compare with the reference (for a constrained robot also the KKT accelerations of (10.40)).

A ``reference`` spec (:func:`~.bench_cell.run_reference`) sends the values every cell of a
robot is compared with; an ``evaluate`` spec is a cell of ``eombench evaluate``
(:mod:`.evaluation_cell`).  The entry point reads the spec, dispatches it to its job
(:data:`JOBS`) and prints the result line; it imports only the job's module, so that a
bench cell does not load code generation (and an evaluate cell not the peers).
"""

from __future__ import annotations

import ctypes
import gc
import importlib
import json
import os
import select
import socket
import sys
import traceback
from datetime import UTC, datetime

import numpy as np

from eombench.benchmarks.runner.child import (
    emit,
    error_text,
    memory_error,
    peak_rss_mb,
    set_memory_limit,
    set_parent_death_signal,
)
from eombench.benchmarks.runner.protocol import RESULT_MARKER, out_of_memory
from eombench.benchmarks.runner.provenance import environment, source_hash

JOBS = {"cell": ("eombench.benchmarks.runner.bench_cell", "run_cell"),
        "reference": ("eombench.benchmarks.runner.bench_cell", "run_reference_job"),
        "evaluate": ("eombench.benchmarks.runner.evaluation_cell", "run_evaluation"),
        "evaluate-pinocchio": ("eombench.benchmarks.runner.evaluation_cell", "run_pinocchio_job")}
"""Each job of :data:`~.protocol.JOBS`: the module and function that run it (imported when its spec comes)."""


_ENVIRONMENT: dict = {}
"""The environment of the cells of a fork server, read once before its first fork (:func:`serve`): the versions,
the machine and the commit of the code it imported (two ``git`` calls and five metadata lookups a cell
otherwise)."""


def run(spec: dict) -> dict:
    """The result of ``spec``'s job, with its provenance; an error of the job is its result (``error``, or
    ``memory`` for an allocation that failed)."""
    module, function = JOBS[spec.get("kind", "cell")]
    result: dict = {}
    try:
        result = getattr(importlib.import_module(module), function)(spec)
        if spec.get("kind") != "evaluate-pinocchio":
            result["source_hash"] = source_hash(spec["method"])
    except Exception as error:  # noqa: BLE001 - the cell's error is its result
        if out_of_memory(error):
            result = {"status": "memory", "error": memory_error(error, "formation"), "peak_rss_mb": peak_rss_mb()}
        else:
            result = {"status": "error", "error": error_text(error)}
    result["environment"] = _ENVIRONMENT or environment()
    result["finished"] = datetime.now(UTC).isoformat(timespec="seconds")
    return result


def main() -> int:
    set_parent_death_signal()
    spec = json.loads(sys.stdin.read())
    if spec.get("parent") and os.getppid() != spec["parent"]:
        return 1                                    # the parent died before the signal was armed
    set_memory_limit(spec.get("memory_mb"))
    emit(RESULT_MARKER, run(spec))
    return 0


# ---------------------------------------------------------------------------
# The fork server: each cell a fresh process, without each paying the imports
# ---------------------------------------------------------------------------

MADV_POPULATE_WRITE = 23
"""``madvise``'s advice (Linux 5.14) that faults a range in writable now, as if each page were written: in a forked
child, every page it shares with its parent is copied at once."""


def own_pages() -> bool:
    """Copy now every page this forked process shares writably with the fork server, so that no copy-on-write
    fault falls in the timed formation later (a fresh interpreter has its own pages from the start): the resident
    pages (``mincore``) of each private writable mapping, faulted in writable (:data:`MADV_POPULATE_WRITE`), not
    the mappings' untouched reserve.  ``False`` where the kernel cannot (the faults then come as pages are
    written)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.madvise.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int)
    libc.mincore.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
    page = os.sysconf("SC_PAGE_SIZE")
    try:
        with open("/proc/self/maps", encoding="ascii") as maps:
            regions = [line.split() for line in maps]
    except OSError:
        return False
    done = True
    for region in regions:
        if not (region[1].startswith("rw") and region[1][3] == "p"):     # writable and private: copy-on-write
            continue
        start, end = (int(x, 16) for x in region[0].split("-"))
        pages = (end - start) // page
        resident = (ctypes.c_ubyte * pages)()
        if libc.mincore(start, end - start, resident) != 0:
            done = False
            continue
        flags = np.frombuffer(resident, dtype=np.uint8) & 1
        edges = np.flatnonzero(np.diff(np.concatenate(([0], flags, [0])).astype(np.int8)))
        for first, last in zip(edges[::2], edges[1::2]):  # each run of resident pages, in one call
            if libc.madvise(start + int(first) * page, int(last - first) * page, MADV_POPULATE_WRITE) != 0:
                done = False
    return done


def serve(control: int) -> int:
    """``python -m eombench.benchmarks.runner.cell --fork-server FD``: import what every cell imports before its
    formation begins (the jobs' modules: SymPy, SymEngine, CasADi, NumPy, the methods and the harness — about 0.6 s a
    cell otherwise), then fork one child per request on the socket ``FD``.

    A request (:func:`~eombench.benchmarks.runner.supervisor.execute`) is one message with the child's stdin,
    stdout and stderr as passed descriptors; the child puts them in place and is a cell like any other
    (:func:`main`: it reads its spec, dies with its parent, arms its own memory limit, prints its phases and result).
    Nothing is formed here before a fork, so no cache of a symbolic engine is warm in a child (the supervisor
    starts a new server when eombench's sources or the environment change); the server answers each request with
    the child's pid, and each child's end with its exit code (negative: the signal), as ``Popen.returncode`` says it.
    """
    set_parent_death_signal()
    for module in dict.fromkeys(m for m, _ in JOBS.values()):
        importlib.import_module(module)
    importlib.import_module("eombench.methods.registry").method_entries()     # the methods, plugins included
    _ENVIRONMENT.update(environment())
    sock = socket.socket(fileno=control)
    gc.collect()
    gc.freeze()                      # the children's collections leave the imported objects' pages shared
    children: set[int] = set()
    while True:
        ready, _, _ = select.select([sock], [], [], 0.01)
        while children:
            pid, status = os.waitpid(-1, os.WNOHANG)
            if pid == 0:
                break
            children.discard(pid)
            sock.send(json.dumps({"pid": pid, "returncode": os.waitstatus_to_exitcode(status)}).encode())
        if not ready:
            continue
        message, fds, _, _ = socket.recv_fds(sock, 4096, 3)
        if not message:              # the supervisor is gone: its children die with this process
            return 0
        request = json.loads(message)["id"]
        if len(fds) != 3:
            for fd in fds:
                os.close(fd)
            sock.send(json.dumps({"id": request, "pid": None}).encode())
            continue
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                sock.close()
                for target, fd in enumerate(fds):
                    os.dup2(fd, target)
                    os.close(fd)
                own_pages()
                code = main()
            except BaseException:  # noqa: BLE001 - a child never returns into the server's loop
                traceback.print_exc()
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
        for fd in fds:
            os.close(fd)
        children.add(pid)
        sock.send(json.dumps({"id": request, "pid": pid}).encode())


if __name__ == "__main__":
    if sys.argv[1:2] == ["--fork-server"]:
        sys.exit(serve(int(sys.argv[2])))
    sys.exit(main())
