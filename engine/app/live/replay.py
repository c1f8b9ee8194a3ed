"""``blockrun DIAGRAM.yaml --sticks OUT/sticks.csv``: a live flight replayed offline, bit for bit.

The flight's params come from the run.json beside sticks.csv (its ``overrides``: the --set of the
flight, the joystick switch and every restart's params), and the command says so; a --set given
to the replay is applied on top (and named in a note: the replay then differs from the flight).
Without that run.json the diagram's params and --set are used, with the same joystick switch as
``blockrun fly``. The replay runs to the flight's final step (the last row of sticks.csv) unless
--t-end says otherwise, on the backend of --backend (the flight's backend gives the same bits).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ...base.errors import DiagramError, Location
from ..cmdline import number


def run_replay(args: Any, opts: Any, d: Any, sets: dict) -> int:
    """The --sticks run of the parsed arguments `args` with the runner's `opts` (a RunOptions):
    returns the exit code."""
    from .. import runner
    from ...plan.compiler import compile
    from .stepping import replay
    from .sticks import host_slots, live_overrides, read_trace
    cmd = Location("<command line>")
    if getattr(args, "sweep", None) or getattr(args, "sweep_file", None):
        raise DiagramError("--sticks replays one flight: it does not combine with --sweep or --sweep-file", cmd)
    if opts.record_every != 1:
        raise DiagramError("--sticks records every step (as the flight did): drop --record-every", cmd)
    if opts.on_fault != "stop":
        raise DiagramError("--sticks replays with --on-fault stop (as the flight ran)", cmd)
    sticks = Path(args.sticks)
    flight = _flight_info(sticks)
    notes = []
    if flight is not None:
        overrides = dict(flight.get("overrides") or {})
        shown = ", ".join(f"{k}={v}" for k, v in overrides.items()) or "none"
        notes.append(f"note: replaying with the flight's params from {sticks.parent / 'run.json'}: {shown}")
        if sets:
            notes.append("note: --set " + " --set ".join(f"{k}={v}" for k, v in sets.items())
                         + " changes the flight's params: the replay will differ from the flight")
        overrides.update(sets)
        if flight.get("backend") and flight["backend"] != opts.backend:
            notes.append(f"note: the flight ran on --backend {flight['backend']}; this replay runs on "
                         f"{opts.backend} (use --backend {flight['backend']} for the same bits)")
    else:
        overrides = dict(sets)
        notes.append(f"note: no run.json beside {sticks}: replaying with the diagram's params"
                     + (" and --set" if sets else ""))
    dt, solver = number(args.dt, "--dt"), args.solver
    overrides, _ = live_overrides(d, overrides, dt=dt, solver=solver)
    probe = compile(d, params=overrides, dt=dt, solver=solver)
    if flight is not None:
        for key, mine in (("dt", probe.dt), ("solver", probe.solver.name)):
            if flight.get(key) is not None and flight[key] != mine:
                raise DiagramError(f"the flight ran with {key} = {flight[key]}, this replay with {mine}", cmd,
                                   hint=f"replay with --{key} {flight[key]} (or without --{key})")
        if flight.get("sha256"):
            import hashlib
            if hashlib.sha256(d.source_text.encode()).hexdigest() != flight["sha256"]:
                notes.append(f"note: {args.diagram} changed since the flight: the replay may differ")
    trace = read_trace(sticks, host_slots(probe))
    t_end = number(args.t_end, "--t-end")
    end = trace.end if t_end is None else int(np.floor(t_end / probe.dt + 1e-9))
    plan = compile(d, params=overrides, dt=dt, solver=solver, t_end=max(end, 1) * probe.dt)
    if not args.force:
        runner.check_output_size(d, [plan], opts)
    if not opts.quiet:
        for note in notes:
            print(note, file=sys.stderr)
    out = Path(args.out) if args.out else Path("out") / d.name

    def drive(sim: Any, rec: Any, progress: Any, stop: Any) -> None:
        replay(sim, trace, end, rec, progress=progress, stop=stop)

    return runner.run_single(opts, d, plan, out, drive=drive,
                             extra_info={"mode": "replay", "sticks": str(sticks), "t_end": end * plan.dt},
                             what=f" (replay of {sticks})")


def _flight_info(sticks: Path) -> dict | None:
    """The run.json beside `sticks` when it describes a live flight, else None."""
    path = sticks.parent / "run.json"
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) and info.get("mode") == "live" else None
