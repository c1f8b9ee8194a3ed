"""A harness for testing blocks against hand-computed values (for library and
third-party block authors alike).

    b = BlockUnderTest("Gain", gain=2.0)            # scalar input by default
    assert b.output(3.0) == 6.0
    b = BlockUnderTest("Gain", gain=2.0, in_shapes=[(3,)])
    BlockUnderTest.batch_invariant("Gain", [{"gain": 1}, {"gain": 2}, {"gain": 3}],
                                   inputs=[[1.0], [2.0], [3.0]])
    assert_backends_agree("Gain")      # interpreter, fused scalar and batch code, numba

Inputs and results are given without the batch axis; `output_batch` and friends
take and return arrays with it.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .model import registry
from .model.block import NUMPY_DTYPES, Block, PortShapes
from .model.params import numeric_fields


def _block_class(kind: str | type[Block]) -> type[Block]:
    if isinstance(kind, str):
        cls = registry.get(kind)
        if cls is None:
            raise KeyError(f"unknown block type {kind!r}")
        return cls
    return kind


class BlockUnderTest:
    """One block with validated params and resolved shapes, callable on plain values."""

    def __init__(self, kind: str | type[Block], params: dict | Sequence[dict] | None = None, *,
                 in_shapes: Sequence[tuple] | None = None, dt: float = 1e-3, **kw: Any) -> None:
        self.cls = _block_class(kind)
        if params is None or isinstance(params, dict):
            plist = [dict(params or {}, **kw)]
        else:
            plist = [dict(p, **kw) for p in params]
        self.models = [self.cls.Params.model_validate(p) for p in plist]
        self.n = len(self.models)
        self.block = self.cls(self.models[0])
        ports = self.block.input_ports()
        self.in_shapes = [tuple(s) for s in in_shapes] if in_shapes is not None else [() for _ in ports]
        if len(self.in_shapes) != len(ports):
            raise ValueError(f"{self.cls.type_name} has {len(ports)} inputs, got {len(self.in_shapes)} shapes")
        out = self.block.infer_shapes(list(self.in_shapes))
        if any(s is None for s in out):
            raise ValueError(f"{self.cls.type_name}: output shapes not inferred: {out}")
        self.out_shapes = list(out)
        values = {}
        for name in numeric_fields(self.cls.Params):
            raw = [getattr(m, name) for m in self.models]
            if any(r is None for r in raw):
                if not all(r is None for r in raw):
                    raise ValueError(f"param {name!r} is None in some instances but not others")
                continue  # unset optional param: not bound, as in the compiler
            values[name] = np.stack([np.asarray(r, dtype=float) for r in raw])
        numeric = set(numeric_fields(self.cls.Params))
        for m in self.models[1:]:
            for name in self.cls.Params.model_fields:
                if name not in numeric and getattr(m, name) != getattr(self.models[0], name):
                    raise ValueError(f"non-numeric param {name!r} differs between batch instances")
        self.p = self.block.bind(values, self.n, dt, PortShapes(tuple(self.in_shapes), tuple(out)))
        self.state_shape = self.block.state_shape(self.p)
        self.dstate_shape = self.block.dstate_shape(self.p)
        self.dt = dt

    # -- batched (arrays carry the batch axis) ---------------------------------------------------

    def _inputs(self, inputs: Sequence[Any]) -> tuple:
        ports = self.block.input_ports()
        if len(inputs) != len(ports):
            raise ValueError(f"{self.cls.type_name} takes {len(ports)} inputs, got {len(inputs)}")
        out = []
        for port, shape, value in zip(ports, self.in_shapes, inputs):
            dtype = NUMPY_DTYPES.get(port.dtype, np.float64)
            arr = np.asarray(value, dtype=dtype)
            out.append(np.array(np.broadcast_to(arr, (self.n, *shape))))
        return tuple(out)

    def _state(self, value: Any, shape: tuple | None) -> Any:
        if shape is None:
            return None
        return np.array(np.broadcast_to(np.asarray(value, dtype=float), (self.n, *shape)))

    def initial_state_batch(self) -> Any:
        return self._state(self.block.initial_state(self.p), self.state_shape)

    def initial_dstate_batch(self) -> Any:
        return self._state(self.block.initial_dstate(self.p), self.dstate_shape)

    def _check(self, result: Any, shapes: Sequence[tuple], what: str) -> tuple:
        results = result if isinstance(result, tuple) else (result,)
        if len(results) != len(shapes):
            raise AssertionError(f"{what} returned {len(results)} arrays, expected {len(shapes)}")
        for r, s in zip(results, shapes):
            if np.shape(r) != (self.n, *s):
                raise AssertionError(f"{what} returned shape {np.shape(r)}, expected {(self.n, *s)}")
        return results

    def output_batch(self, *inputs: Any, t: float = 0.0, x: Any = None, xd: Any = None) -> tuple:
        x = self._state(x, self.state_shape) if x is not None else self.initial_state_batch()
        xd = self._state(xd, self.dstate_shape) if xd is not None else self.initial_dstate_batch()
        res = self.block.output(t, self._inputs(inputs), x, xd, self.p)
        return self._check(res, self.out_shapes, f"{self.cls.type_name}.output")

    def derivative_batch(self, *inputs: Any, t: float = 0.0, x: Any = None, xd: Any = None) -> np.ndarray:
        x = self._state(x, self.state_shape) if x is not None else self.initial_state_batch()
        xd = self._state(xd, self.dstate_shape) if xd is not None else self.initial_dstate_batch()
        res = self.block.derivative(t, self._inputs(inputs), x, xd, self.p)
        return self._check(res, [self.state_shape], f"{self.cls.type_name}.derivative")[0]

    def update_batch(self, *inputs: Any, t: float = 0.0, x: Any = None, xd: Any = None) -> np.ndarray:
        x = self._state(x, self.state_shape) if x is not None else self.initial_state_batch()
        xd = self._state(xd, self.dstate_shape) if xd is not None else self.initial_dstate_batch()
        res = self.block.update(t, self._inputs(inputs), x, xd, self.p)
        return self._check(res, [self.dstate_shape], f"{self.cls.type_name}.update")[0]

    # -- single instance (no batch axis) ----------------------------------------------------------

    def output(self, *inputs: Any, t: float = 0.0, x: Any = None, xd: Any = None) -> Any:
        """Outputs of instance 0 without the batch axis (a tuple when there are several)."""
        res = [r[0] for r in self.output_batch(*inputs, t=t, x=x, xd=xd)]
        return res[0] if len(res) == 1 else tuple(res)

    def derivative(self, *inputs: Any, t: float = 0.0, x: Any = None, xd: Any = None) -> Any:
        return self.derivative_batch(*inputs, t=t, x=x, xd=xd)[0]

    def update(self, *inputs: Any, t: float = 0.0, x: Any = None, xd: Any = None) -> Any:
        return self.update_batch(*inputs, t=t, x=x, xd=xd)[0]

    def initial_state(self) -> Any:
        s = self.initial_state_batch()
        return None if s is None else s[0]

    def initial_dstate(self) -> Any:
        s = self.initial_dstate_batch()
        return None if s is None else s[0]

    # -- batch invariance ---------------------------------------------------------------------------

    @classmethod
    def batch_invariant(cls, kind: str | type[Block], params: Sequence[dict], inputs: Sequence[Sequence[Any]],
                        *, in_shapes: Sequence[tuple] | None = None, t: float = 0.0,
                        x: Sequence[Any] | None = None, xd: Sequence[Any] | None = None) -> None:
        """Assert that a batch of N instances equals N single runs (outputs, derivative, update)."""
        n = len(params)
        batch = cls(kind, list(params), in_shapes=in_shapes)
        stacked = [np.stack([np.asarray(inputs[i][j]) for i in range(n)]) for j in range(len(inputs[0]))]
        xb = None if x is None else np.stack([np.asarray(v, dtype=float) for v in x])
        xdb = None if xd is None else np.stack([np.asarray(v, dtype=float) for v in xd])

        def per_instance(fn_name: str) -> None:
            bres = getattr(batch, fn_name + "_batch")(*stacked, t=t, x=xb, xd=xdb)
            bres = bres if isinstance(bres, tuple) else (bres,)
            for i in range(n):
                single = cls(kind, params[i], in_shapes=in_shapes)
                sres = getattr(single, fn_name + "_batch")(*[np.asarray(v) for v in inputs[i]], t=t,
                                                            x=None if x is None else x[i],
                                                            xd=None if xd is None else xd[i])
                sres = sres if isinstance(sres, tuple) else (sres,)
                for b, s in zip(bres, sres):
                    np.testing.assert_array_equal(b[i], s[0], err_msg=f"{fn_name}: instance {i}")

        per_instance("output")
        if batch.state_shape is not None:
            per_instance("derivative")
        if batch.dstate_shape is not None:
            per_instance("update")


def assert_backends_agree(*type_names: str, numba: bool = True) -> None:
    """Run the block types on generated inputs (their class's `example` params) on the
    interpreter, fused scalar code, fused batch code and, with `numba`, numba, as
    tests/engine/test_conformance.py does for every registered type; raise AssertionError
    naming every output that differs from the interpreter by more than its block's `max_ulps`."""
    from .backends import conformance
    found = conformance.cases(type_names)
    missing = sorted(set(type_names) - {c["type"] for c in found})
    if missing:
        raise AssertionError(f"{missing}: no generated inputs (scalar, vector of 3 or 4) compile with the "
                             "class's `example` params: give the class an `example` that does")
    ran = conformance.runs(found, with_numba=numba)
    problems = [p for backend in conformance.BACKENDS for p in conformance.disagreements(ran, backend)]
    if problems:
        raise AssertionError("\n".join(problems))
