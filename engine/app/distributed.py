"""Sweeps and Monte Carlo on a Dask cluster: ``blockrun run ... --executor dask``.

A batch of instances is cut into chunks of consecutive instances. Each chunk is one task: a
worker compiles the diagram with the chunk's overrides and runs it as a batch of its own
(`run_chunk`; a batch that runs one by one locally, `sweeprun.runs_one_by_one`, runs each
instance on its own on the same scalar code instead), and sends back what it recorded (every
row when traces are kept, else the last row and the metrics), the step it reached, its
faults, and the params and seeds its instances evaluated to. The client compiles only the first
instance (engine/app/remotebatch.py: a compile costs about a millisecond an instance, which
for a large batch would be the client's longest job, on a core the workers need); it puts
the chunks back together in instance order, into the `Recording` of the whole batch and its
outline, so the output folder is the one the same batch run in one process writes. Each
instance's numbers depend only on its own params and seeds, so they are the same whatever
the number of workers and the chunk size (tests/engine/test_distributed.py). Tasks are pure:
when a worker dies, Dask runs its tasks again on another, with the same results.

Workers need blockrun installed (the same version) and the `dask` extra; the diagram goes to
them as data (its subsystem files included), so they need no access to the diagram's files.
"""
from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, NamedTuple

import numpy as np

from ..base.errors import DiagramError, Location, SimulationFault

#: Chunks per worker by default: enough that a slow or lost worker delays the end little...
CHUNKS_PER_WORKER = 4
#: ...but no fewer instances a chunk than this: a batch step costs a fixed part (every block's
#: call) plus a part per instance, and below some hundreds of instances the fixed part rules.
MIN_CHUNK = 500
CONNECT_TIMEOUT_S = 10


@dataclass(frozen=True)
class DaskSettings:
    """Where the chunks run: `scheduler` (``tcp://HOST:PORT`` or a scheduler file), else a
    LocalCluster of `workers` processes (default: one per core); `chunk` instances a task
    (default: about `CHUNKS_PER_WORKER` tasks per worker)."""

    scheduler: str | None = None
    workers: int | None = None
    chunk: int | None = None


@dataclass
class ChunkResult:
    """What a worker sends back for instances [start, stop) of the batch: one recording for the
    chunk's batch, or one for each of its instances (scalar code, `run_chunk`). Not the final
    state: nothing in the output reads it, and it was most of the bytes (5.5 KB a quad_fl_sensors
    instance; all the rest, without traces, is 0.5 KB)."""

    start: int
    stop: int
    recordings: list[Any]            # Recordings (every row, or the last row without traces)
    metrics: dict[str, np.ndarray]   # metric -> (n,) values
    k: int                           # the step the chunk's instances reached
    faults: int
    first_fault: SimulationFault | None
    fault: SimulationFault | None    # the chunk stopped at this fault (on_fault="stop")
    params: list[dict]               # each instance's evaluated top-level params (Plan.params)
    seeds: dict[str, list[int]]      # block path -> each instance's noise seed (Plan.seeds)
    backends: list[str]              # what the chunk ran on (one name; one per instance when scalar)


def run_chunk(d: Any, params: dict, options: dict, overrides: list[dict], start: int, backend: str,
              record_every: int, on_fault: str, keep: bool, scalar: bool = False) -> ChunkResult:
    """Run instances [start, start + len(overrides)) of a batch: the task a worker does. `scalar`:
    each instance on its own, on the scalar code a local sweep run one by one uses
    (engine/app/sweeprun.py), so both give the same numbers; else the chunk as one batch."""
    from ..plan.compiler import compile
    if scalar:
        from .runner import simulation_for
        plans = [compile(d, params={**params, **o}, **options) for o in overrides]
        runs = [_run(d, plan, simulation_for(plan, backend), record_every, on_fault, keep) for plan in plans]
    else:
        plans = [compile(d, params=params, batch=overrides, **options)]
        runs = [_run(d, plans[0], _batch_simulation(plans[0], backend), record_every, on_fault, keep)]
    faulty = [r for r in runs if r.faults]
    metrics = {name: np.concatenate([r.metrics[name] for r in runs]) for name in runs[0].metrics}
    return ChunkResult(start, start + len(overrides), [r.recording for r in runs], metrics,
                       min(r.k for r in runs), sum(r.faults for r in runs),
                       faulty[0].first_fault if faulty else None,
                       next((r.fault for r in runs if r.fault is not None), None),
                       params=[p for plan in plans for p in plan.params],
                       seeds={path: [s for plan in plans for s in plan.seeds[path]] for path in plans[0].seeds},
                       backends=[r.backend for r in runs])


class _Run(NamedTuple):
    recording: Any
    metrics: dict[str, np.ndarray]
    k: int
    faults: int
    first_fault: SimulationFault | None
    fault: SimulationFault | None
    backend: str


