"""The supervisor: starts a cell's process (``python -m eombench.benchmarks.runner.cell``, or forked by this
process's fork server: :class:`ForkServer`, opt-in, :data:`FORK_SERVER_VARIABLE`) and watches it — its phases,
their time limits, its memory — on any worker (threads or dask), and says how it ended."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import psutil

from eombench.benchmarks.results.store import StoreError
from eombench.benchmarks.runner.protocol import OUT_OF_MEMORY, PHASE_MARKER, RESULT_MARKER, STARTUP_TIMEOUT
from eombench.benchmarks.runner.provenance import package_folders

_LIVE: set = set()            # the cell processes this process watches now


_LIVE_LOCK = threading.Lock()


def stop_cells() -> None:
    """Kill every cell process this process is watching, with the processes it started (a run that must end now:
    its store failed)."""
    with _LIVE_LOCK:
        for proc in _LIVE:
            _kill_tree(proc, _descendants(proc.pid))


def _descendants(pid: int) -> list[psutil.Process]:
    """The processes ``pid`` started and theirs (a compiler and its ``cc1``), as they are now."""
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.Error:
        return []


def _kill_tree(proc, descendants: list[psutil.Process]) -> None:
    """SIGKILL the cell ``proc`` and ``descendants``.  A compiler the cell runs is in a process group of its own
    (:func:`~eombench.benchmarks.codegen.build.run_group`) and does not die with the cell: it is killed here by
    name, or it would go on compiling, taking a core and gigabytes, while the next cell runs."""
    try:
        proc.kill()
    except OSError:
        pass
    for child in descendants:
        try:
            child.kill()                  # psutil checks the process is still the one it saw (no reused pid)
        except psutil.Error:
            pass


class Terminated(KeyboardInterrupt):
    """The run's process was sent ``SIGTERM`` (raised in its main thread by :func:`cells_end_with_the_run`)."""


@contextlib.contextmanager
def cells_end_with_the_run(running: dict):
    """A run that ends early ends its cells with it: the cells of ``running`` (future to cell) not started never
    start, and those running are stopped with the processes they started, before the error goes on.  It ends so on
    a row the store cannot take (:class:`~eombench.benchmarks.results.store.StoreWriteError`: a full disk), on
    Ctrl-C, and on ``SIGTERM`` (caught here while the run lasts, when it runs in the main thread; the process then
    ends by that signal, as it would have).  Without this the pool would wait for every running cell to end by
    itself, and a cell's compiler, in a process group of its own, would outlive the run."""
    terminate = threading.current_thread() is threading.main_thread()
    if terminate:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    except (StoreError, KeyboardInterrupt) as error:
        for future in running:
            future.cancel()
        stop_cells()
        if isinstance(error, Terminated):
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)
        raise
    finally:
        if terminate:
            signal.signal(signal.SIGTERM, previous)


def _raise_terminated(signum, frame):
    raise Terminated()


