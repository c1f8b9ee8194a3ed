"""What this process keeps of a batch whose instances are compiled and run on Dask workers
(``--executor dask``, engine/app/distributed.py): the outline of its plan and the end of its run.

The client never compiles the whole batch: it compiles the first instance, whose structure,
record, settings and warnings every instance of a batch shares (the batch compiler takes them
from the first instance too), and keeps each instance's overrides. What an instance's
elaboration gives (its evaluated top-level params and noise seeds) arrives with its chunk,
computed by the worker that compiled it (`BatchOutline.fill`). The recording, the summary and
run.json are written from this outline; an instance whose chunk never came back (the run was
stopped or failed) has None for its params and seeds, but for the first, compiled here.
"""
from __future__ import annotations

from typing import Any, Sequence


class BatchOutline:
    """A batch plan as the client of a Dask run knows it: `first` (the plan of instance 0) for
    everything every instance shares, `overrides` for each instance, and per instance the
    params and seeds its worker evaluated (None until its chunk arrives). Nothing steps it."""

    def __init__(self, first: Any, overrides: Sequence[dict]) -> None:
        if first.n != 1:
            raise ValueError(f"a batch outline starts from the plan of one instance, got {first.n}")
        self.first = first
        self.overrides = tuple(overrides)
        self.n = len(self.overrides)
        self.params: list[dict | None] = [first.params[0]] + [None] * (self.n - 1)
        self.seeds: dict[str, list[int | None]] = {
            path: [values[0]] + [None] * (self.n - 1) for path, values in first.seeds.items()}

    def fill(self, start: int, params: Sequence[dict], seeds: dict[str, Sequence[int]]) -> None:
        """Instances [start, start + len(params)) as their worker compiled them."""
        stop = start + len(params)
        if not 0 <= start < stop <= self.n or set(seeds) != set(self.seeds):
            raise ValueError(f"instances [{start}, {stop}) with seeds of {sorted(seeds)} do not belong "
                             f"to this batch of {self.n} (seeds of {sorted(self.seeds)})")
        self.params[start:stop] = params
        for path, values in seeds.items():
            self.seeds[path][start:stop] = values

    def end_step(self, t_end: float | None) -> int:
        return self.first.end_step(t_end)

    # what every instance shares, from the first instance's plan
    name = property(lambda self: self.first.name)
    dt = property(lambda self: self.first.dt)
    t_end = property(lambda self: self.first.t_end)
    n_steps = property(lambda self: self.first.n_steps)
    solver = property(lambda self: self.first.solver)
    record = property(lambda self: self.first.record)
    signals = property(lambda self: self.first.signals)
    record_units = property(lambda self: self.first.record_units)
    warnings = property(lambda self: self.first.warnings)
    source = property(lambda self: self.first.source)


class RemoteSimulation:
    """The end of a batch run on the workers, in the place of the simulation the runner reads:
    the step reached (`k`, `t`; the state stays on the workers), the faults, and `backend`,
    what the chunks ran on (``c``; ``c, fused`` when the workers differed; the backend asked
    for until a chunk comes back)."""

    def __init__(self, plan: BatchOutline, backend: str) -> None:
        self.plan = plan
        self.backend = backend
        self.k = 0
        self.faults = 0
        self.first_fault: Any = None

    @property
    def t(self) -> float:
        return self.k * self.plan.dt
