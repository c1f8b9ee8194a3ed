"""Recording live flights into an output folder, with the batch run's writers.

    OUT/flights/001/   signals.csv (or .parquet), sticks.csv, run.json   the first flight
    OUT/flights/002/   ...                                               after a reset or restart
    OUT/signals.csv, OUT/sticks.csv, OUT/run.json                        the last finished flight

Every flight keeps its own folder; when a flight ends (reset, restart, fault then reset, or the
end of ``blockrun fly``), its files are also linked (or copied) to the top of OUT, so OUT reads
like a batch run's folder (``blockrun plot OUT``, ``blockrun DIAGRAM --sticks OUT/sticks.csv``)
and nothing of an earlier flight is lost. The top run.json lists every flight under
``live.flights``.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Any

from ...base.errors import DiagramError, Location
from ...output.parquet import ParquetStream
from ...output.recording import Recording
from ...backends.csvtext import formatter as csv_formatter
from ...output.writers import CsvStream, write_json


class FlightRecorder:
    """Streams each flight of a `LiveRuntime` into ``OUT/flights/NNN/`` (see the module docstring)."""

    def __init__(self, out: Path, *, diagram_arg: str, fmt: str = "csv") -> None:
        if fmt not in ("csv", "parquet"):
            raise ValueError("a live flight is recorded as csv or parquet")
        self.out = Path(out)
        self.diagram_arg = diagram_arg
        self.fmt = fmt
        self.summaries: list[dict] = []
        self._static: dict[int, dict] = {}
        self._streams: dict[int, Any] = {}

    def folder(self, number: int) -> Path:
        return self.out / "flights" / f"{number:03d}"

    def begin(self, rt: Any, number: int) -> Recording:
        """The recording of flight `number` (streamed to its folder)."""
        from ..runinfo import run_info
        from ..runoptions import RunOptions
        from ...base.units import header_units
        folder = self.folder(number)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise DiagramError(f"--out {self.out}: cannot create the output folder {folder} ({exc.strerror})",
                               Location("<command line>"), hint="choose a folder path that is not a file") from None
        plan = rt.plan
        header = Recording(plan).header()
        units = header_units(header, plan.record_units)
        opts = RunOptions(diagram=self.diagram_arg, backend=rt.backend, format=self.fmt)
        static = dict(run_info(opts, rt.diagram, plan, header, units), mode="live", flight=number,
                      t_end=rt.t_end)
        self._static[number] = static
        target = folder / f"signals.{self.fmt}"
        stream = (CsvStream(target, header, csv_formatter()) if self.fmt == "csv" else
                  ParquetStream(target, header, units, static))
        self._streams[number] = stream
        return Recording(plan, stream)

    def end(self, rt: Any, flight: Any) -> None:
        """Finish flight `flight` (signals, sticks.csv, run.json) and mirror it to the top of OUT."""
        folder = self.folder(flight.number)
        rec = flight.recording
        live = flight.live_info(rt.backend, rt.frame_hz, rt.failsafe_s)
        info = dict(self._static.pop(flight.number), status=flight.status, message=flight.message,
                    t_final=rec.last_time, steps=flight.steps, faults=int(flight.status == "failed"),
                    first_fault=flight.message if flight.status == "failed" else None, rows=len(rec),
                    wall_time_s=live["wall_time_s"], overrides=dict(flight.overrides), live=live)
        stream = self._streams.pop(flight.number)
        if isinstance(stream, ParquetStream):
            stream.metadata = info
        rec.close()
        flight.trace.write(folder / "sticks.csv")
        write_json(info, folder / "run.json")
        self.summaries.append({"flight": flight.number, "folder": f"flights/{flight.number:03d}",
                               "status": flight.status, "ended_by": flight.ended_by, "steps": flight.steps,
                               "t_final": rec.last_time, "overrides": dict(flight.overrides)})
        for name in (f"signals.{self.fmt}", "sticks.csv"):
            _link_or_copy(folder / name, self.out / name)
        top = dict(info, live=dict(live, flights=list(self.summaries), folder=f"flights/{flight.number:03d}"))
        write_json(top, self.out / "run.json")


def _link_or_copy(src: Path, dst: Path) -> None:
    """`dst` becomes `src`'s content, atomically (a hard link where the file system allows)."""
    tmp = dst.with_name(f".{dst.name}.link")
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass
    try:
        os.link(src, tmp)
    except OSError:
        shutil.copyfile(src, tmp)
    os.replace(tmp, dst)
