"""The results store: one append per row, what survives a crash, a full disk, the lock, readers beside a writer."""

from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import time
from pathlib import Path

import pytest
from plugins import install_entry_points
from test_bench import CONSOLE_SCRIPT, eombench

from eombench.benchmarks.results.analysis import complete_cells
from eombench.benchmarks.results.load import load_results
from eombench.benchmarks.results.store import Store, StoreError, StoreWriteError, encode, load, read_records
from eombench.benchmarks.runner.store_timing import bench_row, written_bytes


def _fill(folder: Path, count: int, start: int = 0) -> bytes:
    """``count`` rows written as any earlier eombench wrote them (whole lines); the bytes written."""
    data = b"".join(encode(bench_row(i)) for i in range(start, start + count))
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "results.jsonl", "ab") as f:
        f.write(data)
    return data


# ---------------------------------------------------------------------------
# O(1): an append writes its row and nothing else
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("already", [0, 10, 3000])
def test_an_append_writes_exactly_its_own_line_whatever_the_store_holds(tmp_path, already):
    _fill(tmp_path, already)
    with Store(tmp_path) as store:
        row = bench_row(already)
        before = written_bytes()
        store.append(row)
        written = written_bytes() - before
    assert written == len(encode(row))                  # not the file: the whole-file rewrite wrote ~2 kB × rows
    rows, problems = read_records(tmp_path / "results.jsonl")
    assert len(rows) == already + 1 and not problems and rows[-1]["robot"] == f"chain:{already}"


def test_a_store_written_by_an_earlier_eombench_loads_and_resumes(tmp_path):
    old = [{"schema": 1, "robot": "planar_2r", "method": "newton_euler", "backend": "sympy", "repetition": r,
            "status": "ok", "finished": "2026-01-01T00:00:00+00:00"} for r in range(2)]   # no target, no signal
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in old))
    frame = load(tmp_path)
    assert len(frame) == 2 and list(frame.repetition) == [0, 1] and frame.attrs["problems"] == []
    with Store(tmp_path) as store:
        assert set(store.done()) == {("planar_2r", "newton_euler", "sympy", r, "canonical") for r in range(2)}
        store.append({**old[0], "repetition": 2})
        assert not store.repaired
    assert len(load(tmp_path)) == 3


# ---------------------------------------------------------------------------
# A torn last row: skipped by readers with a message, set aside by the next writer
# ---------------------------------------------------------------------------


def test_a_torn_last_row_is_skipped_by_readers_and_set_aside_by_the_next_run(tmp_path):
    kept = _fill(tmp_path, 3)
    torn = encode(bench_row(3))[:700]                       # a run killed in the middle of its write
    with open(tmp_path / "results.jsonl", "ab") as f:
        f.write(torn)
    rows, problems = read_records(tmp_path / "results.jsonl")
    assert len(rows) == 3 and len(problems) == 1
    assert "the last line is an incomplete row (700 bytes" in problems[0] and "killed while writing" in problems[0]
    frame = load_results(tmp_path)                     # what eombench report reads
    assert len(frame) == 3 and frame.attrs["problems"] == problems

    with Store(tmp_path) as store:
        assert len(store.repaired) == 1 and ".results.jsonl.torn" in store.repaired[0]
        assert (tmp_path / "results.jsonl").read_bytes() == kept       # cut back to the last complete row
        store.append(bench_row(3))
    assert (tmp_path / ".results.jsonl.torn").read_bytes() == torn + b"\n"   # nothing thrown away
    rows, problems = read_records(tmp_path / "results.jsonl")
    assert [r["robot"] for r in rows] == [f"chain:{i}" for i in range(4)] and not problems


def test_a_whole_last_row_without_its_newline_is_kept(tmp_path):
    data = _fill(tmp_path, 2)
    (tmp_path / "results.jsonl").write_bytes(data[:-1])             # the "\n" of the last row is missing
    with Store(tmp_path) as store:
        assert not store.repaired
        store.append(bench_row(2))
    rows, problems = read_records(tmp_path / "results.jsonl")
    assert len(rows) == 3 and not problems and not (tmp_path / ".results.jsonl.torn").exists()


def test_damage_inside_the_file_is_named_by_line_and_the_rest_is_read(tmp_path):
    lines = [encode(bench_row(i)) for i in range(3)]
    (tmp_path / "results.jsonl").write_bytes(lines[0] + b"\x00\x00\x00garbage\n" + lines[2])
    rows, problems = read_records(tmp_path / "results.jsonl")
    assert [r["robot"] for r in rows] == ["chain:0", "chain:2"]
    assert len(problems) == 1 and "line 2 is not a JSON row" in problems[0]


# ---------------------------------------------------------------------------
# A full disk: one line, the store as it was
# ---------------------------------------------------------------------------


