"""The system C compiler, for the C backend and FMU export.

`build_shared(sources, output)` compiles C99 into a shared library with the flags that keep
the generated code's arithmetic that of the fused backend: ``-O2`` without ``-ffast-math``,
``-ffp-contract=off`` (no fused multiply-add: a*b + c rounds twice, as Python does),
``-fwrapv`` (int64 overflow wraps, as numpy's does). The compiler is ``$CC`` or ``cc``.
"""
from __future__ import annotations

import functools
import os
import shlex
import shutil
import subprocess
from pathlib import Path
from typing import Sequence

FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fwrapv", "-fno-math-errno")


class CompilerUnavailable(RuntimeError):
    """No C compiler, or it failed (its first lines of output are in the message)."""


def compiler() -> list[str]:
    """The compiler command: $CC (split as a shell would) or cc; raises `CompilerUnavailable`."""
    cmd = shlex.split(os.environ.get("CC", "")) or ["cc"]
    if shutil.which(cmd[0]) is None:
        raise CompilerUnavailable(f"no C compiler: {cmd[0]!r} is not on PATH (install gcc or clang, or set CC)")
    return cmd


@functools.lru_cache(maxsize=4)
def _identity(cmd: tuple) -> str:
    try:
        out = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CompilerUnavailable(f"cannot run the C compiler {cmd[0]!r}: {exc}") from None
    return (out.stdout.strip().splitlines() or [cmd[0]])[0]


def identity() -> str:
    """The compiler's command and first line of ``--version``: part of a cache key."""
    cmd = compiler()
    return f"{' '.join(cmd)}: {_identity(tuple(cmd))} {' '.join(FLAGS)}"


def build_shared(sources: Sequence[Path], output: Path, include: Sequence[Path] = ()) -> None:
    """Compile `sources` into the shared library `output`; raises `CompilerUnavailable` with
    the compiler's first lines of errors."""
    cmd = [*compiler(), *FLAGS, *(f"-I{d}" for d in include), "-o", str(output), *map(str, sources), "-lm"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CompilerUnavailable(f"cannot run the C compiler: {exc}") from None
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()
        raise CompilerUnavailable("the C compiler failed: " + "\n".join(lines[:12]))
