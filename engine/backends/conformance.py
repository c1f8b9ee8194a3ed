"""Backend agreement for block types: one diagram of generated inputs, run on every backend.

Each block type gets smooth generated inputs of its ports' shapes and dtypes (sines in
(0.1, 0.9); a bool input is a sine compared with 0.5) and its class's `example` params; all
the cases run together in one diagram, 20 RK4 steps, on the interpreter, fused scalar code
(N = 1), fused batch code (N = 3, per-instance inputs), numba, C, and C on the batch (each
instance on the scalar C, its inputs' params read per instance). Every output must equal
the interpreter's bit for bit, or within the block's declared ``max_ulps``. A block declared
`not_traced` without hand-written emitters is called through numpy by fused code and is
refused by numba and C, so they run without it.

`disagreements` is what ``tests/engine/test_conformance.py`` checks for every registered type,
and what `blockrun.engine.testing.assert_backends_agree` checks for a third-party block.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..format.diagram import load_text
from ..base.errors import DiagramError
from ..model import registry
from ..model.block import Block
from ..plan.codegen import generate
from ..plan.compiler import compile
from .fused import FusedSimulation
from .numba_backend import NumbaSimulation
from .simulation import Simulation

#: Per-instance offsets of every generated input in the batch run.
BATCH = (0.0, -0.05, 0.05)
BACKENDS = ("fused scalar", "fused batch", "numba", "c", "c batch")


def calls_numpy(cls: type[Block]) -> bool:
    """Whether generated code calls the block's numpy methods (declared `not_traced`, no
    hand-written `emit_output`)."""
    return bool(cls.not_traced) and not hasattr(cls, "emit_output")


def _source(name: str, shape: tuple, dtype: str, seed: int) -> dict:
    """Blocks generating a smooth input in (0.1, 0.9) of `shape` (bool: its sign against 0.5)."""
    n = shape[0] if shape else 1
    amp = [0.4 - 0.05 * j for j in range(n)] if shape else 0.4
    bias = [0.5] * n if shape else 0.5
    blocks = {name: {"type": "Sine", "amplitude": amp, "bias": bias, "frequency": 1.3 + 0.7 * seed,
                     "phase": 0.4 * seed}}
    if dtype == "bool":
        blocks[name + "_b"] = {"type": "Compare", "op": ">", "constant": 0.5, "inputs": [name]}
    return blocks


def _doc(blocks: dict, record: dict) -> str:
    return json.dumps({"blockrun": 1, "name": "conformance", "simulation": {"t_end": 0.2, "dt": 0.01,
                       "solver": "rk4"}, "blocks": blocks, "record": record})


def _case(type_name: str, cls: type[Block], shape: tuple, index: int) -> dict | None:
    """The blocks that test `type_name` with undeclared input shapes set to `shape`, or None
    if the block does not compile so."""
    params = dict(cls.example)
    blk = cls(cls.Params.model_validate(params))
    blocks, wires = {}, {}
    for i, port in enumerate(blk.input_ports()):
        src = f"in{index}_{i}"
        blocks.update(_source(src, port.shape if port.shape is not None else shape,
                              "bool" if port.dtype == "bool" else "float", index + i))
        wires[port.name] = src + "_b" if port.dtype == "bool" else src
    name = f"blk{index}"
    blocks[name] = {"type": type_name, **params, **({"inputs": wires} if wires else {})}
    record = {f"{name}.{port.name}": f"{name}.{port.name}" for port in blk.output_ports()}
    try:
        compile(load_text(_doc(blocks, record), "<conformance>"))
    except DiagramError:
        return None
    return {"blocks": blocks, "record": record, "type": type_name}


def cases(type_names: Iterable[str]) -> list[dict]:
    """Test cases of the block types: scalar and vector-of-3 inputs where each compiles, else
    a vector of 4; none for a type whose `example` compiles with neither."""
    out, index = [], 0
    for type_name in type_names:
        cls = registry.get(type_name)
        if cls is None:
            raise KeyError(f"unknown block type {type_name!r}: is its package installed (entry point "
                           "group 'blockrun.blocks')?")
        if cls.conformance_exempt:  # declared, with its reason: its own tests cover the backends
            continue
        found = [c for c in (_case(type_name, cls, shape, index + k) for k, shape in enumerate(((), (3,))))
                 if c is not None]
        out += found or [c for c in [_case(type_name, cls, (4,), index)] if c is not None]
        index += 2  # unique block names even where only the vector case compiles
    return out


def plan_of(case_list: list[dict], batch: bool = False) -> Any:
    """The compiled diagram of `case_list` (with N = 3 per-instance inputs when `batch`)."""
    blocks, record = {}, {}
    for c in case_list:
        blocks.update(c["blocks"])
        record.update(c["record"])
    over = None
    if batch:
        over = [{f"{b}.bias": (np.asarray(spec["bias"]) + d).tolist() for b, spec in blocks.items()
                 if b.startswith("in") and spec["type"] == "Sine"} for d in BATCH]
    return compile(load_text(_doc(blocks, record), "<conformance>"), batch=over)


def ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Units in the last place between float64 arrays (0 where both are the same NaN or equal)."""
    ia, ib = (np.where(v.view(np.int64) < 0, np.int64(-2**63) - v.view(np.int64), v.view(np.int64))
              for v in (np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)))
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return np.where(same, 0, np.abs(ia.astype(object) - ib.astype(object)).astype(float))


