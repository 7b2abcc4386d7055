"""The method registry (``methods/registry.py``), the plugin contract (``methods/base.py``),
and how ``verify``
runs each method: a wrong method is named, a broken plugin is listed and skipped, a runaway one is timed out.

Plugins come from ``tests/plugins``: as entry points of the group
``eombench.methods`` (:func:`plugins.use_entry_points` makes
``importlib.metadata`` report them, as for an installed package), or as plugin
files in a folder added to the ``eombench.methods.builtin`` package path (the built-in
discovery lists that package's folders, where nothing but plugins lives).
"""

from __future__ import annotations

import importlib.metadata
import sys
import textwrap
import time
import types
from pathlib import Path

import pytest
import sympy as sp
from plugins import use_entry_points
from plugins.wrong_methods import FlippedGravity, HeavierInOneEquation

import eombench.methods.builtin as methods_package
from eombench.benchmarks.harness.verify import failures, verify
from eombench.methods import registry
from eombench.methods.base import FormationMethod, Formed
from eombench.methods.builtin.newton_euler import Method as NewtonEuler
from eombench.methods.kinematics import coordinates
from eombench.robots.catalogue import get_robot

PLUGINS = dict(
    flipped_gravity="plugins.wrong_methods:FlippedGravity",
    heavier="plugins.wrong_methods:HeavierInOneEquation",
    module_plugin="plugins.module_plugin",
    broken="plugins.broken_plugin",
)

def entry(name: str) -> registry.MethodEntry:
    found = [e for e in registry.method_entries() if e.name == name]
    assert len(found) == 1, [e.name for e in registry.method_entries()]
    return found[0]


# ---------------------------------------------------------------------------
# Built-in methods: the plugin files of the methods folder
# ---------------------------------------------------------------------------

def test_built_in_methods_are_the_plugin_files_of_the_folder_and_every_one_is_a_method():
    """The folder of built-ins holds plugins only: every file in it is an available method, no skip list."""
    folder = Path(methods_package.__path__[0])
    plugin_files = {p.stem for p in folder.glob("*.py") if not p.stem.startswith("_")}
    built_in = [e for e in registry.method_entries(refresh=True) if e.origin == "built-in"]
    assert {e.name for e in built_in} == plugin_files
    assert all(e.available and e.error is None for e in built_in), [(e.name, e.error) for e in built_in]
    assert isinstance(entry("newton_euler").method, NewtonEuler)


@pytest.fixture
def extra_folder(tmp_path, monkeypatch):
    """A second folder of the ``eombench.methods.builtin`` package, holding plugin files written by the test."""
    monkeypatch.setattr(methods_package, "__path__", [*methods_package.__path__, str(tmp_path)])
    registry.method_entries(refresh=True)
    yield tmp_path
    for name in [m for m in sys.modules if m.startswith("eombench.methods.builtin.zz_")]:
        del sys.modules[name]
    registry._discover.cache_clear()


def test_a_plugin_file_is_found_and_a_broken_one_is_listed_with_its_error(extra_folder):
    (extra_folder / "zz_extra.py").write_text(textwrap.dedent("""
        from eombench.methods.builtin.newton_euler import Method as NewtonEuler

        class Method(NewtonEuler):
            name = "zz_extra"
            title = "A plugin file dropped into the methods folder"
    """))
    (extra_folder / "zz_broken.py").write_text("import not_installed_cas  # noqa\n")
    (extra_folder / "zz_no_class.py").write_text("VALUE = 1\n")
    (extra_folder / "_zz_private.py").write_text("raise AssertionError('a private module is not a plugin')\n")
    names = {e.name for e in registry.method_entries(refresh=True)}
    assert {"zz_extra", "zz_broken", "zz_no_class", "newton_euler"} <= names
    assert "_zz_private" not in names
    extra = entry("zz_extra")
    assert (extra.origin, extra.available) == ("built-in", True)
    assert registry.get_method("zz_extra") is extra.method
    broken = entry("zz_broken")
    assert (broken.origin, broken.available, broken.method) == ("built-in", False, None)
    assert broken.error == "ModuleNotFoundError: No module named 'not_installed_cas'"
    assert entry("zz_no_class").error == "TypeError: eombench.methods.builtin.zz_no_class defines no class Method"
    assert "zz_broken" not in registry.method_names()
    assert "zz_broken" in registry.method_names(available_only=False)


