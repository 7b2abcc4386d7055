"""Finding the derivation methods.

Built-in methods are the plugin modules of :mod:`eombench.methods.builtin`, a
folder where nothing else lives (benchopt's habit: one file per plugin, a fixed
class name ``Method``, discovered by listing the folder); third-party methods
come from the entry-point group
``eombench.methods`` (an entry point names a :class:`FormationMethod` subclass
or a module that defines ``Method``).  A plugin that fails to import is kept as
an unavailable entry that carries its error, and the run goes on.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import pkgutil
from dataclasses import dataclass
from functools import lru_cache

from eombench.methods import builtin
from eombench.methods.base import FormationMethod

ENTRY_POINT_GROUP = "eombench.methods"

class UnknownMethodError(LookupError):
    """A method name that is not registered, or a method that cannot be used."""


@dataclass(frozen=True)
class MethodEntry:
    """A registered method, or the placeholder of one that failed to load."""

    name: str
    origin: str                      # "built-in" or "entry point <dist>"
    method: FormationMethod | None = None
    error: str | None = None

    @property
    def available(self) -> bool:
        return self.method is not None

    def describe(self) -> dict:
        base = self.method.describe() if self.method else {"name": self.name, "title": "", "equations": [],
                                                            "own_routes": [], "backends": []}
        return {**base, "origin": self.origin, "available": self.available, "error": self.error}


def _error_text(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}".splitlines()[0]


def _method_from(obj, where: str) -> FormationMethod:
    if inspect.ismodule(obj):
        obj = getattr(obj, "Method", None)
        if obj is None:
            raise TypeError(f"{where} defines no class Method")
    if inspect.isclass(obj) and issubclass(obj, FormationMethod):
        method = obj()
    elif isinstance(obj, FormationMethod):
        method = obj
    else:
        raise TypeError(f"{where} is not a FormationMethod subclass")
    if not method.name:
        raise TypeError(f"{where} has no name")
    return method


def _builtin_entries() -> list[MethodEntry]:
    entries = []
    for info in sorted(pkgutil.iter_modules(builtin.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module_name = f"{builtin.__name__}.{info.name}"
        try:
            method = _method_from(importlib.import_module(module_name), module_name)
            entries.append(MethodEntry(method.name, "built-in", method))
        except Exception as error:  # noqa: BLE001 - a broken plugin must not break the run
            entries.append(MethodEntry(info.name, "built-in", error=_error_text(error)))
    return entries


def _entry_point_entries() -> list[MethodEntry]:
    entries = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        origin = f"entry point {ep.value}"
        try:
            method = _method_from(ep.load(), f"entry point '{ep.name}' ({ep.value})")
            entries.append(MethodEntry(method.name, origin, method))
        except Exception as error:  # noqa: BLE001
            entries.append(MethodEntry(ep.name, origin, error=_error_text(error)))
    return entries


@lru_cache(maxsize=1)
def _discover() -> tuple[MethodEntry, ...]:
    found: dict[str, MethodEntry] = {}
    for entry in _builtin_entries() + _entry_point_entries():
        found.setdefault(entry.name, entry)   # a built-in name wins over a third-party twin
    return tuple(found.values())


def method_entries(refresh: bool = False) -> list[MethodEntry]:
    """Every registered method, available or not."""
    if refresh:
        _discover.cache_clear()
    return list(_discover())


def method_names(available_only: bool = True) -> list[str]:
    return [e.name for e in method_entries() if e.available or not available_only]


def get_method(name: str) -> FormationMethod:
    """The method called ``name``; :class:`UnknownMethodError` if unknown or unavailable."""
    for entry in method_entries():
        if entry.name == name:
            if entry.method is None:
                raise UnknownMethodError(f"method '{name}' is unavailable: {entry.error}")
            return entry.method
    raise UnknownMethodError(f"unknown method '{name}'; known: {', '.join(method_names())}")
