"""What run.json says about a run: the versions, the seeds, the settings known before it
starts (`run_info`), and a sweep's run.json put together from its instances' (`sweep_info`).
"""
from __future__ import annotations

import hashlib
import os
import platform
import re
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ..base import limits
from .runoptions import RunOptions


def version(dist: str) -> str:
    """The installed version of the distribution `dist` ("unknown" when it is not installed).
    blockrun's own is its ``__version__``; another's is read from the name of its
    ``NAME-VERSION.dist-info`` folder (what installers write, wheel spec), the first folder on
    sys.path that has one, without importing importlib.metadata (about 0.07 s of CPU, a sixth of
    a cached run's start-up); anything else (an .egg-info, two candidates) asks importlib.metadata."""
    if dist == "blockrun":
        from ..base.version import __version__
        return __version__
    found = _dist_info_version(dist)
    if found is not None:
        return found
    from importlib import metadata
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


_listings: dict[str, list[str]] = {}


def _dist_info_version(dist: str) -> str | None:
    want = _normalized(dist)
    for entry in sys.path:
        names = _listings.get(entry)
        if names is None:
            try:
                names = _listings[entry] = os.listdir(entry or ".")
            except OSError:
                names = _listings[entry] = []
        found = []  # (kind, NAME-VERSION) of the metadata folders of `dist` here
        for n in names:
            stem, _, kind = n.rpartition(".")
            if kind in ("dist-info", "egg-info") and _normalized(stem.partition("-")[0]) == want:
                found.append((kind, stem))
        if not found:
            continue
        if len(found) == 1 and found[0][0] == "dist-info" and "-" in found[0][1]:
            return found[0][1].partition("-")[2]
        return None  # an .egg-info, or two of them: importlib.metadata decides
    return None


def _normalized(name: str) -> str:
    """A distribution name as PEP 503 compares them (runs of -, _ and . alike, any case)."""
    return re.sub(r"[-_.]+", "_", name).lower()

def versions(fmt: str = "csv") -> dict[str, str]:
    out = {"blockrun": version("blockrun"), "python": platform.python_version(),
           "numpy": version("numpy"), "networkx": version("networkx"),
           "pydantic": version("pydantic"), "pyyaml": version("PyYAML")}
    if fmt == "parquet":
        out["pyarrow"] = version("pyarrow")
    return out

def seeds(plan: Any) -> dict[str, Any]:
    """The random seed of every block that has one (sensor noise), by block path; a seed that
    differs between batch instances is listed per instance."""
    return {path: values[0] if len(set(values)) == 1 else list(values) for path, values in plan.seeds.items()}

def run_info(opts: RunOptions, d: Any, plan: Any, header: list[str], units: dict[str, str]) -> dict:
    """What run.json says about a run that is known before it starts (the rest is added at the end)."""
    return {
        "diagram": str(opts.diagram), "diagram_path": str(Path(opts.diagram).resolve()), "name": plan.name,
        "sha256": hashlib.sha256(d.source_text.encode()).hexdigest(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "t_end": plan.t_end, "dt": plan.dt, "solver": plan.solver.name, "batch": plan.n,
        "backend": opts.backend,
        "params": {k: v for k, v in plan.params[0].items()}, "overrides": dict(plan.overrides[0]),
        "record_every": opts.record_every, "on_fault": opts.on_fault,
        "instances": [dict(o) for o in plan.overrides] if plan.n > 1 else None,
        "monte_carlo": opts.monte_carlo,
        "columns": header, "units": units, "format": opts.format, "seeds": seeds(plan),
        "limits": {k: v for k, v in limits.current().items() if v != limits.LIMITS[k].default},
        "versions": versions(opts.format), "platform": platform.platform(),
    }

def static_info(opts: RunOptions, d: Any, plan: Any) -> dict:
    """run.json's description of a plan that did not run."""
    from ..output.recording import Recording
    from ..base.units import header_units
    header = Recording(plan).header()
    return run_info(opts, d, plan, header, header_units(header, plan.record_units))

def sweep_info(first: dict, instances: list[dict], plans: list[Any], statuses: list[str], message: str,
                wall: float, status: str = "failed") -> dict:
    """The sweep's run.json, from the first instance's and the statuses of all."""
    info = {k: first[k] for k in ("diagram", "diagram_path", "name", "sha256", "started", "t_end", "dt", "solver",
                                  "backend", "record_every", "on_fault", "columns", "units", "format",
                                  "limits", "versions", "platform", "monte_carlo")}
    info.update(status=status, mode="one by one", batch=len(plans), instances=[dict(o) for o in instances],
                statuses=statuses, params=first["params"], overrides=dict(plans[0].overrides[0]),
                message=message, wall_time_s=round(wall, 6))
    return info