# ---------------------------------------------------------------------------
# Entry points
# ---------------------------------------------------------------------------

def test_entry_point_plugins_are_listed_with_their_origin(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    flipped = entry("flipped_gravity")
    assert flipped.available and isinstance(flipped.method, FlippedGravity)
    assert flipped.origin == "entry point plugins.wrong_methods:FlippedGravity"
    assert isinstance(registry.get_method("heavier_in_one_equation"), HeavierInOneEquation)
    from plugins.module_plugin import Method as ModulePlugin  # an entry point may name a module
    assert isinstance(registry.get_method("module_plugin"), ModulePlugin)
    built_in_first = [e.origin == "built-in" for e in registry.method_entries()]
    assert built_in_first == sorted(built_in_first, reverse=True)


def test_a_plugin_that_fails_to_import_is_unavailable_with_its_error(monkeypatch):
    use_entry_points(monkeypatch, **PLUGINS)
    broken = entry("broken")
    assert (broken.available, broken.method, broken.origin) == (False, None, "entry point plugins.broken_plugin")
    assert broken.error == "ImportError: this plugin needs the package 'not_installed_cas'"
    assert broken.describe() == {"name": "broken", "title": "", "equations": [], "backends": [], "own_routes": [],
                                 "origin": broken.origin, "available": False, "error": broken.error}
    assert "broken" not in registry.method_names()
    with pytest.raises(registry.UnknownMethodError, match="method 'broken' is unavailable: ImportError: this plugin"):
        registry.get_method("broken")
    assert entry("newton_euler").available     # the others are untouched


def test_a_loader_error_is_kept_to_its_first_line(monkeypatch):
    """Any object with ``name``, ``value`` and ``load()`` is an entry point to the registry."""
    def load():
        raise RuntimeError("the plugin server is down\nTraceback (most recent call last): ...")

    fake = types.SimpleNamespace(name="remote", value="remote_plugin:Method", load=load)
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda **selection: [fake] if selection.get("group") == registry.ENTRY_POINT_GROUP else [])
    try:
        remote = [e for e in registry.method_entries(refresh=True) if e.name == "remote"]
        assert [(e.available, e.error) for e in remote] == [(False, "RuntimeError: the plugin server is down")]
    finally:
        registry._discover.cache_clear()


def test_an_entry_point_that_is_not_a_method_is_unavailable_and_says_why(monkeypatch):
    use_entry_points(monkeypatch, no_name="plugins.wrong_methods:NoName",
                     an_object="plugins.wrong_methods:NOT_A_METHOD", no_class="plugins:use_entry_points")
    assert entry("no_name").error == ("TypeError: entry point 'no_name' (plugins.wrong_methods:NoName) has no name")
    assert entry("an_object").error == ("TypeError: entry point 'an_object' (plugins.wrong_methods:NOT_A_METHOD) "
                                        "is not a FormationMethod subclass")
    assert not entry("no_class").available


def test_a_built_in_name_wins_over_a_third_party_twin(monkeypatch):
    use_entry_points(monkeypatch, impostor="plugins.wrong_methods:NewtonEulerTwin")
    newton_euler = entry("newton_euler")
    assert newton_euler.origin == "built-in"
    assert type(registry.get_method("newton_euler")) is NewtonEuler


