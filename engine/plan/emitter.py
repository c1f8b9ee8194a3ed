"""The block author's `Emitter`: what a hand-written ``emit_output(e, p)`` writes its code through.

Generated code is derived from a block's numpy methods (engine/plan/tracegen.py). A block
whose output cannot be traced (a table search: `Timeline`, a scripted `Joystick`) declares
why (`Block.not_traced`) and may write its output code by hand instead::

    def emit_output(self, e, p):
        k = e.let(count_le(e.cells(p.edges[:1]), e.t))     # a local, used several times
        e.out(0, [pick(e.cells(p.values[:, :, 0]), k)])

Code is Python text: a *cell* is an expression (a string) for one element of a signal, a
Python float in scalar code, an (N,) numpy array in batch code. What an emitter has:

=====================  ==============================================================================
``e.t``                the time this output is computed at, an expression (``t``, or a solver
                       stage's time) [s]
``e.batch``            True in batch code (cells are (N,) arrays: a cell made of literals and ``t``
                       only must be widened, e.g. ``np.full(N, cell)``), False in scalar code
``e.cells(array)``     the cells of a bound array of constants of shape (N, ...), one per element
                       (row-major): a literal where it is the same for every instance of the batch
``e.let(expr)``        ``expr`` assigned to a fresh local; returns the local's name
``e.out(j, cells)``    the cells of output port j; one cell is broadcast to the port's size
=====================  ==============================================================================

Returning ``NotImplemented`` from ``emit_output`` (e.g. for params that vary per instance)
makes the generated code call the block's numpy method instead. Only outputs are written by
hand: a block's derivative, update and projection are always traced or called.
"""
from __future__ import annotations

from typing import Any, Protocol, Sequence

import numpy as np


class CodeWriter(Protocol):
    """What an `Emitter` needs of the code generator (engine/plan/codegen.py)."""

    batch: bool

    def constant(self, column: np.ndarray) -> str: ...

    def fresh(self) -> str: ...

    def emit(self, code: str) -> None: ...


class Emitter:
    """Cells in, code lines out, for one block's hand-written ``emit_output`` (see the module
    docstring for what each member means)."""

    def __init__(self, writer: CodeWriter, t: str) -> None:
        self._w = writer
        self.batch = writer.batch
        self.t = t
        self.results: dict[str, list[str]] = {}   # 'out0', 'out1', ...: the cells given to `out`

    def cells(self, array: Any) -> list[str]:
        """Cells of a bound array of constants (N, *shape): literals where uniform over the batch."""
        a = np.asarray(array)
        n = a.shape[0] if a.ndim else 1
        cols = a.reshape(n, -1) if a.ndim else a.reshape(1, 1)
        return [self._w.constant(cols[:, j]) for j in range(cols.shape[1])]

    def let(self, expr: str) -> str:
        """Assign `expr` to a fresh local and return its name (to use it several times)."""
        name = self._w.fresh()
        self._w.emit(f"{name} = {expr}")
        return name

    def out(self, j: int, cells: Sequence[str]) -> None:
        """The cells of output port `j` (one cell: the same for every element of the port)."""
        self.results[f"out{j}"] = list(cells)
