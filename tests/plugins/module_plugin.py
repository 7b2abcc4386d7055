"""A plugin module in the built-in style: it defines ``class Method``; an entry point may name the module."""

from __future__ import annotations

from .wrong_methods import FlippedGravity


class Method(FlippedGravity):
    name = "module_plugin"
    title = "A plugin named by its module"