def test_refresh_rediscovers_and_the_cache_otherwise_holds(monkeypatch):
    before = [e.name for e in registry.method_entries()]
    real = importlib.metadata.entry_points
    point = importlib.metadata.EntryPoint("late", "plugins.wrong_methods:FlippedGravity", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda **selection: (
        [point] if selection.get("group") == registry.ENTRY_POINT_GROUP else real(**selection)))
    try:
        assert [e.name for e in registry.method_entries()] == before       # cached
        assert "flipped_gravity" in [e.name for e in registry.method_entries(refresh=True)]
    finally:
        registry._discover.cache_clear()


def test_an_unknown_name_lists_the_known_ones():
    with pytest.raises(registry.UnknownMethodError) as error:
        registry.get_method("nope")
    assert str(error.value).startswith("unknown method 'nope'; known: ")
    assert "newton_euler" in str(error.value)


# ---------------------------------------------------------------------------
# The plugin contract
# ---------------------------------------------------------------------------

class TooFewEquations(FormationMethod):
    name = "too_few"

    def _form(self, robot, backend):
        x = coordinates(backend, robot.dof)
        return Formed(self.name, robot, backend, x, residuals=[x.qdd[0] - x.tau[0]])


class RecordsTheFormationContext(FormationMethod):
    name = "records"

    def _form(self, robot, backend):
        x = coordinates(backend, robot.dof)
        self.kept = 2 * (x.q[0] + x.q[1])
        return Formed(self.name, robot, backend, x, residuals=[x.qdd[g] - x.tau[g] for g in range(robot.dof)])


def test_form_checks_the_number_of_equations():
    with pytest.raises(RuntimeError, match="method 'too_few' formed 1 equations for a robot with 2 coordinates"):
        TooFewEquations().form(get_robot("planar_2r"))


def test_form_times_the_formation_and_keeps_shared_subexpressions():
    method = RecordsTheFormationContext()
    formed = method.form(get_robot("planar_2r"))
    assert formed.seconds >= 0 and formed.method == "records"
    assert isinstance(method.kept, sp.Mul)      # 2*(q1 + q2), not 2*q1 + 2*q2
    assert method.describe() == {"name": "records", "title": "", "equations": [], "own_routes": [],
                                 "backends": ["sympy", "symengine", "casadi"]}


# ---------------------------------------------------------------------------
# 3-5. verify: a wrong method is named, a broken plugin is skipped, a runaway one is timed out
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def planar():
    return get_robot("planar_2r")


def test_verify_names_the_entry_a_wrong_method_gets_wrong(monkeypatch, planar):
    use_entry_points(monkeypatch, **PLUGINS)
    report = verify(planar, ["newton_euler", "flipped_gravity"], states=3, timeout=60)
    assert report["ok"] is False
    assert [(m["name"], m["status"]) for m in report["methods"]] == [("newton_euler", "ok"), ("flipped_gravity", "ok")]
    (pair,) = report["pairs"]
    assert (pair["a"], pair["b"], pair["equal"]) == ("newton_euler", "flipped_gravity", False)
    assert pair["detail"].startswith("Q_1 at state "), pair["detail"]
    assert pair["max_rel_error"] == 2.0                      # Q against −Q
    # Still form (10.9), with every identity: only the comparisons can see it.
    assert all(c["ok"] for c in report["identities"])
    rows = {(e["method"], e["engine"]): e for e in report["engines"]}
    assert {engine for _, engine in rows} == {"pinocchio", "mujoco", "pybullet"}
    for (method, _engine), row in rows.items():
        if method == "newton_euler":
            assert row["ok"], row
        else:
            assert not row["ok"]
            assert row["max_rel"]["g"] == pytest.approx(2.0)      # g against −g
            assert row["max_rel"]["M"] <= 1e-9 and row["max_rel"]["h"] <= 1e-9
    sentences = failures(report)
    assert "methods 'newton_euler' and 'flipped_gravity' disagree: Q_1 at state " in "\n".join(sentences)
    assert sum("'flipped_gravity' disagrees with" in s for s in sentences) == 3
    assert not any("'newton_euler' disagrees" in s for s in sentences)