def execute(spec: dict, timeout: float, memory_mb: float, check_timeout: float | None = None,
            startup_timeout: float = STARTUP_TIMEOUT, on_event: Callable[[dict], None] | None = None) -> dict:
    """Run ``python -m eombench.benchmarks.runner.cell`` on ``spec`` under the limits; the child's result
    (or ``timeout``/``memory``/``error``) with ``wall_s`` and ``startup_s``.  Runs on any worker:
    threads or dask.

    The cell tells its phases as they happen (:mod:`eombench.benchmarks.runner.cell`): start-up, formation,
    check.  Each phase has its own time limit — ``startup_timeout``, ``timeout`` (the formation
    alone) and ``check_timeout`` (check and counting) — and the memory limit holds throughout.  A
    cell killed in its check phase keeps its formation (``status`` ``ok``, its times) and the
    counts it had sent; only its ``check_status`` says ``timeout`` or ``memory``.  The memory limit
    is also the cell's own hard limit (``memory_mb`` goes in its spec): an allocation it refuses is
    ``memory`` too.  A process that ends without a result and was not stopped here is ``error`` with
    the ``signal`` that killed it, or ``memory`` if its last words say an allocation failed.  ``on_event`` is
    called (on the watching thread) with each phase line as the watch reads it: ``{"phase": "formation"}``,
    ``{"phase": "check", …}``, ``{"step": …}`` — what a verb shows of a cell while it runs.
    """
    check_timeout = timeout if check_timeout is None else check_timeout
    start = time.perf_counter()
    server = _fork_server()
    proc = server.start() if server is not None else None
    if proc is None:
        proc = subprocess.Popen([sys.executable, "-m", "eombench.benchmarks.runner.cell"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parent = proc.parent if isinstance(proc, ForkedCell) else os.getpid()
    spec = {**spec, "parent": parent, "memory_mb": memory_mb}        # the cell arms its own hard limit too
    with _LIVE_LOCK:
        _LIVE.add(proc)
    try:
        return _watch(proc, spec, start, timeout, memory_mb, check_timeout, startup_timeout, on_event)
    finally:
        with _LIVE_LOCK:
            _LIVE.discard(proc)


# ---------------------------------------------------------------------------
# The fork server (cell.serve): a fresh process per cell without its imports
# ---------------------------------------------------------------------------

FORK_SERVER_VARIABLE = "EOMBENCH_FORK_SERVER"
"""``1`` in the environment: fork every cell from the fork server instead of starting it as
``python -m eombench.benchmarks.runner.cell`` (its own interpreter and imports, the default).

Off by default because a forked cell does not time its formation as a fresh interpreter does: it writes to
pages it shares with the server, and each first write is a copy-on-write fault inside the timed formation.
Measured on puma560 and planar_2r (τ, 5 repetitions each, a quiet machine): a few milliseconds more per
formation — ×1.5 to ×2.8 on the millisecond formations of SymEngine, ×1.0 to ×1.4 on the others.  It saves
~0.5 s of start-up a cell (0.6 → 0.1 s): for runs whose times are not the point."""


class ForkedCell:
    """A cell forked by the fork server, watched as a ``Popen`` is: ``stdin``, ``stdout``, ``stderr``, ``pid``,
    ``poll``, ``kill``, ``wait``, ``returncode`` (the server reaps it and says how it ended)."""

    def __init__(self, server: ForkServer, pid: int, stdin, stdout, stderr):
        self.server, self.pid, self.parent = server, pid, server.proc.pid
        self.stdin, self.stdout, self.stderr = stdin, stdout, stderr
        self._returncode: int | None = None

    @property
    def returncode(self) -> int | None:
        if self._returncode is None:
            self._returncode = self.server.returncode(self.pid)
        return self._returncode

    def poll(self) -> int | None:
        return self.returncode

    def kill(self) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def wait(self) -> int:
        if self._returncode is None:
            self._returncode = self.server.wait(self.pid)
        return self._returncode


class ForkServer:
    """One ``python -m eombench.benchmarks.runner.cell --fork-server`` of this process: it has imported what every
    cell imports, and forks each cell on request (:func:`~eombench.benchmarks.runner.cell.serve`).  It dies with
    this process; a server that died is replaced by the next request."""

    def __init__(self, key):
        self.key = key
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.proc = subprocess.Popen([sys.executable, "-m", "eombench.benchmarks.runner.cell", "--fork-server",
                                      str(theirs.fileno())], pass_fds=[theirs.fileno()], stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        theirs.close()
        self.sock = ours
        self.alive = True
        self.changed = threading.Condition()
        self.pids: dict[int, int | None] = {}             # request -> pid (None: refused)
        self.ended: dict[int, int] = {}                   # pid -> exit code
        self.live: set[int] = set()
        self.requests = 0
        threading.Thread(target=self._listen, daemon=True).start()

    def _listen(self) -> None:
        while True:
            try:
                message = self.sock.recv(4096)
            except OSError:
                message = b""
            with self.changed:
                if not message:                           # the server died: so did its children
                    self.alive = False
                    for pid in self.live:
                        self.ended.setdefault(pid, -signal.SIGKILL)
                    self.changed.notify_all()
                    return
                reply = json.loads(message)
                if "id" in reply:
                    self.pids[reply["id"]] = reply["pid"]
                else:
                    self.ended[reply["pid"]] = reply["returncode"]
                    self.live.discard(reply["pid"])
                self.changed.notify_all()

    def start(self) -> ForkedCell | None:
        """A forked cell with pipes for its stdin, stdout and stderr, or ``None`` if the server cannot give one."""
        pipes = [os.pipe() for _ in range(3)]
        theirs = [pipes[0][0], pipes[1][1], pipes[2][1]]
        ours = [pipes[0][1], pipes[1][0], pipes[2][0]]
        with self.changed:
            self.requests += 1
            request = self.requests
        try:
            socket.send_fds(self.sock, [json.dumps({"id": request}).encode()], theirs)
        except OSError:
            for fd in theirs + ours:
                os.close(fd)
            return None
        for fd in theirs:
            os.close(fd)
        with self.changed:
            self.changed.wait_for(lambda: request in self.pids or not self.alive, timeout=STARTUP_TIMEOUT)
            pid = self.pids.pop(request, None)
            if pid is not None:
                self.live.add(pid)
        if pid is None:
            for fd in ours:
                os.close(fd)
            return None
        return ForkedCell(self, pid, os.fdopen(ours[0], "w"), os.fdopen(ours[1], "r"), os.fdopen(ours[2], "r"))

    def returncode(self, pid: int) -> int | None:
        """The exit code of the ended child ``pid`` (told once: it is forgotten here), else ``None``."""
        with self.changed:
            return self.ended.pop(pid, None)

    def wait(self, pid: int) -> int:
        with self.changed:
            self.changed.wait_for(lambda: pid in self.ended)
            return self.ended.pop(pid)

    def close(self) -> None:
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass


_SERVERS: list = []
_SERVERS_LOCK = threading.Lock()


def _sources_stamp() -> tuple:
    """The newest modification of eombench's sources (every folder of :func:`package_folders`): a server that
    imported older code is not used."""
    newest = 0.0
    for folder, _, files in (entry for root in package_folders() for entry in os.walk(root)):
        for name in files:
            if name.endswith((".py", ".cpp")):
                newest = max(newest, os.stat(os.path.join(folder, name)).st_mtime)
    return (newest,)


def _fork_server() -> ForkServer | None:
    """This process's fork server for the current environment and sources (started on first use), or ``None``
    where cells are not forked (the default: :data:`FORK_SERVER_VARIABLE`; no ``fork``; the server cannot start)."""
    if os.environ.get(FORK_SERVER_VARIABLE, "0") != "1" or not hasattr(os, "fork") or not hasattr(socket, "send_fds"):
        return None
    key = (sys.executable, tuple(sorted(os.environ.items())), os.getcwd(), _sources_stamp())
    with _SERVERS_LOCK:
        server = _SERVERS[0] if _SERVERS else None
        if server is None or server.key != key or not server.alive:
            if server is not None:
                server.close()
            _SERVERS[:] = []
            try:
                server = ForkServer(key)
            except OSError:
                return None
            _SERVERS.append(server)
        return server


def _watch(proc, spec: dict, start: float, timeout: float, memory_mb: float, check_timeout: float,
           startup_timeout: float, on_event: Callable[[dict], None] | None = None) -> dict:
    """:func:`execute`'s watch over one started cell process."""
    proc.stdin.write(json.dumps(spec))
    proc.stdin.close()
    events: list[tuple[float, dict]] = []          # (arrival, phase line), appended by the reader thread
    result_lines: list[str] = []
    stderr_chunks: list[str] = []

    def on_line(line: str) -> None:
        if line.startswith(PHASE_MARKER):
            events.append((time.perf_counter(), json.loads(line[len(PHASE_MARKER):])))
        elif line.startswith(RESULT_MARKER):
            result_lines.append(line[len(RESULT_MARKER):])

    readers = [_read_lines(proc.stdout, on_line), _drain(proc.stderr, stderr_chunks)]
    watched = psutil.Process(proc.pid)
    phase, phase_start, formed, counted, seen = "startup", start, None, {}, 0
    limits = {"startup": startup_timeout, "formation": timeout, "check": check_timeout}
    killed, peak = None, 0.0
    tree: list[psutil.Process] = []          # the cell's descendants (its compilers), looked up every TREE_POLL_S
    tree_seen = float("-inf")

    def advance() -> None:
        nonlocal phase, phase_start, formed, seen
        while seen < len(events):
            arrival, event = events[seen]
            seen += 1
            if on_event is not None and "partial" not in event:
                on_event(event)
            if "partial" in event:
                counted.update(event["partial"])
            elif event.get("phase") == "formation":
                phase, phase_start = "formation", arrival
            elif event.get("phase") == "check":
                phase, phase_start, formed = "check", arrival, event.get("formed", {})

    while proc.poll() is None:
        advance()
        if time.perf_counter() - phase_start > limits[phase]:
            killed = "timeout"
        else:
            if time.perf_counter() - tree_seen > TREE_POLL_S:
                tree, tree_seen = _descendants(proc.pid), time.perf_counter()
            rss = _resident_mb([watched, *tree])
            peak = max(peak, rss)
            if rss > memory_mb:
                killed = "memory"
        if killed:
            tree = _descendants(proc.pid) or tree
            break
        time.sleep(0.05)
    _kill_tree(proc, tree)                   # a cell killed here, or what one that ended (killed from outside) left
    proc.wait()
    for r in readers:
        r.join()
    advance()
    wall = time.perf_counter() - start
    startup = next((t - start for t, e in events if e.get("phase") == "formation"), None)
    timing = {"wall_s": wall, "startup_s": startup}
    if killed and phase == "check":
        limit = (f"the time limit of the check, {check_timeout:g} s" if killed == "timeout"
                 else f"the memory limit of {memory_mb:g} MB ({peak:.0f} MB resident, the cell and its compilers)")
        return {**formed, **counted, **timing, "status": "ok", "check_status": killed,
                "check_s": time.perf_counter() - phase_start, "check_peak_rss_mb": peak,
                "check": f"the check and counting ran past {limit}; the formation had finished"}
    if killed == "timeout" and phase == "startup":
        return {**timing, "status": "error", "check_status": "skipped",
                "error": f"the cell's start-up (interpreter, imports, loading the robot) took longer than "
                         f"{startup_timeout:g} s; the formation never began"}
    if killed == "timeout":
        return {**timing, "status": "timeout", "check_status": "skipped",
                "error": f"killed after the time limit of {timeout:g} s on the formation (the equations and the "
                         "target's terms; start-up and check not counted)"}
    if killed == "memory":
        return {**timing, "status": "memory", "check_status": "skipped", "peak_rss_mb": peak,
                "error": f"killed at {peak:.0f} MB resident (the cell and the processes it started) during the "
                         f"{phase}, over the memory limit of {memory_mb:g} MB"}
    if result_lines:
        result = json.loads(result_lines[-1])
        result.update(timing)
        return result
    return {**timing, **_no_result(proc.returncode, "".join(stderr_chunks), phase, peak, memory_mb)}


TREE_POLL_S = 0.5
"""How often the watch looks up the cell's descendants (a scan of every process: not at each 50 ms poll)."""


def _resident_mb(processes: list[psutil.Process]) -> float:
    """The resident size of ``processes`` together, in MB: the cell and the compilers it runs (GCC takes 3 GB on
    talos's Coriolis matrix, and those are the cell's gigabytes under ``--memory``); one that ended counts 0."""
    total = 0
    for process in processes:
        try:
            total += process.memory_info().rss
        except psutil.Error:
            pass
    return total / 2 ** 20


def _no_result(returncode: int, stderr: str, phase: str, peak: float, memory_mb: float) -> dict:
    """The row of a cell whose process ended without a result and was not killed by a limit of this run:
    out of memory (an allocation the hard limit refused, seen in its last words), or killed by a signal
    from outside (a user, the kernel's out-of-memory killer), or a crash."""
    last = next((line.strip() for line in reversed(stderr.splitlines()) if line.strip()), "")
    if any(words in stderr for words in ("MemoryError", *OUT_OF_MEMORY)):
        return {"status": "memory", "check_status": "skipped", "peak_rss_mb": peak,
                "error": f"the cell's process ran out of memory during the {phase} at the hard memory limit "
                         f"(--memory {memory_mb:g} MB; {peak:.0f} MB resident when last polled): {last}"}
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        why = (" (a user, or the kernel's out-of-memory killer)" if name == "SIGKILL" else "")
        return {"status": "error", "check_status": "skipped", "signal": name, "peak_rss_mb": peak or None,
                "error": f"the cell's process was killed by {name} from outside eombench{why} during the {phase}, "
                         f"at {peak:.0f} MB resident when last polled; no limit of this run was reached"
                         + (f"; its last words: {last}" if last else "")}
    return {"status": "error", "check_status": "skipped",
            "error": f"the cell's process ended with exit code {returncode} and no result"
                     + (f": {last}" if last else "")}


def _drain(stream, chunks: list):
    thread = threading.Thread(target=lambda: chunks.extend(iter(lambda: stream.read(65536), "")), daemon=True)
    thread.start()
    return thread


def _read_lines(stream, on_line: Callable[[str], None]):
    """A thread that hands each line of ``stream`` to ``on_line`` as it arrives."""
    def read():
        for line in stream:
            on_line(line.rstrip("\n"))

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread


__all__ = ["FORK_SERVER_VARIABLE", "ForkServer", "ForkedCell", "Terminated", "cells_end_with_the_run", "execute",
           "stop_cells"]
