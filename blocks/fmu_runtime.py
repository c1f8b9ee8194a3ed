"""The FMU block's instances: FMPy co-simulation slaves, one per batch row, and their states.

A block keeps no hidden state (engine/model/block.py), but an FMU's state is opaque: it lives
in the FMU. So the FMU block's discrete state (owned by the engine, like every block's) holds
the outputs of the last communication step and a *token*, an integer naming the FMU state
those outputs belong to. `FmuRuntime` keeps, per batch row, the FMU instance, the token its
internal state is at, and the FMU states (``fmi2GetFMUstate``) of the last `KEPT_STATES`
tokens and of token 0 (right after initialisation). A step from a token the instance is not
at (after ``restore``, ``reset``, the run driver's replay of a chunk, or another simulation of
the same plan) first sets the FMU back to that token's state (``fmi2SetFMUstate``), so the
engine's snapshots, restores and replays work on FMU blocks as on any other. An FMU that
cannot get and set its state can go back only to token 0 (it is instantiated again); going
back elsewhere is a located runtime error.

The FMU is extracted once per block into a private temporary folder; instances are
terminated and freed, and the folder removed, when the plan that holds them is garbage
collected or the interpreter exits (`weakref.finalize`). FMPy is imported only here, lazily.
"""
from __future__ import annotations

import itertools

import shutil
import tempfile
import weakref
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

#: FMU states kept per instance besides the initial one: more than the run driver's longest
#: chunk (1000 steps), whose start it may go back to when it locates a fault.
KEPT_STATES = 2048
#: Logged messages kept per instance (the last ones are what an error quotes).
KEPT_MESSAGES = 20


class FmuCallError(Exception):
    """An FMI call an instance refused: `message` quotes what the FMU logged."""

    def __init__(self, message: str, row: int) -> None:
        super().__init__(message)
        self.message = message
        self.row = row


@dataclass(frozen=True)
class Variables:
    """Value references of one direction (inputs, outputs or params), by FMI type, with the
    cell (column of the flat row) each one reads or writes."""

    real: tuple[int, ...] = ()
    real_cells: tuple[int, ...] = ()
    integer: tuple[int, ...] = ()
    integer_cells: tuple[int, ...] = ()
    boolean: tuple[int, ...] = ()
    boolean_cells: tuple[int, ...] = ()

    @classmethod
    def of(cls, typed_refs: Sequence[tuple[str, int]]) -> "Variables":
        """From (FMI type, value reference) per cell, in cell order."""
        groups: dict[str, tuple[list[int], list[int]]] = {"Real": ([], []), "Integer": ([], []),
                                                          "Boolean": ([], [])}
        for cell, (kind, ref) in enumerate(typed_refs):
            refs, cells = groups["Integer" if kind == "Enumeration" else kind]
            refs.append(ref)
            cells.append(cell)
        return cls(*(tuple(v) for kind in ("Real", "Integer", "Boolean") for v in groups[kind]))


#: The log of each live instance, by its (unique) instance name.
_LOGS: dict[bytes, list[str]] = {}
_CALLBACKS: list = []          # the one callbacks struct every instance gets (made on first use)
_NAMES = itertools.count()


def _callbacks() -> Any:
    """The FMI callbacks every instance of the FMU block gets, made once per process.

    FMPy formats an FMU's variadic log messages in a native proxy (fmpy.logging) that calls
    one Python logger for the whole process: the last one given to `addLoggerProxy`. So
    blockrun gives it one logger, for the life of the process, that puts a message into the
    log of the instance that said it and hands any other instance's message (an FMU FMPy
    runs itself) to FMPy's own printer, as before. A logger per instance would leave the
    proxy calling a freed callback once that instance is gone (a crash of the process).
    """
    if not _CALLBACKS:
        from ctypes import byref
        from fmpy import calloc, free
        from fmpy.fmi1 import printLogMessage
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy

        def logger(env: Any, name: Any, status: int, category: Any, message: Any) -> None:
            log = _LOGS.get(name)
            if log is None:
                printLogMessage(env, name, status, category, message)
                return
            text = (message or b"").decode("utf-8", "replace").strip()
            if text:
                log.append(text)
                del log[:-KEPT_MESSAGES]
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        _CALLBACKS.append(cb)
    return _CALLBACKS[0]


class _Row:
    """One batch row's FMU instance: its slave, the token it is at, the kept states, its log."""

    def __init__(self, runtime: "FmuRuntime", index: int) -> None:
        from fmpy.fmi2 import FMU2Slave
        self.index = index
        self.log: list[str] = []
        info = runtime.info
        self.name = f"{info.identifier}_{index}_{next(_NAMES)}"   # unique in the process: the log's key
        self.slave = FMU2Slave(guid=info.guid, unzipDirectory=runtime.folder, modelIdentifier=info.identifier,
                               instanceName=self.name)
        self.callbacks = _callbacks()
        _LOGS[self.name.encode()] = self.log
        self.instantiated = False
        self.at = -1
        self.states: "OrderedDict[int, Any]" = OrderedDict()

    def call(self, what: str, fn: Any, *args: Any) -> Any:
        """`fn(*args)`, an FMI call; a refusal becomes `FmuCallError` quoting the FMU's log."""
        from fmpy.fmi1 import FMICallException
        start = len(self.log)
        try:
            return fn(*args)
        except FMICallException as exc:
            said = "; ".join(self.log[start:] or self.log[-1:])
            raise FmuCallError(f"{what} failed" + (f": {said}" if said else f" ({exc})"), self.index) from None

    def free(self) -> None:
        """Terminate and free the instance and its kept states (idempotent)."""
        from fmpy.fmi1 import FMICallException
        if not self.instantiated:
            return
        for state in self.states.values():
            self.slave.freeFMUstate(state)
        self.states.clear()
        try:
            self.slave.terminate()
        except FMICallException:  # an instance in its error state may refuse; it must still be freed
            pass
        self.slave.freeInstance()
        self.instantiated = False
        self.at = -1

    def discard(self) -> None:
        """`free`, and drop the row's entry in the process-wide log table (it lives as long as the row)."""
        self.free()
        _LOGS.pop(self.name.encode(), None)