def _run(d: Any, plan: Any, sim: Any, record_every: int, on_fault: str, keep: bool) -> _Run:
    """What one run (a chunk's batch, or one instance of it) recorded and how it ended."""
    from ..format.metrics import MetricsAccumulator
    from ..output.recording import Recording
    rec = Recording(plan, keep=keep)
    if d.metrics:
        rec.metrics = MetricsAccumulator(d.metrics, plan)
    fault = None
    try:
        sim.run(recording=rec, record_every=record_every, on_fault=on_fault)
    except SimulationFault as exc:
        fault = exc
    rec.flush()
    metrics = rec.metrics.values() if rec.metrics is not None else {}
    rec.metrics = None                   # measured: only the numbers travel back
    return _Run(rec, metrics, sim.k, getattr(sim, "faults", 0), getattr(sim, "first_fault", None), fault,
                getattr(sim, "backend", "fused"))


def _batch_simulation(plan: Any, backend: str) -> Any:
    """`plan` on the batch code of `backend`, also for a chunk of one instance: batch code (numpy
    arithmetic) rounds as the whole batch does, where scalar code (the math module) may differ
    in an ulp (docs/semantics.md#backends). ``numba`` and ``c`` run each instance on the
    compiled scalar code, so a chunk gives what the whole batch gives there too; ``auto`` is
    ``c`` on a worker with a C compiler, else the fused batch code (a cluster of both kinds
    may differ in the last bit between its workers: give ``--backend c`` or ``fused``)."""
    if backend == "interpreted":
        from ..backends.simulation import Simulation
        return Simulation(plan)
    if backend == "numba":  # each instance the compiled scalar code; one thread: Dask runs the tasks in parallel
        from ..backends.numba_backend import NumbaSimulation
        return NumbaSimulation(plan, threads=1)
    if backend == "c":
        from ..backends.c_backend import CSimulation
        return CSimulation(plan)
    if backend == "auto":
        from ..backends.auto import c_simulation
        sim = c_simulation(plan, warn=lambda message: logging.getLogger("blockrun").warning(message))
        if sim is not None:
            return sim
    from ..backends.fused import FusedSimulation
    from ..plan.codegen import generate
    return FusedSimulation(plan, generate(plan, batch=True))


def chunk_bounds(n: int, chunk: int) -> list[tuple[int, int]]:
    """[start, stop) of each chunk of `chunk` consecutive instances (the last may be shorter)."""
    return [(a, min(a + chunk, n)) for a in range(0, n, chunk)]


def default_chunk(n: int, workers: int) -> int:
    """About `CHUNKS_PER_WORKER` chunks a worker, of at least `MIN_CHUNK` instances, but at
    least one chunk for every worker."""
    workers = max(workers, 1)
    return max(1, min(max(math.ceil(n / (CHUNKS_PER_WORKER * workers)), MIN_CHUNK), math.ceil(n / workers)))


def connect(settings: DaskSettings) -> tuple[Any, Any]:
    """A Dask client for `settings` and the LocalCluster it made (None for an existing scheduler);
    a located error when Dask is missing or the scheduler cannot be reached."""
    where = Location("<command line>")
    try:
        import dask
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise DiagramError("--executor dask needs Dask's distributed scheduler, which is not installed", where,
                           hint="pip install 'blockrun[dask]'") from None
    if settings.scheduler:
        target = settings.scheduler
        try:
            if "://" not in target and Path(target).is_file():
                return Client(scheduler_file=target, timeout=CONNECT_TIMEOUT_S), None
            return Client(target, timeout=CONNECT_TIMEOUT_S), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise DiagramError(f"--scheduler {target}: cannot reach a Dask scheduler there ({exc})", where,
                               hint="give tcp://HOST:PORT of a running scheduler (dask scheduler prints it) "
                                    "or its --scheduler-file; without --scheduler a LocalCluster is started"
                               ) from None
    workers = settings.workers or os.cpu_count() or 1
    # the scheduler always serves HTTP (health, metrics; a dashboard with bokeh): on a free port of
    # this machine only, so that two runs at once do not collide over Dask's default 8787. The
    # workers' statistical profiler (a stack sample every 10 ms, for a dashboard this run does not
    # show) is off: it cost about 2 % of each worker's CPU (docs/benchmarks.md, section 5).
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
    return Client(cluster, timeout=CONNECT_TIMEOUT_S), cluster


def submit_chunks(client: Any, d: Any, params: dict, options: dict, instances: list[dict], chunk: int, *,
                  backend: str, record_every: int, on_fault: str, keep: bool, scalar: bool = False) -> list[Any]:
    """Submit every chunk of `instances` as a task; the futures, in instance order."""
    data = client.scatter(d, broadcast=True)
    return [client.submit(run_chunk, data, params, options, instances[a:b], a, backend, record_every,
                          on_fault, keep, scalar, pure=False) for a, b in chunk_bounds(len(instances), chunk)]


