"""Test-only derivation plugins, and a way to register them as entry points without installing anything.

:func:`use_entry_points` makes ``importlib.metadata.entry_points`` report the
given entry points in the group ``eombench.methods`` (exactly what an installed
third-party package would declare in its ``pyproject.toml``) and gives the
registry a fresh discovery cache; both are undone with ``monkeypatch``, so the
real registry is back after the test.  Entry points are real
:class:`importlib.metadata.EntryPoint` objects: ``load()`` imports the module
named by the value, as for an installed plugin.
"""

from __future__ import annotations

import functools
import importlib.metadata

from eombench.methods import registry


def use_entry_points(monkeypatch, **points: str) -> list[importlib.metadata.EntryPoint]:
    """Register ``name="module:attribute"`` entry points in the group ``eombench.methods`` for one test."""
    fake = [importlib.metadata.EntryPoint(name, value, registry.ENTRY_POINT_GROUP) for name, value in points.items()]
    real = importlib.metadata.entry_points

    def entry_points(**selection):
        if selection.get("group") == registry.ENTRY_POINT_GROUP:
            return importlib.metadata.EntryPoints(fake)
        return real(**selection)

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    # A fresh cache for this test; monkeypatch restores the original one (and its cached discovery) afterwards.
    monkeypatch.setattr(registry, "_discover", functools.lru_cache(maxsize=1)(registry._discover.__wrapped__))
    return fake


def install_entry_points(folder, monkeypatch, **points: str) -> None:
    """Register entry points in the group ``eombench.methods`` for this process *and its children*: an
    installed distribution's metadata (``*.dist-info`` with ``entry_points.txt``) in ``folder``, and
    ``folder`` and this tests folder on ``PYTHONPATH`` — how a third-party package is seen by the cells,
    which run in fresh processes (and on dask workers started after the call)."""
    import os
    from pathlib import Path

    info = Path(folder) / "eombench_test_plugins-0.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: eombench-test-plugins\nVersion: 0\n")
    (info / "entry_points.txt").write_text(
        f"[{registry.ENTRY_POINT_GROUP}]\n" + "".join(f"{name} = {value}\n" for name, value in points.items()))
    tests = str(Path(__file__).resolve().parent.parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(folder), tests, os.environ.get("PYTHONPATH"))
                                                     if p))
    use_entry_points(monkeypatch, **points)
