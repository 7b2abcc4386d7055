"""A method is one file: a plugin that lives only in ``tests/plugins/jourdain.py`` — installed as a third-party
package would be (a ``*.dist-info`` with its entry point, on ``PYTHONPATH``), nothing in eombench's sources naming it —
shows in ``methods``, passes ``verify``, is timed and checked by ``bench``, and is explained step by step by
``explain`` and on the teaching page with the steps it declares itself."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from test_bench import CONSOLE_SCRIPT

from eombench.methods.registry import ENTRY_POINT_GROUP
from eombench.reports.demo import default_methods

TESTS = Path(__file__).resolve().parent
JOURDAIN_STEPS = ("Velocities", "Partial velocities", "Virtual power per δq̇^γ")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict:
    """The environment of a machine where the plugin package is installed."""
    site = tmp_path_factory.mktemp("site")
    info = site / "eombench_jourdain-0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: eombench-jourdain\nVersion: 0\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\njourdain = plugins.jourdain\n")
    path = os.pathsep.join(p for p in (str(site), str(TESTS), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path}


def run(env, *args, cwd=None):
    return subprocess.run([CONSOLE_SCRIPT, *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=600)


def test_methods_lists_the_plugin_beside_the_built_ins(installed):
    done = run(installed, "methods", "--json")
    assert done.returncode == 0, done.stderr
    rows = {r["name"]: r for r in json.loads(done.stdout) if r["kind"] == "method"}
    assert set(rows) == {"general_laws", "dalembert", "lagrange", "newton_euler", "kane", "gibbs_appell", "metric",
                         "crba", "jourdain"}
    assert rows["jourdain"]["available"] and rows["jourdain"]["origin"] == "entry point plugins.jourdain"
    assert rows["jourdain"]["title"].startswith("Jourdain's principle")


def test_without_the_plugin_the_page_shows_the_handouts_four_in_its_order():
    assert default_methods() == ["general_laws", "dalembert", "lagrange", "newton_euler"]


def test_verify_checks_the_plugin_like_a_built_in(installed):
    done = run(installed, "verify", "planar_2r", "--methods", "jourdain,newton_euler", "--states", "3", "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert [m["name"] for m in report["methods"]] == ["jourdain", "newton_euler"]
    assert report["pairs"] and all(p["equal"] for p in report["pairs"])
    assert any(c["method"] == "jourdain" and c["ok"] for c in report["identities"])


def test_bench_times_and_checks_the_plugin_in_its_own_cells(installed, tmp_path):
    out = tmp_path / "bench"
    done = run(installed, "bench", "--robots", "planar_2r", "--methods", "jourdain", "--backends", "sympy,symengine",
               "--target", "canonical,tau", "--repeat", "1", "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert {(r["method"], r["backend"], r["target"]) for r in rows} == {
        ("jourdain", b, t) for b in ("sympy", "symengine") for t in ("canonical", "tau")}
    assert all(r["status"] == "ok" and r["equivalent"] is True for r in rows), rows


@pytest.mark.slow      # explain of a plugin through the console script (~9 s): make test-slow
def test_explain_prints_the_steps_the_plugin_declares_then_the_form(installed):
    done = run(installed, "explain", "planar_2r", "--method", "jourdain", "--format", "md")
    assert done.returncode == 0, done.stderr
    headings = [line for line in done.stdout.splitlines() if line.startswith("### ")]
    assert [h.split(". ", 1)[1].split(" (")[0].strip() for h in headings] == [*JOURDAIN_STEPS, "The form"]
    assert headings[-1].endswith("(10.9)")
    assert r"\frac{\partial \dot{\vec r}_{2}}{\partial \dot q_{1}}" in done.stdout     # ∂ṙ_2/∂q̇_1, its own quantity


@pytest.mark.slow      # a demo with five methods (~19 s): make test-slow
def test_the_teaching_page_gives_the_plugin_its_column_after_the_handouts_four(installed, tmp_path):
    done = run(installed, "demo", "--robot", "planar_2r", "--out", str(tmp_path / "demo"))
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines()[0].endswith("five methods, one form (10.9)")
    listed = [line.split()[0] for line in done.stdout.splitlines() if " steps: " in line]
    assert listed == ["general_laws", "dalembert", "lagrange", "newton_euler", "jourdain"]
    assert f"jourdain      3 steps: {'; '.join(JOURDAIN_STEPS)}" in done.stdout
    assert "general_laws = jourdain yes" in done.stdout
    page = (tmp_path / "demo" / "demo.html").read_text(encoding="utf-8")
    assert "Jourdain&#x27;s principle of virtual power" in page and "Partial velocities" in page
    assert "The five methods reduce to the same form (10.9)" in page
