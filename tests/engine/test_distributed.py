"""Batches on Dask (``--executor dask``, engine/app/distributed.py): the same results as the
batch run in one process, whatever the number of workers and the chunk size, also when a
worker is killed mid-run; an existing scheduler; bad options refused with a located message."""
from __future__ import annotations

import csv
import json
import os
import signal
from pathlib import Path

import numpy as np
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest
from dask.distributed import Client, LocalCluster

from blockrun.engine import compile, load
from blockrun.engine.app.cli import main
from blockrun.engine.app.distributed import chunk_bounds, default_chunk, run_chunks
from blockrun.engine.backends import start

SENSORS = "diagrams/quad_fl_sensors.yaml"
# noisy sensors: every draw has its own seeds (from --seed), and its own mass
MONTE_CARLO = [SENSORS, "--t-end", "0.4", "--monte-carlo", "5", "--vary", "m=normal(5, 0.2)", "--seed", "7",
               "--quiet"]


def _summary(folder: Path) -> list[dict]:
    with open(folder / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def _run_json(folder: Path) -> dict:
    return json.loads((folder / "run.json").read_text())


@pytest.fixture(scope="module")
def local_monte_carlo(tmp_path_factory):
    # without --keep-traces a Monte Carlo run is one batch in this process
    out = tmp_path_factory.mktemp("local")
    assert main([*MONTE_CARLO, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


def test_the_same_draws_whatever_the_workers_and_chunks(local_monte_carlo, tmp_path):
    runs = {}
    for workers, chunk in ((1, 5), (2, 2)):
        out = runs[workers, chunk] = tmp_path / f"dask-{workers}-{chunk}"
        assert main([*MONTE_CARLO, "--keep-traces", "--format", "npz", "--out", str(out),
                     "--executor", "dask", "--workers", str(workers), "--chunk", str(chunk)]) == 0
        assert _summary(out) == _summary(local_monte_carlo)       # final values and metrics, bit for bit
        info, local = _run_json(out), _run_json(local_monte_carlo)
        assert info["mode"] == "batch on dask" and info["status"] == "ok" and info["steps"] == local["steps"]
        assert info["instances"] == local["instances"] and info["seeds"] == local["seeds"]
    one, other = runs.values()
    tables = [pads.dataset(out / "traces", partitioning="hive").to_table().sort_by("instance") for out in (one, other)]
    assert tables[0].num_rows == 5 * 401 and tables[0].equals(tables[1]), "the traces/ dataset, bit for bit"
    for i in range(5):
        mine = np.load(one / "instances" / f"{i:03d}" / "signals.npz")
        theirs = np.load(other / "instances" / f"{i:03d}" / "signals.npz")
        assert sorted(mine.files) == sorted(theirs.files) and len(mine.files) > 10
        for name in theirs.files:
            assert np.array_equal(mine[name], theirs[name]), (i, name)
    # and the traces are the batch's, run here through the embedding API
    instances = _run_json(one)["instances"]
    reference = start(compile(load(SENSORS), batch=instances, t_end=0.4)).run()
    z = np.load(one / "instances" / "003" / "signals.npz")["z"]
    assert np.array_equal(z.reshape(-1), reference["z"][:, 3].reshape(-1))


def test_the_traces_dataset_is_the_local_one_whatever_the_chunks(tmp_path):
    """--keep-traces on a batch of more than ONE_BY_ONE_MAX instances: the traces/ dataset only,
    the same from a local batch and from Dask chunks of any size (the chunks return their traces)."""
    sweep = [SENSORS, "--t-end", "0.05", "--sweep", "m=" + ",".join(f"{4.5 + i / 50:.2f}" for i in range(22)),
             "--keep-traces", "--quiet"]
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main([*sweep, "--out", str(local)]) == 0
    assert main([*sweep, "--out", str(dask), "--executor", "dask", "--workers", "2", "--chunk", "5"]) == 0
    for out in (local, dask):
        assert not (out / "instances").exists() and len(list((out / "traces").iterdir())) == 22
    tables = [pads.dataset(out / "traces", partitioning="hive").to_table().sort_by([("instance", "ascending"),
                                                                                    ("time", "ascending")])
              for out in (local, dask)]
    assert tables[0].num_rows == 22 * 51 and tables[0].equals(tables[1])
    assert (local / "summary.parquet").read_bytes() == (dask / "summary.parquet").read_bytes()
    # each part says what its instance evaluated to (its params, from the worker that compiled it)
    from blockrun.engine.output.traceset import parts
    metas = [[pq.read_schema(path).metadata for _, path in parts(out / "traces")] for out in (local, dask)]
    assert len(metas[1]) == 22 and metas[0] == metas[1]
    params = [json.loads(m[b"blockrun"])["params"]["m"] for m in metas[1]]
    assert params == [float(f"{4.5 + i / 50:.2f}") for i in range(22)]    # the swept texts, evaluated


def test_a_small_quad_fl_sweep_gives_the_same_summary_locally_and_on_dask(tmp_path):
    """A sweep of up to ONE_BY_ONE_MAX instances runs one by one locally, each instance on scalar
    code; on Dask its instances run on the same scalar code (they ran as a batch before), so the
    blocks whose scalar and batch code may differ in an ulp (max_ulps > 0: the trigonometry of
    quad_fl's attitude commands, from t = 15 s on) cannot make the summaries differ."""
    sweep = ["diagrams/quad_fl.yaml", "--t-end", "16", "--dt", "0.004", "--record-every", "25",
             "--sweep", "m=4.8,4.9,5.1,5.2", "--quiet"]
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main([*sweep, "--out", str(local)]) == 0
    assert main([*sweep, "--out", str(dask), "--executor", "dask", "--workers", "1"]) == 0
    assert (dask / "summary.csv").read_text() == (local / "summary.csv").read_text()
    assert _run_json(dask)["mode"] == "batch on dask" and _run_json(local)["mode"] == "one by one"


def test_without_traces_only_the_summary_travels_and_matches(local_monte_carlo, tmp_path, cluster):
    # an existing scheduler (the fixture's cluster), and no --keep-traces: metrics and last rows
    out = tmp_path / "dask"
    assert main([*MONTE_CARLO, "--out", str(out), "--executor", "dask", "--scheduler", cluster.scheduler_address,
                 "--chunk", "3"]) == 0
    assert not (out / "instances").exists()
    assert _summary(out) == _summary(local_monte_carlo)


def test_the_client_compiles_the_first_instance_only(local_monte_carlo, tmp_path, cluster, monkeypatch):
    """The workers compile their chunks; this process compiles one instance at a time (the first,
    and the diagram for its seeded blocks), never the batch, and writes the same output."""
    from blockrun.engine.plan import compiler
    monkeypatch.delenv("BLOCKRUN_BACKEND")  # auto, as the module's local run: C, reported by the workers
    compiled, real = [], compiler.compile
    monkeypatch.setattr(compiler, "compile", lambda *a, **kw: compiled.append(kw.get("batch")) or real(*a, **kw))
    out = tmp_path / "dask"
    assert main([*MONTE_CARLO, "--out", str(out), "--executor", "dask", "--scheduler", cluster.scheduler_address,
                 "--chunk", "2"]) == 0
    assert compiled and all(batch is None for batch in compiled)
    assert _summary(out) == _summary(local_monte_carlo)
    info, local = _run_json(out), _run_json(local_monte_carlo)
    assert info["seeds"] == local["seeds"] and info["params"] == local["params"] and len(info["seeds"]) == 4
    assert info["backend"] == local["backend"] == "c"


def test_a_run_stopped_early_keeps_what_its_chunks_evaluated(cluster, tmp_path):
    """Stopped after its first chunk: nothing is merged (the step reached and the metrics are those
    of a run that recorded nothing), and the outline has the params and seeds of that chunk only."""
    import shutil
    from blockrun.engine.app.distributed import DaskDrive, DaskSettings
    from blockrun.engine.app.remotebatch import BatchOutline, RemoteSimulation
    from blockrun.engine.output.recording import Recording
    shutil.copytree("diagrams/quad_fl", tmp_path / "quad_fl")
    (tmp_path / "measured.yaml").write_text(Path(SENSORS).read_text() + "metrics: {peak_z: max(z)}\n")
    d = load(tmp_path / "measured.yaml")
    instances = [{"m": str(4.6 + i / 10)} for i in range(6)]
    options = {"t_end": 0.05}
    drive = DaskDrive(DaskSettings(scheduler=cluster.scheduler_address, chunk=2), d, {}, options, instances,
                      backend="auto", record_every=1, on_fault="warn", keep=False)
    outline = BatchOutline(compile(d, params=instances[0], **options), instances)
    sim, rec = RemoteSimulation(outline, "auto"), Recording(outline, keep=False)
    arrived = []
    drive(sim, rec, lambda k, end: arrived.append(k), stop=lambda: bool(arrived))
    done = {i for i, p in enumerate(outline.params) if p is not None}  # 0: the client's own first instance
    arrived_chunks = [(a, b) for a, b in chunk_bounds(6, 2) if set(range(a, b)) <= done]
    assert arrived and 1 <= len(arrived_chunks) < 3, done   # stopped: some chunks, not all
    assert done == {0, *(i for a, b in arrived_chunks for i in range(a, b))}, done   # whole chunks only
    batch = compile(d, batch=instances, **options)
    for i in range(6):
        if outline.params[i] is None:
            assert all(values[i] is None for values in outline.seeds.values())
        else:
            assert outline.params[i] == batch.params[i]
            assert {p: v[i] for p, v in outline.seeds.items()} == {p: v[i] for p, v in batch.seeds.items()}
    assert sim.k == 0 and len(rec) == 0
    assert list(rec.metrics.values()) == ["peak_z"] and np.isnan(rec.metrics.values()["peak_z"]).all()
    assert rec.metrics.values()["peak_z"].shape == (6,)


def test_an_outline_takes_only_the_instances_of_its_batch():
    from blockrun.engine.app.remotebatch import BatchOutline
    d = load("diagrams/quad_fl_sensors.yaml")
    first = compile(d, t_end=0.01)
    outline = BatchOutline(first, [{}, {"m": "5.1"}, {"m": "5.2"}])
    assert outline.n == 3 and outline.end_step(None) == first.n_steps and outline.record == first.record
    seeds = {path: [1, 2] for path in first.seeds}
    outline.fill(1, [{"m": 5.1}, {"m": 5.2}], seeds)
    assert outline.params[1:] == [{"m": 5.1}, {"m": 5.2}] and all(v[1:] == [1, 2] for v in outline.seeds.values())
    with pytest.raises(ValueError, match="do not belong to this batch of 3"):
        outline.fill(2, [{}, {}], seeds)
    with pytest.raises(ValueError, match="do not belong"):
        outline.fill(0, [{}], {"nowhere": [1]})
    with pytest.raises(ValueError, match="the plan of one instance"):
        BatchOutline(compile(d, batch=2, t_end=0.01), [{}, {}])


def test_a_worker_killed_mid_run_has_its_chunks_rerun_with_the_same_results(cluster):
    d = load("diagrams/cart.yaml")
    instances = [{"m": str(1.0 + i / 4)} for i in range(8)]
    options = {"t_end": 3.0}
    with Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_one(result):          # after the first chunk is back, the others are running or queued
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        results = list(run_chunks(client, d, {}, options, instances, 1, backend="fused", record_every=10,
                                  on_fault="stop", keep=True, on_result=kill_one))
    assert killed and [r.start for r in results] == list(range(8))
    plan = compile(d, batch=instances, **options)
    reference = start(plan).run(record_every=10)
    for i, result in enumerate(results):              # chunks of one instance each
        assert np.array_equal(result.recordings[0].table(0), reference.table(i)), i


def test_chunks_cover_the_batch_once_in_order():
    assert chunk_bounds(7, 3) == [(0, 3), (3, 6), (6, 7)]
    assert chunk_bounds(3, 5) == [(0, 3)]
    assert default_chunk(10_000, 2) == 1250          # 4 chunks a worker
    assert default_chunk(2_000, 2) == 500            # of at least 500 instances
    assert default_chunk(40, 2) == 20 and default_chunk(3, 8) == 1   # and a chunk for every worker


@pytest.mark.parametrize("extra, words", [
    (["--workers", "0"], "--workers 0: expected a whole number >= 1"),
    (["--chunk", "0"], "--chunk 0: expected a whole number >= 1"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "give one of --scheduler and --workers"),
])
def test_bad_executor_options_are_refused(capsys, extra, words):
    assert main([*MONTE_CARLO, "--executor", "dask", *extra]) == 2
    assert words in capsys.readouterr().err


def test_executor_options_need_dask_and_a_batch(capsys):
    assert main([*MONTE_CARLO, "--chunk", "4"]) == 2
    assert "--chunk needs --executor dask" in capsys.readouterr().err
    assert main(["diagrams/cart.yaml", "--executor", "dask", "--quiet"]) == 2
    assert "--executor dask runs batches" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_a_located_error_not_a_hang(capsys, tmp_path):
    assert main([*MONTE_CARLO, "--out", str(tmp_path / "o"), "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "--scheduler tcp://127.0.0.1:9: cannot reach a Dask scheduler there" in err and "hint:" in err


def test_too_much_output_is_refused_before_a_cluster_starts(capsys, tmp_path, monkeypatch):
    from blockrun.engine.app import distributed

    def no_cluster(settings):
        raise AssertionError("a cluster was started for a run that is refused")
    monkeypatch.setattr(distributed, "connect", no_cluster)
    assert main([*MONTE_CARLO, "--out", str(tmp_path / "o"), "--executor", "dask", "--keep-traces",
                 "--limit", "output_bytes=1000"]) == 2
    assert "more than the limit 'output_bytes'" in capsys.readouterr().err


def test_too_much_output_of_a_one_instance_batch_on_dask_is_refused_too(capsys, tmp_path):
    one = [SENSORS, "--t-end", "0.4", "--sweep", "m=5", "--quiet", "--keep-traces", "--limit", "output_bytes=1000"]
    assert main([*one, "--out", str(tmp_path / "o"), "--executor", "dask", "--workers", "1"]) == 2
    assert "more than the limit 'output_bytes'" in capsys.readouterr().err


def test_an_instance_that_fails_to_compile_on_a_worker_gives_its_located_error(capsys, tmp_path, monkeypatch):
    """The client compiles the first instance only: a later instance's error comes back from the
    worker that compiled it, as the same located error, and the cluster started is stopped."""
    from blockrun.engine.app import distributed
    closed = []
    close = distributed.DaskDrive.close
    monkeypatch.setattr(distributed.DaskDrive, "close", lambda self: (closed.append(self.cluster is not None),
                                                                     close(self)))
    bad = [SENSORS, "--t-end", "0.4", "--sweep", "m=5,-1", "--quiet"]  # m = -1: refused at compile
    assert main([*bad, "--out", str(tmp_path / "o"), "--executor", "dask", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert closed[0] and "quad_fl_sensors.yaml:50:16: error: params.omega_hover: cannot evaluate " \
                         "'sqrt(m * g / (4 * k))'" in err
    assert not (tmp_path / "o").exists()


def test_a_first_instance_that_fails_to_compile_is_refused_before_a_cluster_starts(capsys, tmp_path, monkeypatch):
    from blockrun.engine.app import distributed

    def no_cluster(settings):
        raise AssertionError("a cluster was started for a batch whose first instance is refused")
    monkeypatch.setattr(distributed, "connect", no_cluster)
    bad = [SENSORS, "--t-end", "0.4", "--sweep", "m=-1,5", "--quiet"]
    assert main([*bad, "--out", str(tmp_path / "o"), "--executor", "dask", "--workers", "1"]) == 2
    assert "cannot evaluate 'sqrt(m * g / (4 * k))'" in capsys.readouterr().err


SMALL = """\
blockrun: 1
name: damped
params: {k: 2.0, c: 0.3}
simulation: {t_end: 0.5, dt: 0.01, solver: rk4}
blocks:
  x: {type: Integrator, initial: 1.0, inputs: [v]}
  v: {type: Integrator, initial: 0.0, inputs: [a]}
  a: {type: Expression, expression: "-k * sin(x) - c * v", inputs: {x: x, v: v}}
record: {x: x, v: v}
metrics: {peak_v: max(abs(v)), final_x: final(x)}
"""


def test_numba_chunks_give_the_local_numba_batch(tmp_path, cluster):
    """--backend numba on Dask runs each chunk on the numba backend (its instances on the
    compiled scalar code), so the summary is the local numba batch's bit for bit."""
    (tmp_path / "damped.yaml").write_text(SMALL)
    argv = [str(tmp_path / "damped.yaml"), "--monte-carlo", "6", "--vary", "k=uniform(1, 3)", "--seed", "3",
            "--backend", "numba", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "local")]) == 0
    assert main([*argv, "--out", str(tmp_path / "dask"), "--executor", "dask",
                 "--scheduler", cluster.scheduler_address, "--chunk", "4"]) == 0
    local, remote = _summary(tmp_path / "local"), _summary(tmp_path / "dask")
    assert remote == local and len(local) == 6 and len({row["peak_v"] for row in local}) == 6
    assert _run_json(tmp_path / "dask")["backend"] == "numba"


def test_a_chunk_runs_on_the_backend_asked_for(tmp_path):
    from blockrun.engine.app.distributed import _batch_simulation
    from blockrun.engine.backends.fused import FusedSimulation
    from blockrun.engine.backends.numba_backend import NumbaSimulation
    (tmp_path / "damped.yaml").write_text(SMALL)
    plan = compile(load(tmp_path / "damped.yaml"), batch=[{"k": 1.0}, {"k": 2.0}])
    from blockrun.engine.backends.c_backend import CSimulation
    sim = _batch_simulation(plan, "numba")
    assert isinstance(sim, NumbaSimulation) and sim.threads == 1   # Dask runs the tasks in parallel
    assert type(_batch_simulation(plan, "fused")) is FusedSimulation
    for backend in ("c", "auto"):                                  # this machine has a C compiler
        assert isinstance(_batch_simulation(plan, backend), CSimulation)



def test_a_local_cluster_runs_its_workers_without_the_statistical_profiler():
    """Dask's workers sample their stacks every 10 ms for a dashboard these runs do not show: off
    on the LocalCluster blockrun starts (this process's own config unchanged)."""
    import dask
    from blockrun.engine.app.distributed import DaskSettings, connect
    client, cluster = connect(DaskSettings(workers=1))
    try:
        assert list(client.run(lambda: dask.config.get("distributed.worker.profile.enabled")).values()) == [False]
        assert dask.config.get("distributed.worker.profile.enabled") is True
        assert cluster.scheduler.http_server.port != 8787
    finally:
        client.close()
        cluster.close()
