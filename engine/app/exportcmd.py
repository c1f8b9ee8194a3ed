"""The ``export`` command of the CLI: its options and what it prints. The exporter itself
(engine/app/export.py, with the FMI and C modules it needs) is imported only when the
command runs, so building the CLI's parser for a run imports none of it."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..base.errors import DiagramError, Location

FMI_VERSIONS = ("2.0",)


def add_parser(sub: Any, overrides: Any) -> None:
    """The ``export`` command of the CLI's subparsers `sub`; `overrides` adds --set, --t-end, --dt, --solver, --limit."""
    p = sub.add_parser("export", help="export a diagram for other tools: an FMI 2.0 co-simulation FMU "
                                      "(standalone C, docs/fmi.md)")
    p.add_argument("kind", choices=("fmu",), help="what to export: fmu")
    p.add_argument("diagram", help="diagram file (.yaml)")
    p.add_argument("-o", "--output", required=True, metavar="NAME.fmu", help="the FMU file to write")
    p.add_argument("--fmi", choices=FMI_VERSIONS, default="2.0", help="FMI version (2.0)")
    overrides(p)
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")


def cmd_export(args: argparse.Namespace) -> int:
    from ..format.diagram import load
    from .export import export_fmu
    from .cmdline import number, parse_sets
    output = Path(args.output)
    if output.suffix != ".fmu":
        raise DiagramError(f"-o {args.output!r}: an FMU file name ends in .fmu", Location("<command line>"),
                           hint=f"for example -o {output.stem or 'model'}.fmu")
    if not output.parent.is_dir():
        raise DiagramError(f"-o {args.output!r}: the folder {output.parent} does not exist", Location("<command line>"))
    d = load(args.diagram)
    info = export_fmu(d, output, sets=parse_sets(args.sets), t_end=number(args.t_end, "--t-end"),
                      dt=number(args.dt, "--dt"), solver=args.solver)
    if not args.quiet:
        plan, params = info["plan"], info["parameters"]
        counts = {c: sum(v.causality == c for v in info["variables"])
                  for c in ("input", "output", "parameter", "calculatedParameter")}
        print(f"{output}: FMI {args.fmi} co-simulation FMU of {plan.name} ({counts['input']} inputs, "
              f"{counts['output']} outputs, {counts['parameter'] + counts['calculatedParameter']} parameters: "
              f"{len(params.tunable)} settable, {len(params.calculated)} calculated, {len(params.fixed)} fixed; "
              f"fixed step {plan.dt:g} s; {info['library']}; guid {info['guid']})")
        if params.fixed:
            print("fixed at their exported values (export again with --set to change them): "
                  + "; ".join(f"{name} ({why})" for name, why in params.fixed.items()))
    return 0
