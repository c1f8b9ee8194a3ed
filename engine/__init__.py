"""blockrun's engine: load a YAML diagram, compile it once, step it cheaply.

Every name here is imported on first use (PEP 562), so ``import blockrun.engine`` (and the
``blockrun`` command, which lives under it) costs nothing until a name is asked for: the
command sets its thread defaults before numpy loads (engine/app/cli.py), and a block module's
``from blockrun.engine import Block, Port`` imports only the model layer.
"""
from __future__ import annotations

from importlib import import_module
from typing import Any

from .base.version import __version__

# name -> the module (relative to this package) that defines it
_NAMES = {
    **dict.fromkeys(("INHERIT", "Block", "Port", "PortShapes", "ShapeError", "broadcast", "lift"), ".model.block"),
    **dict.fromkeys(("DiagramError", "DiagramWarning", "Location", "SimulationFault"), ".base.errors"),
    **dict.fromkeys(("Bounds", "Length"), ".model.constraints"),
    **dict.fromkeys(("Array", "Boolean", "Integer", "Matrix", "ParamsModel", "PortCount", "Scalar",
                     "ScalarOrVector", "Vector"), ".model.params"),
    "register": ".model.registry",
    "ops": ".model.traceops",
    **dict.fromkeys(("load", "load_text"), ".format.diagram"),
    "compile": ".plan.compiler",
    "start": ".backends",
    "Simulation": ".backends.simulation",
    "FusedSimulation": ".backends.fused",
    **dict.fromkeys(("NumbaSimulation", "BackendUnavailable"), ".backends.numba_backend"),
    "CSimulation": ".backends.c_backend",
}

__all__ = [
    "INHERIT", "Block", "Port", "PortShapes", "ShapeError", "broadcast", "lift", "DiagramError", "DiagramWarning",
    "Location", "SimulationFault", "Bounds", "Length",
    "Array", "Boolean", "Integer", "Matrix", "ParamsModel", "PortCount", "Scalar", "ScalarOrVector", "Vector", "register",
    "ops",
]


def __getattr__(name: str) -> Any:
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'blockrun.engine' has no attribute '{name}'")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value  # the next lookup is an ordinary one
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_NAMES))