def _compare(ref: Any, out: Any, case_list: list[dict], backend: str) -> list[str]:
    found = []
    if not np.array_equal(ref.time, out.time):
        return [f"{backend}: the recorded times differ from the interpreter's"]
    for c in case_list:
        cls = registry.get(c["type"])
        for col in c["record"]:
            a, b = np.asarray(ref.column(col)), np.asarray(out.column(col))
            if a.dtype == bool or b.dtype == bool:
                worst = float(np.sum(a.astype(bool) != b.astype(bool)))
            else:
                worst = float(ulps(a.astype(float), b.astype(float)).max(initial=0))
            if worst > cls.max_ulps:
                found.append(f"{c['type']} {col} on {backend}: {worst:g} ulps (declared {cls.max_ulps})")
    return found


def runs(case_list: list[dict], numba_cache: Path | None = None, with_numba: bool = True,
         c_cache: Path | None = None, with_c: bool = True) -> dict[str, tuple]:
    """backend -> (interpreter recording, backend recording, the cases it ran); numba runs
    (with its cache in `numba_cache`, default the user's cache folder) unless `with_numba` is
    false, and C likewise (`c_cache`, `with_c`), on the cases they can run."""
    single, batch = plan_of(case_list), plan_of(case_list, batch=True)
    ref1, ref3 = Simulation(single).run(), Simulation(batch).run()
    out = {"fused scalar": (ref1, FusedSimulation(single).run(), case_list),
           "fused batch": (ref3, FusedSimulation(batch, generate(batch, batch=True)).run(), case_list)}
    numba_cases = [c for c in case_list if not calls_numpy(registry.get(c["type"]))]
    if with_numba and numba_cases:
        numba_plan = plan_of(numba_cases)
        out["numba"] = (Simulation(numba_plan).run(), NumbaSimulation(numba_plan, cache_dir=numba_cache).run(),
                        numba_cases)
    c_cases = [c for c in numba_cases if not c_refuses(c)]
    if with_c and c_cases:
        from .c_backend import CSimulation
        c_plan, c_batch = plan_of(c_cases), plan_of(c_cases, batch=True)
        out["c"] = (Simulation(c_plan).run(), CSimulation(c_plan, cache_dir=c_cache).run(), c_cases)
        out["c batch"] = (Simulation(c_batch).run(), CSimulation(c_batch, cache_dir=c_cache).run(), c_cases)
    return out


def c_refuses(case: dict) -> str:
    """Why the C generator has no code for `case`'s block ("" when it has): the C backend runs
    the traced code of numba's cases that it can translate (docs/fmi.md, limitations)."""
    from ..plan.ccode import CUnavailable, generate_c
    try:
        generate_c(plan_of([case]))
    except CUnavailable as exc:
        return str(exc)
    return ""


def disagreements(ran: dict[str, tuple], backend: str) -> list[str]:
    """Every output of `backend` that differs from the interpreter by more than its block allows."""
    if backend not in ran:
        return []
    ref, out, case_list = ran[backend]
    return _compare(ref, out, case_list, backend)
