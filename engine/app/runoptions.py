"""`RunOptions`: how the runner runs a compiled diagram and what it writes.

The runner (`blockrun.engine.app.runner`) reads nothing else: the command line builds the
options from its parsed arguments (`blockrun run`), and so does every other caller of the
runner (the replay of a live flight, the live page's flight recorder). An embedding host
that wants the output folder `blockrun run` writes builds them too:

    from blockrun.engine.app.runoptions import RunOptions
    from blockrun.engine.app.runner import run_single
    run_single(RunOptions(diagram="diagrams/cart.yaml", quiet=True), d, plan, Path("out/cart"))
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..backends import BACKENDS

FORMATS = ("csv", "npz", "parquet")
ON_FAULT = ("stop", "warn")
PLOT_FORMATS = ("png", "svg", "pdf")


@dataclass(frozen=True)
class RunOptions:
    """The settings of a run (a single one, a batch or a sweep run one by one).

    - `diagram`: the diagram file as the user named it (run.json's ``diagram``; its resolved
      path is ``diagram_path``).
    - `backend`: ``fused`` (generated code, the default here), ``auto`` (the CLI's default: C
      for one instance where a C compiler is found and every block has C code, else fused),
      ``interpreted`` (the reference interpreter), ``numba`` or ``c``.
    - `format`: the signals file, ``csv`` (default), ``npz`` or ``parquet``.
    - `record_every`: record every K-th step (and the last one), K >= 1.
    - `on_fault`: ``stop`` (a NaN or Inf ends the run, exit 1) or ``warn`` (count the faulty
      steps in run.json and go on).
    - `quiet`: print nothing but errors (no summary line, no progress bar).
    - `plot`, `plot_format`: after a single run (or each of a sweep run one by one), draw the
      diagram's figures into the output folder, as ``png``, ``svg`` or ``pdf``.
    - `keep_traces`: write every instance's signals; False only for a Monte Carlo run without
      ``--keep-traces`` (its summary.csv, metrics and run.json are what it is for).
    - `trace_dataset`: ``--keep-traces`` was given: also write a batch's traces as one Parquet
      dataset, ``traces/instance=K/part-0.parquet`` (engine/output/traceset.py; needs pyarrow).
    - `instance_folders`: a batch writes its traces into ``instances/NNN/`` too; False for a batch
      of more than ONE_BY_ONE_MAX instances whose traces go to the dataset (where pyarrow is
      missing the folders are written all the same).
    - `monte_carlo`: run.json's ``monte_carlo`` (draws, seed, what varies), or None.
    """

    diagram: str
    backend: str = "fused"
    format: str = "csv"
    record_every: int = 1
    on_fault: str = "stop"
    quiet: bool = False
    plot: bool = False
    plot_format: str = "png"
    keep_traces: bool = True
    monte_carlo: Any = None
    trace_dataset: bool = False
    instance_folders: bool = True

    def __post_init__(self) -> None:
        for name, allowed in (("backend", BACKENDS), ("format", FORMATS), ("on_fault", ON_FAULT),
                              ("plot_format", PLOT_FORMATS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"RunOptions.{name} must be one of {', '.join(allowed)}, "
                                 f"got {getattr(self, name)!r}")
        if isinstance(self.record_every, bool) or not isinstance(self.record_every, int) or self.record_every < 1:
            raise ValueError(f"RunOptions.record_every must be a whole number >= 1, got {self.record_every!r}")
