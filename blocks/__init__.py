"""blockrun's block library, one module per block family.

Importing a family's module registers its blocks. `register_all` imports every family: the
registry calls it when it loads the ``blockrun.blocks`` entry point. A family is otherwise
imported only when named (``blockrun.blocks.arithmetic``), so a run whose plan comes from
the compile cache imports only the families its diagram uses.
"""
from __future__ import annotations

import importlib
from types import ModuleType

FAMILIES = ("arithmetic", "continuous", "discrete", "expression", "logic", "routing", "sources", "trigonometric",
            "sensors", "joystick", "quadcopter", "rigidbody", "filters", "trajectory", "vector", "navsensors", "fmu")


def register_all() -> None:
    """Import (and so register) every block family."""
    for name in FAMILIES:
        importlib.import_module(f"{__name__}.{name}")


def __getattr__(name: str) -> ModuleType:  # blockrun.blocks.<family> without importing it first
    if name in FAMILIES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