def collect_chunks(client: Any, futures: list[Any], stop: Callable[[], bool] = lambda: False,
                   on_result: Callable[[ChunkResult], None] | None = None) -> Iterator[ChunkResult]:
    """The results of `futures` in instance order as they come in. `on_result` sees each result
    as it arrives (in any order); `stop()` true cancels the rest."""
    from dask.distributed import as_completed
    done: dict[int, ChunkResult] = {}
    following = 0
    try:
        for future in as_completed(futures):
            result = future.result()
            done[result.start] = result
            if on_result is not None:
                on_result(result)
            while following in done:
                ready = done.pop(following)
                following = ready.stop
                yield ready
            if stop():
                return
    finally:
        client.cancel(futures)


def run_chunks(client: Any, d: Any, params: dict, options: dict, instances: list[dict], chunk: int, *,
               backend: str, record_every: int, on_fault: str, keep: bool, scalar: bool = False,
               stop: Callable[[], bool] = lambda: False,
               on_result: Callable[[ChunkResult], None] | None = None) -> Iterator[ChunkResult]:
    """Submit every chunk, then yield the results in instance order as they come in."""
    futures = submit_chunks(client, d, params, options, instances, chunk, backend=backend,
                            record_every=record_every, on_fault=on_fault, keep=keep, scalar=scalar)
    yield from collect_chunks(client, futures, stop, on_result)


class MergedMetrics:
    """A batch's metrics as its chunks computed them, in the place of a `MetricsAccumulator`:
    NaN for every instance until `take` has every chunk's (a run stopped or failed before all came back)."""

    def __init__(self, names: list[str], n: int) -> None:
        self._values = {name: np.full(n, np.nan) for name in names}

    def take(self, parts: list[dict[str, np.ndarray]]) -> None:
        """The values of consecutive chunks covering the batch, in instance order."""
        self._values = {name: np.concatenate([p[name] for p in parts]) for name in self._values}

    def add(self, times: np.ndarray, chunk: np.ndarray) -> None:
        """Rows handed to the recording were measured by the workers already."""

    def values(self) -> dict[str, np.ndarray]:
        return {name: v.copy() for name, v in self._values.items()}


class DaskDrive:
    """A batch run on Dask, as the runner's `drive(sim, rec, progress, stop)` (`run_plan`) of a
    `BatchOutline` and its `RemoteSimulation` (engine/app/remotebatch.py): it fills the outline
    with what each chunk's instances evaluated to as the chunk arrives, and leaves `sim` and
    `rec` as the batch run in this process would have (`scalar`: each instance on scalar code,
    as a local sweep run one by one). `start()` connects and submits the chunks, so that the
    workers compile and run while this process prepares the output; `close()` cancels what is
    left and stops a LocalCluster."""

    def __init__(self, settings: DaskSettings, d: Any, params: dict, options: dict, instances: list[dict], *,
                 backend: str, record_every: int, on_fault: str, keep: bool, scalar: bool = False) -> None:
        self.settings, self.instances = settings, instances
        self.task = dict(d=d, params=params, options=options, instances=instances, backend=backend,
                         record_every=record_every, on_fault=on_fault, keep=keep, scalar=scalar)
        self.client: Any = None
        self.cluster: Any = None
        self.futures: list[Any] = []

    def start(self) -> None:
        """Connect (a LocalCluster, or the scheduler given) and submit every chunk; once."""
        if self.client is not None:
            return
        self.client, self.cluster = connect(self.settings)
        workers = len(self.client.scheduler_info().get("workers", {})) or self.settings.workers or 1
        chunk = self.settings.chunk or default_chunk(len(self.instances), workers)
        self.futures = submit_chunks(self.client, chunk=chunk, **self.task)

    def __call__(self, sim: Any, rec: Any, progress: Any, stop: Callable[[], bool]) -> None:
        metrics = list(self.task["d"].metrics or {})
        if metrics:
            rec.metrics = MergedMetrics(metrics, len(self.instances))
        try:
            self.start()
            results, finished, backends = [], [0], set()
            end = sim.plan.end_step(None)

            def arrived(result: ChunkResult) -> None:
                sim.plan.fill(result.start, result.params, result.seeds)
                backends.update(result.backends)
                sim.backend = ", ".join(sorted(backends))   # "c, fused": workers with and without a compiler
                finished[0] += result.stop - result.start
                if progress is not None:
                    progress(end * finished[0] // len(self.instances), end)

            for result in collect_chunks(self.client, self.futures, stop=stop, on_result=arrived):
                if result.fault is not None:
                    raise result.fault
                results.append(result)
            if results and results[-1].stop == len(self.instances):   # else stopped: nothing is merged
                _merge(sim, rec, results)
        finally:
            self.close()

    def close(self) -> None:
        """Cancel the chunks still running and disconnect (stopping a LocalCluster); idempotent."""
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        if client is not None:
            client.cancel(self.futures)
            client.close()
        if cluster is not None:
            cluster.close()


def _merge(sim: Any, rec: Any, results: list[ChunkResult]) -> None:
    sim.k = min(r.k for r in results)
    faults = [r for r in results if r.faults]
    sim.faults = sum(r.faults for r in results)
    sim.first_fault = faults[0].first_fault if faults else None
    if rec.metrics is not None:
        rec.metrics.take([r.metrics for r in results])
    rec.merge([part for r in results for part in r.recordings])
