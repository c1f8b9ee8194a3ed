"""The block model: typed ports, a params model and pure compute functions.

A block class declares its ports, a pydantic `Params` model and, if it has
state, its continuous and/or discrete state. Its compute methods are pure:

    output(t, u, x, xd, p)      -> the output array (one output) or a tuple of them
    derivative(t, u, x, xd, p)  -> dx/dt, same shape as x           (continuous state)
    update(t, u, x, xd, p)      -> next discrete state xd            (discrete state)

``t`` is the time in seconds; ``u`` is the tuple of input arrays; ``x`` and ``xd``
are the block's continuous and discrete state (``None`` when absent); ``p`` is
the bound parameter namespace from `bind` (it also carries the batch size, the base step and the
port shapes compile resolved: ``p.batch_size``, ``p.base_dt``, ``p.in_shapes``, ``p.out_shapes``).
Compile never writes into a block: what a block learns at compile reaches it through the
arguments of `bind` and then through ``p``. Every array carries a leading batch
axis of size N: a scalar port is ``(N,)``, a vector port ``(N, n)``; numeric
params are bound as float arrays of shape ``(N, *param_shape)``. A block keeps no
mutable state of its own: the engine owns every state vector.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, ClassVar, Sequence

import numpy as np

from ..base import names
from .dtypes import DTYPES, NUMPY_DTYPES  # noqa: F401 - where blocks have always found them
from .params import ParamsModel

Shape = tuple
#: `sample_time()` value meaning "the diagram's base step dt".
INHERIT = -1.0


@dataclass(frozen=True)
class Port:
    """A typed port. `shape` None means inferred at compile time; `feedthrough`
    (inputs only) says whether the block's outputs read this input directly; `unit` is the
    physical unit of the values, e.g. "m" or "rad/s": on an output, what it carries ("" when
    it depends on what is connected, see `Block.unit_from_inputs`); on an input, what it
    expects ("" for any), so that a wire bringing another unit is warned about at compile."""

    name: str
    dtype: str = "float"
    shape: Shape | None = None
    feedthrough: bool = True
    description: str = ""
    unit: str = ""

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise TypeError(f"Port {self.name!r}: dtype must be one of {DTYPES}, not {self.dtype!r}")
        trouble = names.problem(names.IDENTIFIER, self.name)
        if trouble is not None:  # ports appear in references 'block.port' and in generated code
            raise TypeError(f"Port {self.name!r}: a port name {names.rule(names.IDENTIFIER)}: {trouble}")


@dataclass(frozen=True)
class PortShapes:
    """The shapes compile resolved for one block: one per input port and one per output port,
    in port order (``()`` a scalar, ``(n,)`` a vector of n). `Block.bind` receives it."""

    inputs: tuple[Shape, ...]
    outputs: tuple[Shape, ...]


#: Names the engine puts on every bound namespace (so no params field may take them).
BOUND_NAMES = ("batch_size", "base_dt", "in_shapes", "out_shapes")


class ShapeError(ValueError):
    """Raised by `Block.infer_shapes` when inputs do not fit; names the port."""

    def __init__(self, message: str, port: str = "", hint: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.port = port
        self.hint = hint


def broadcast(*shapes: Shape) -> Shape:
    """Broadcast of scalar `()` and vector `(n,)` shapes; raises ValueError if they differ."""
    out: Shape = ()
    for s in shapes:
        if s == () or s == out:
            continue
        if out == ():
            out = s
            continue
        raise ValueError(f"shapes {out} and {s} do not match")
    return out


def lift(a: np.ndarray, ndim: int) -> np.ndarray:
    """Right-pad a batch array with singleton axes to `ndim` dimensions.

    A scalar port arrives as ``(N,)``; combined with a vector ``(N, n)`` it must become
    ``(N, 1)``, or numpy would broadcast it along the batch axis (silently wrong if N == n).
    """
    return a.reshape(a.shape + (1,) * (ndim - a.ndim))


def shape_text(shape: Shape | None) -> str:
    if shape is None:
        return "unknown"
    return "scalar" if shape == () else f"vector of {shape[0]}" if len(shape) == 1 else f"array {shape}"


class Block:
    """Base class of every block. Subclasses are checked when they are defined."""

    #: Name used in YAML ``type:``; defaults to the class name.
    type_name: ClassVar[str] = ""
    #: Library family (sources, arithmetic, trigonometric, logic, continuous, discrete, routing, ...).
    family: ClassVar[str] = "misc"
    inputs: ClassVar[tuple[Port, ...]] = ()
    outputs: ClassVar[tuple[Port, ...]] = ()
    Params: ClassVar[type[ParamsModel]] = ParamsModel
    #: Numeric params that broadcast elementwise against the first output: they are bound
    #: right-padded with singleton axes so that ``p.gain * u`` works for scalar and vector ports.
    broadcast_params: ClassVar[tuple[str, ...]] = ()
    #: True for blocks whose value is defined per step: evaluated once per step (at t_k) and
    #: held over the solver's intermediate stages. Sources whose value may jump (Step, a
    #: scripted Joystick) and Derivative (whose held value the solvers integrate exactly).
    holds_within_step: ClassVar[bool] = False
    #: Parameters for the reference's example when the defaults are not a valid block.
    example: ClassVar[dict] = {}
    #: Params that the block's own `bind` and validators only copy or cast (a noise seed), or
    #: check as `runtime_bounds` says, beyond their declared `Bounds`: exported code may read them
    #: at run time (FMU parameters, engine/app/fmi/tunable.py). Other params of a block with its
    #: own `bind` or model validators stay compiled in.
    runtime_params: ClassVar[tuple[str, ...]] = ()
    #: Set on structural blocks (Inport, Outport, Subsystem) handled by the engine itself.
    structural: ClassVar[bool] = False
    #: Inputs whose unit the outputs without a declared unit carry, when those inputs agree
    #: (routing, holds, saturations, sums: a Demux of positions in m gives m); () for none.
    unit_from_inputs: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.type_name or "type_name" not in cls.__dict__:
            cls.type_name = cls.__name__
        where = f"block class {cls.__module__}.{cls.__qualname__}"
        if not (cls.__doc__ or "").strip():
            raise TypeError(f"{where} needs a docstring saying what it computes (formula, ports, units)")
        if not (isinstance(cls.Params, type) and issubclass(cls.Params, ParamsModel)):
            raise TypeError(f"{where}: Params must be a subclass of blockrun.engine.ParamsModel")
        for attr in ("inputs", "outputs"):
            ports = getattr(cls, attr)
            if not isinstance(ports, tuple) or not all(isinstance(p, Port) for p in ports):
                raise TypeError(f"{where}: {attr} must be a tuple of Port(...)")
        for name in BOUND_NAMES:
            if name in cls.Params.model_fields:
                raise TypeError(f"{where}: a parameter may not be called '{name}' (the engine puts the batch "
                                "size, the base step and the port shapes on the bound namespace under the names "
                                + ", ".join(BOUND_NAMES) + ")")
        for name in cls.broadcast_params:
            if name not in cls.Params.model_fields:
                raise TypeError(f"{where}: broadcast_params names '{name}', which is not a field of Params")
        if cls.max_ulps and not cls.ulps_reason.strip():
            raise TypeError(f"{where} sets max_ulps = {cls.max_ulps}: say why in ulps_reason")
        for m in ("emit_derivative", "emit_update", "emit_project"):
            if m in cls.__dict__:
                raise TypeError(f"{where} defines {m}: only an output is written by hand (emit_output); "
                                "derivatives, updates and projections are traced from the numpy methods")
        if "emit_output" in cls.__dict__ and not cls.not_traced.strip() and "untraced_reason" not in cls.__dict__:
            raise TypeError(f"{where} writes emit_output by hand: generated code is derived from the "
                            "numpy methods; if they cannot be traced, say why in not_traced = '<reason>'")
        overrides = lambda m: getattr(cls, m) is not getattr(Block, m)  # noqa: E731
        if overrides("derivative") and not overrides("state_shape"):
            raise TypeError(f"{where} defines derivative() but not state_shape(): "
                            "say the shape of its continuous state")
        if overrides("update") and not overrides("dstate_shape"):
            raise TypeError(f"{where} defines update() but not dstate_shape(): "
                            "say the shape of its discrete state")
        if overrides("dstate_shape") and not overrides("update"):
            raise TypeError(f"{where} has a discrete state but no update(): a stateless block "
                            "defines neither; a discrete block defines both")
        if overrides("state_shape") and not overrides("derivative"):
            raise TypeError(f"{where} has a continuous state but no derivative()")
        for m in ("output", "derivative", "update"):
            if overrides(m):
                params = list(inspect.signature(getattr(cls, m)).parameters)
                if params[:6] != ["self", "t", "u", "x", "xd", "p"]:
                    raise TypeError(f"{where}.{m} must have the signature (self, t, u, x, xd, p)")
        for m, wanted in _SIGNATURES.items():
            if overrides(m) and len(inspect.signature(getattr(cls, m)).parameters) != len(wanted):
                raise TypeError(f"{where}.{m} must have the signature ({', '.join(wanted)}): "
                                f"{_SIGNATURE_WHY[m]}")

    def __init__(self, params: ParamsModel) -> None:
        self.params = params

    # -- structure (may depend on params) -------------------------------------------------------

    def input_ports(self) -> tuple[Port, ...]:
        """The input ports; override when their number depends on params (e.g. Sum's signs)."""
        return type(self).inputs

    def output_ports(self) -> tuple[Port, ...]:
        return type(self).outputs

    def infer_shapes(self, in_shapes: Sequence[Shape | None]) -> list[Shape | None]:
        """Output shapes from input shapes (None = not known yet).

        Default: an output with a declared shape has it; the others take the
        broadcast of all inputs and of the `broadcast_params`.
        """
        outs = []
        for port in self.output_ports():
            if port.shape is not None:
                outs.append(port.shape)
                continue
            if any(s is None for s in in_shapes):
                outs.append(None)
                continue
            shapes = list(in_shapes) + [self.param_shape(n) for n in self.broadcast_params]
            try:
                outs.append(broadcast(*shapes))
            except ValueError:
                names = [p.name for p in self.input_ports()] + list(self.broadcast_params)
                desc = ", ".join(f"{n}: {shape_text(s)}" for n, s in zip(names, shapes))
                raise ShapeError(f"shapes do not match ({desc})", "",
                                 "give all inputs and vector params the same length, or use scalars") from None
        return outs

    def fallback_shapes(self) -> list[Shape | None]:
        """Output shapes when inputs are unknown (inside a feedback loop); None = cannot tell."""
        return [None for _ in self.output_ports()]

    def param_shape(self, name: str) -> Shape:
        return np.shape(getattr(self.params, name))

    def state_shape(self, p: Any) -> Shape | None:
        """Shape of the continuous state, or None for none; `p` is the bound namespace (after
        `bind`: ``p.out_shapes[0]`` is the first output's shape)."""
        return None

    def initial_state(self, p: Any) -> Any:
        """Initial continuous state, broadcastable to ``(N, *state_shape)``."""
        return 0.0

    def dstate_shape(self, p: Any) -> Shape | None:
        """Shape of the discrete state, or None for none; `p` as for `state_shape`."""
        return None

    def initial_dstate(self, p: Any) -> Any:
        return 0.0

    def host_input(self) -> Port | None:
        """A value the embedding host sets between steps (``Simulation.set_input(path, v)``),
        or None. A block with a host input has no diagram inputs: ``output`` receives the host
        value as ``u[0]`` (shape ``(N, *port.shape)``). `Inport` and a Joystick driven by the host
        use this."""
        return None

    def host_default(self, p: Any) -> Any:
        """The host input's value until the host sets one (broadcast to ``(N, *shape)``)."""
        return 0.0

    def sample_time(self) -> float | None:
        """Sample time in seconds, `INHERIT` (-1) for the base step, or None for continuous.

        A *continuous* block (None) computes its outputs at every solver stage; if it also has
        a discrete state, `update` runs once per step. A *sampled* block computes its outputs
        only at its sample hits (at t_k, before any state changes) and they hold in between;
        its `update` runs at the same hits.
        """
        return None

    def bind(self, values: dict[str, np.ndarray], n: int, dt: float, shapes: PortShapes) -> SimpleNamespace:
        """Turn params into the namespace `p` of the compute functions (once, at compile).

        `values` holds each numeric field as a float array ``(n, *shape)`` (one row per
        batch instance); other fields come from `self.params`. `n` is the batch size, `dt`
        the base step in seconds and `shapes` the resolved port shapes; they are also put on
        the namespace as ``p.batch_size``, ``p.base_dt``, ``p.in_shapes`` and ``p.out_shapes``
        (tuples of shapes; names no params field may take). A ValueError raised here becomes a
        located diagram error: at the block, or at a param's line when the exception has an
        attribute ``param`` naming it, with the hint in its attribute ``hint`` (see `param_error`).
        """
        ns = SimpleNamespace(batch_size=n, base_dt=dt, in_shapes=tuple(shapes.inputs),
                             out_shapes=tuple(shapes.outputs))
        for name in type(self).Params.model_fields:
            setattr(ns, name, values.get(name, getattr(self.params, name)))
        rank = len(shapes.outputs[0]) if shapes.outputs else 0
        for name in self.broadcast_params:
            arr = getattr(ns, name)
            setattr(ns, name, arr.reshape(arr.shape + (1,) * (rank + 1 - arr.ndim)))
        return ns

    # -- compute (pure) ------------------------------------------------------------------------

    def output(self, t: float, u: tuple, x: Any, xd: Any, p: Any) -> Any:
        raise NotImplementedError

    def derivative(self, t: float, u: tuple, x: Any, xd: Any, p: Any) -> Any:
        raise NotImplementedError

    def update(self, t: float, u: tuple, x: Any, xd: Any, p: Any) -> Any:
        raise NotImplementedError

    def project(self, x: Any, p: Any) -> Any:
        """Map a continuous state back into its admissible set after each step (default: none)."""
        return x

    @property
    def has_project(self) -> bool:
        """Whether `project` can change a state of this instance; the engine calls it only then
        (default: False). A block that overrides `project` overrides this too."""
        return False

    #: Why generated code cannot be derived from this block's numpy methods (engine/model/trace.py),
    #: e.g. "searches a table" or "reads a counter-based random stream"; "" (the default) means
    #: it is derived. A block that sets it is called through its numpy methods by the fused
    #: backend (and is refused by numba) unless it writes its output code by hand (``emit_output``).
    not_traced: ClassVar[str] = ""

    def runtime_bounds(self, name: str) -> list:
        """The checks this block's validators make of its `runtime_params` entry `name` beyond the
        field's declared `Bounds`, as `Bounds` an exported FMU checks at run time (default none)."""
        return []

    def untraced_reason(self, p: Any) -> str:
        """Why this instance's code cannot be derived (default: the class's `not_traced`);
        override when it depends on params, e.g. only a noisy sensor cannot be traced."""
        return type(self).not_traced
    #: How many units in the last place generated code may differ from the interpreter on this
    #: block's outputs (the registry-driven conformance test holds every block to it), and why:
    #: e.g. scalar code uses the math module, whose tan may round differently from numpy's.
    max_ulps: ClassVar[int] = 0
    ulps_reason: ClassVar[str] = ""
    #: Why the registry-driven conformance test (engine/backends/conformance.py) cannot build
    #: this block from its `example` params alone, e.g. "needs an .fmu file"; its own tests then
    #: run it on the backends. "" (the default): the conformance test runs it.
    conformance_exempt: ClassVar[str] = ""
    #: Why a plan using this block is never kept in the compile cache
    #: (engine/backends/compilecache.py), e.g. "it reads an .fmu file the cache key does not
    #: cover". "" (the default): it may be cached.
    not_cached: ClassVar[str] = ""

    # -- documentation -------------------------------------------------------------------------

    @classmethod
    def summary(cls) -> str:
        """The docstring's first paragraph, on one line."""
        para = inspect.cleandoc(cls.__doc__ or "").split("\n\n")[0]
        return " ".join(para.split())


#: The signatures `Block.__init_subclass__` holds overrides to, and why they take what they take.
_SIGNATURES = {"bind": ("self", "values", "n", "dt", "shapes"), "state_shape": ("self", "p"),
               "dstate_shape": ("self", "p")}
_SIGNATURE_WHY = {
    "bind": "compile hands the resolved port shapes to bind (shapes.inputs, shapes.outputs) and never "
            "writes them into the block; call super().bind(values, n, dt, shapes)",
    "state_shape": "the shapes compile resolved are on the bound namespace (p.out_shapes[0]), not on the block",
    "dstate_shape": "the shapes compile resolved are on the bound namespace (p.out_shapes[0]), not on the block",
}


def param_error(param: str, message: str, hint: str = "") -> ValueError:
    """A ValueError for `Block.bind` that the compiler locates at `param`'s line, with a hint."""
    exc = ValueError(message)
    exc.param = param  # type: ignore[attr-defined]
    exc.hint = hint  # type: ignore[attr-defined]
    return exc
