"""blockrun's engine: load a YAML diagram, compile it once, step it cheaply."""
from __future__ import annotations

from .model.block import INHERIT, Block, Port, PortShapes, ShapeError, broadcast, lift
from .base.errors import DiagramError, DiagramWarning, Location, SimulationFault
from .model.constraints import Bounds, Length
from .model.params import Array, Boolean, Integer, Matrix, ParamsModel, PortCount, Scalar, ScalarOrVector, Vector
from .model.registry import register
from .model.traceops import ops

__all__ = [
    "INHERIT", "Block", "Port", "PortShapes", "ShapeError", "broadcast", "lift", "DiagramError", "DiagramWarning",
    "Location", "SimulationFault", "Bounds", "Length",
    "Array", "Boolean", "Integer", "Matrix", "ParamsModel", "PortCount", "Scalar", "ScalarOrVector", "Vector", "register",
    "ops",
]


def __getattr__(name: str):  # lazy: keeps `import blockrun.engine` light for block modules
    if name in ("load", "load_text"):
        from .format import diagram
        return getattr(diagram, name)
    if name == "compile":
        from .plan.compiler import compile
        return compile
    if name == "start":
        from .backends import start
        return start
    if name == "Simulation":
        from .backends.simulation import Simulation
        return Simulation
    if name == "FusedSimulation":
        from .backends.fused import FusedSimulation
        return FusedSimulation
    if name in ("NumbaSimulation", "BackendUnavailable"):
        from .backends import numba_backend
        return getattr(numba_backend, name)
    raise AttributeError(name)