def test_verify_names_an_asymmetric_metric_and_the_first_wrong_entry(monkeypatch, planar):
    use_entry_points(monkeypatch, **PLUGINS)
    report = verify(planar, ["newton_euler", "heavier_in_one_equation"], states=2, timeout=60, engines=())
    assert report["ok"] is False and report["engines"] == []
    (pair,) = report["pairs"]
    assert pair["detail"].startswith("a_11 at state "), pair["detail"]
    failed = {c["name"]: c["detail"] for c in report["identities"]
              if c["method"] == "heavier_in_one_equation" and not c["ok"]}
    assert failed["a symmetric"].startswith("a_12 = ")
    assert all(c["ok"] for c in report["identities"] if c["method"] == "newton_euler")


def test_verify_of_the_other_methods_runs_with_a_broken_plugin_registered(monkeypatch, planar):
    use_entry_points(monkeypatch, **PLUGINS)
    assert not entry("broken").available
    report = verify(planar, ["newton_euler"], states=2, timeout=60)
    assert report["ok"] is True and failures(report) == []
    with pytest.raises(registry.UnknownMethodError, match="unavailable"):
        verify(planar, ["newton_euler", "broken"], states=2)


def test_a_runaway_formation_is_ended_at_the_time_limit(monkeypatch, planar):
    use_entry_points(monkeypatch, never="plugins.wrong_methods:NeverFinishes")
    start = time.perf_counter()
    report = verify(planar, ["newton_euler", "never_finishes"], states=2, timeout=2, engines=())
    assert time.perf_counter() - start < 10
    status = {m["name"]: m for m in report["methods"]}
    assert status["newton_euler"]["status"] == "ok"
    assert status["never_finishes"]["status"] == "timeout"
    assert status["never_finishes"]["error"] == "did not finish within 2 s"
    assert report["ok"] is False and report["pairs"] == []
    assert "method 'never_finishes' timeout: did not finish within 2 s" in failures(report)


def test_a_failing_or_dying_formation_is_reported_not_raised(monkeypatch, planar):
    use_entry_points(monkeypatch, raises="plugins.wrong_methods:RaisesInFormation",
                     dies="plugins.wrong_methods:DiesInFormation")
    report = verify(planar, ["raises_in_formation", "dies_in_formation", "newton_euler"], states=2, timeout=60,
                    engines=())
    status = {m["name"]: (m["status"], m["error"]) for m in report["methods"]}
    assert status == {
        "raises_in_formation": ("error", "ValueError: this procedure has no equation for a prismatic joint"),
        "dies_in_formation": ("error", "the process died (exit code 3)"),
        "newton_euler": ("ok", "")}
    assert report["ok"] is False
    assert all(c["ok"] for c in report["identities"] if c["method"] == "newton_euler")


def test_verify_reports_residuals_that_cannot_be_reduced_exactly(monkeypatch, planar):
    """A method whose residuals hold ``sin(q̇)`` fails its check by name and is left out of the comparisons."""
    module = types.ModuleType("velocity_sine_plugin")

    class VelocitySine(FormationMethod):
        name = "velocity_sine"

        def _form(self, robot, backend):
            formed = NewtonEuler()._form(robot, backend)
            E = list(formed.residuals)
            E[1] = E[1] + backend.sin(formed.coordinates.qd[0])
            return Formed(self.name, robot, backend, formed.coordinates, E)

    module.Method = VelocitySine
    monkeypatch.setitem(sys.modules, "velocity_sine_plugin", module)
    use_entry_points(monkeypatch, sine="velocity_sine_plugin")
    report = verify(planar, ["newton_euler", "velocity_sine"], states=2, timeout=60, engines=())
    assert report["ok"] is False and report["pairs"] == []
    failed = [c for c in report["identities"] if not c["ok"]]
    assert [c["method"] for c in failed] == ["velocity_sine"]
    assert failed[0]["detail"].startswith("E_2 at state 0 (q = ")