def _release(rows: list, folder: str) -> None:
    for row in rows:
        row.discard()
    shutil.rmtree(folder, ignore_errors=True)


class FmuRuntime:
    """The instances of one FMU block over a batch of `n` rows.

    `info` is the block's `FmuInfo` (blocks/fmu.py); `params` the (name, `Variables`) plan of
    the FMU parameters the block sets and `values` their cells per row (n, cells); `step` the
    communication step in seconds; `inputs` and `outputs` the `Variables` of the ports' cells.
    """

    def __init__(self, info: Any, params: Variables, values: np.ndarray, n: int, step: float,
                 inputs: Variables, outputs: Variables, n_out: int) -> None:
        import fmpy
        self.info = info
        self.h = float(step)
        self.params, self.values = params, np.asarray(values, dtype=float).reshape(n, -1)
        self.inputs, self.outputs, self.n_out = inputs, outputs, n_out
        self.folder = tempfile.mkdtemp(prefix="blockrun-fmu-")
        self.rows: list[_Row] = []
        self._finalizer = weakref.finalize(self, _release, self.rows, self.folder)
        fmpy.extract(str(info.file), unzipdir=self.folder)
        self.rows.extend(_Row(self, i) for i in range(n))
        self._next = 1
        self.initial = np.zeros((n, n_out + 1))
        for row in self.rows:
            self._start(row)
            self.initial[row.index, :n_out] = self._outputs(row)

    def close(self) -> None:
        """Free every instance and remove the extracted FMU now (else when garbage collected)."""
        self._finalizer()

    # -- one row -------------------------------------------------------------------------------

    def _start(self, row: _Row) -> None:
        """Instantiate, set the params, initialise; keep the state as token 0 if the FMU can."""
        s = row.slave
        row.call("fmi2Instantiate", s.instantiate, False, row.callbacks)  # visible=False; the shared logger
        row.instantiated = True
        row.call("fmi2SetupExperiment", s.setupExperiment, None, 0.0)
        self._set(row, self.params, self.values[row.index], "setting the params")
        row.call("fmi2EnterInitializationMode", s.enterInitializationMode)
        row.call("fmi2ExitInitializationMode", s.exitInitializationMode)
        row.at = 0
        if self.info.can_get_set:
            row.states[0] = row.call("fmi2GetFMUstate", s.getFMUstate)

    def _set(self, row: _Row, v: Variables, cells: np.ndarray, what: str) -> None:
        s = row.slave
        if v.real:
            row.call(f"fmi2SetReal ({what})", s.setReal, list(v.real), [float(cells[c]) for c in v.real_cells])
        if v.integer:
            row.call(f"fmi2SetInteger ({what})", s.setInteger, list(v.integer),
                     [int(cells[c]) for c in v.integer_cells])
        if v.boolean:
            row.call(f"fmi2SetBoolean ({what})", s.setBoolean, list(v.boolean),
                     [bool(cells[c]) for c in v.boolean_cells])

    def _outputs(self, row: _Row) -> np.ndarray:
        s, v = row.slave, self.outputs
        out = np.zeros(self.n_out)
        if v.real:
            out[list(v.real_cells)] = row.call("fmi2GetReal", s.getReal, list(v.real))
        if v.integer:
            out[list(v.integer_cells)] = row.call("fmi2GetInteger", s.getInteger, list(v.integer))
        if v.boolean:
            out[list(v.boolean_cells)] = row.call("fmi2GetBoolean", s.getBoolean, list(v.boolean))
        return out

    def _go_to(self, row: _Row, token: int, t: float) -> _Row:
        """The row's instance, put into the state of `token` (see the module docstring)."""
        if row.at == token:
            return row
        if token in row.states:
            row.call("fmi2SetFMUstate", row.slave.setFMUstate, row.states[token])
        elif token == 0:  # a new instance: freeing one unloads its library (FMPy's freeInstance)
            row.discard()
            row = self.rows[row.index] = _Row(self, row.index)
            self._start(row)
        else:
            why = ("it cannot get and set its state (canGetAndSetFMUstate is false), so it can only start "
                   "again from t = 0" if not self.info.can_get_set else
                   f"only the states of its last {KEPT_STATES} communication steps are kept")
            raise FmuCallError(f"cannot go back to the FMU's state at t = {t:.9g} s: {why}", row.index)
        row.at = token
        return row

    def step(self, t: float, u: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """One communication step from t of every row: `u` the input cells (n, cells), `xd` the
        block's discrete state (n, outputs + 1); returns the next discrete state."""
        new = np.empty_like(xd)
        for i in range(len(self.rows)):
            row = self._go_to(self.rows[i], int(xd[i, -1]), t)
            self._set(row, self.inputs, u[i], "inputs")
            row.call(f"fmi2DoStep from t = {t:.9g} s", row.slave.doStep, t, self.h, 0)  # 0: it may be set back
            token, self._next = self._next, self._next + 1
            if self.info.can_get_set:
                row.states[token] = row.call("fmi2GetFMUstate", row.slave.getFMUstate)
                while len(row.states) > KEPT_STATES + 1:
                    oldest = next(k for k in row.states if k != 0)
                    row.slave.freeFMUstate(row.states.pop(oldest))
            row.at = token
            new[i, :-1] = self._outputs(row)
            new[i, -1] = token
        return new
