"""Methods that misbehave as a process, for the tests of the benchmark's limits and faults.

Each forms what Newton–Euler forms (so a cell that survives is an ordinary,
equivalent row) and first does one thing a harness must survive.  They run in
the cells' own processes, so the tests register them as an installed package
would (:func:`plugins.install_entry_points`), visible to every child process.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import time

import psutil

from eombench.benchmarks.codegen.build import run_group
from eombench.methods.base import FormationMethod
from eombench.methods.builtin.newton_euler import Method as NewtonEuler


def _newton_euler(method: FormationMethod, robot, backend):
    return dataclasses.replace(NewtonEuler()._form(robot, backend), method=method.name)


SPIKE_BYTES = 6 * 2 ** 30
"""The memory spike: 6 GiB asked for in one allocation.  Granted, ``bytearray`` zero-fills it at memory
speed, hundreds of megabytes between two polls of the resident size; refused, nothing of it ever
becomes resident."""


class MemorySpike(FormationMethod):
    """Asks for :data:`SPIKE_BYTES` in one allocation, then forms Newton–Euler's equations."""

    name = "memory_spike"
    title = "Newton–Euler after one allocation of 6 GiB (misbehaves on purpose)"
    equations = ("10.9",)

    def _form(self, robot, backend):
        block = bytearray(SPIKE_BYTES)
        del block
        return _newton_euler(self, robot, backend)


class Hangs(FormationMethod):
    """Sleeps for ``EOMBENCH_TEST_HANG_S`` seconds (default 300) before forming: a cell to kill from outside.
    Its process id goes to the file ``$EOMBENCH_TEST_PIDFILE`` if that is set."""

    name = "hangs"
    title = "Newton–Euler after a long sleep (misbehaves on purpose)"
    equations = ("10.9",)

    def _form(self, robot, backend):
        if os.environ.get("EOMBENCH_TEST_PIDFILE"):
            with open(os.environ["EOMBENCH_TEST_PIDFILE"] + ".tmp", "w") as f:
                f.write(str(os.getpid()))
            os.replace(os.environ["EOMBENCH_TEST_PIDFILE"] + ".tmp", os.environ["EOMBENCH_TEST_PIDFILE"])
        time.sleep(float(os.environ.get("EOMBENCH_TEST_HANG_S", "300")))
        return _newton_euler(self, robot, backend)


HOG_MB = 800
"""What :class:`StartsAHog`'s child holds resident."""


class StartsAHog(FormationMethod):
    """Runs, as the code generation runs its compiler (:func:`~eombench.benchmarks.codegen.build.run_group`: a
    process group of its own), a child that writes its process id to ``$EOMBENCH_TEST_PIDFILE``, then holds
    ``$EOMBENCH_TEST_HOG_MB`` MB (default :data:`HOG_MB`) resident and sleeps for 300 s; then forms Newton–Euler's
    equations."""

    name = "starts_a_hog"
    title = "Newton–Euler after a child process that holds memory and sleeps (misbehaves on purpose)"
    equations = ("10.9",)

    def _form(self, robot, backend):
        hog = (f"import os, time; open({os.environ['EOMBENCH_TEST_PIDFILE']!r}, 'w').write(str(os.getpid())); "
               f"block = b'x' * ({os.environ.get('EOMBENCH_TEST_HOG_MB', HOG_MB)} * 2**20); time.sleep(300)")
        run_group([sys.executable, "-c", hog])
        return _newton_euler(self, robot, backend)


class KillsItsWorker(FormationMethod):
    """The first time it runs (no file at ``$EOMBENCH_TEST_MARKER``), creates that file and SIGKILLs the dask
    worker that started the cell (its parent, or its fork server's) — then waits to die with it; after that it forms
    Newton–Euler's equations."""

    name = "kills_its_worker"
    title = "Newton–Euler whose first attempt kills its dask worker (misbehaves on purpose)"
    equations = ("10.9",)

    def _form(self, robot, backend):
        marker = os.environ["EOMBENCH_TEST_MARKER"]
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return _newton_euler(self, robot, backend)
        worker = psutil.Process(os.getppid())          # the cell's parent: the worker, or the fork server it started
        while "eombench.benchmarks.runner.cell" in " ".join(worker.cmdline()):
            worker = worker.parent()
        os.write(fd, str(worker.pid).encode())
        os.close(fd)
        worker.send_signal(signal.SIGKILL)
        time.sleep(60)
        raise RuntimeError("the worker outlived its SIGKILL")


class ReportsItsProcess(FormationMethod):
    """Forms Newton–Euler's equations and writes its process id, its parent's id and command line, and the number
    of entries in SymPy's caches before and after the formation, to a new file in ``$EOMBENCH_TEST_REPORTS``."""

    name = "reports_its_process"
    title = "Newton–Euler that says which process it runs in"
    equations = ("10.9",)

    def _form(self, robot, backend):
        from sympy.core.cache import CACHE

        def cached() -> int:
            return sum(f.cache_info().currsize for f in CACHE)

        parent = psutil.Process(os.getppid())
        report = {"pid": os.getpid(), "ppid": parent.pid, "parent": " ".join(parent.cmdline()),
                  "sympy_cache": cached()}
        formed = _newton_euler(self, robot, backend)
        report["sympy_cache_after"] = cached()
        path = os.path.join(os.environ["EOMBENCH_TEST_REPORTS"], f"{os.getpid()}.json")
        with open(path, "w") as f:
            json.dump(report, f)
        return formed