def test_a_full_disk_mid_row_leaves_the_store_as_it_was(tmp_path, monkeypatch):
    before = _fill(tmp_path, 5)
    real_write = os.write

    def full_disk(fd, data):                           # the kernel takes part of the row, then the disk is full
        if len(data) > 100:
            real_write(fd, bytes(data[:len(data) // 2]))
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with Store(tmp_path) as store:
        monkeypatch.setattr(os, "write", full_disk)
        with pytest.raises(StoreWriteError) as caught:
            store.append(bench_row(5))
        monkeypatch.undo()
    message = str(caught.value)
    assert "No space left on device" in message and "ENOSPC" in message and "\n" not in message
    assert "the store is as it was before this row" in message and "rerun the same command" in message
    assert (tmp_path / "results.jsonl").read_bytes() == before


@pytest.mark.slow      # two bench runs to the file-size limit (~15 s): make test-slow
def test_a_run_that_hits_a_file_size_limit_ends_at_once_in_one_line_and_the_rerun_completes_it(tmp_path, monkeypatch):
    """A real failing write: the kernel's file-size limit (``RLIMIT_FSIZE``) cuts the store's growth
    after about one more row, as a full disk would.  A cell that would hang for minutes runs beside: the
    failure must stop it, not wait for it."""
    install_entry_points(tmp_path / "site", monkeypatch, hangs="plugins.faulty_methods:Hangs")
    monkeypatch.setenv("EOMBENCH_TEST_HANG_S", "600")
    out = tmp_path / "store"
    first = eombench("bench", "--robots", "planar_2r", "--methods", "newton_euler", "--backends", "casadi",
                     "--target", "canonical", "--repeat", "1", "--out", str(out), "--quiet")
    assert first.returncode == 0, first.stderr
    store = out / "results.jsonl"
    before = store.read_bytes()
    limit = len(before) + len(before) * 3 // 2        # room for one more row and a half
    args = ["bench", "--robots", "planar_2r", "--backends", "casadi", "--target", "canonical", "--repeat", "4",
            "--out", str(out), "--quiet"]

    def limited():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    start = time.perf_counter()
    full = subprocess.run([CONSOLE_SCRIPT, *args, "--methods", "newton_euler,hangs", "--jobs", "2"],
                          capture_output=True, text=True, timeout=600, preexec_fn=limited)
    assert time.perf_counter() - start < 120          # the hanging cell was stopped, not waited for
    assert full.returncode == 2, full.stderr
    errors = [line for line in full.stderr.splitlines() if "cannot add a row" in line]
    assert len(errors) == 1 and "File too large" in errors[0] and "Traceback" not in full.stderr
    after = store.read_bytes()
    assert after.startswith(before) and after.endswith(b"\n") and len(after) <= limit
    rows, problems = read_records(store)
    assert len(rows) == 2 and not problems             # the row that fitted, whole; none half-written

    rerun = eombench(*args, "--methods", "newton_euler")
    assert rerun.returncode == 0, rerun.stderr
    rows, problems = read_records(store)
    keys = [(r["robot"], r["method"], r["backend"], r["repetition"]) for r in rows]
    assert not problems and sorted(keys) == [("planar_2r", "newton_euler", "casadi", r) for r in range(4)]


# ---------------------------------------------------------------------------
# One writer, many readers
# ---------------------------------------------------------------------------


def test_two_writers_cannot_open_one_store_but_a_reader_can_read_beside_the_writer(tmp_path):
    _fill(tmp_path, 2)
    with Store(tmp_path) as store:
        with pytest.raises(StoreError, match="another eombench run is writing to this folder"):
            Store(tmp_path).__enter__()
        store.append(bench_row(2))
        with open(store.path, "ab") as f:          # a row the writer is in the middle of
            f.write(encode(bench_row(3))[:300])
        report = eombench("report", str(tmp_path), "--out", str(tmp_path / "report"), timeout=300)
        assert report.returncode == 0, report.stderr
        assert "the last line is an incomplete row" in report.stderr + report.stdout
        assert len(load(tmp_path)) == 3


# ---------------------------------------------------------------------------
# Evaluation cells written whole, or run again
# ---------------------------------------------------------------------------


def test_an_evaluation_cell_cut_short_by_a_crash_is_not_counted_done():
    whole = [{"robot": "ur5", "method": "lagrange", "backend": "sympy", "run_id": "a", "cell_rows": 3}] * 3
    cut = [{"robot": "iiwa", "method": "lagrange", "backend": "sympy", "run_id": "b", "cell_rows": 3}] * 2
    old = [{"robot": "puma560", "method": "lagrange", "backend": "sympy", "run_id": "c"}]   # before cell_rows
    assert complete_cells(whole + cut + old) == {("ur5", "lagrange", "sympy"), ("puma560", "lagrange", "sympy")}
    rerun = [{**r, "run_id": "d"} for r in whole]
    assert ("iiwa", "lagrange", "sympy") in complete_cells(cut + [{**r, "robot": "iiwa"} for r in rerun])
