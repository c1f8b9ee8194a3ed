"""Standard output for the command line: a failed write (a closed pipe, a full device) is
told apart from the failure of a file the command writes, and can be silenced at the exit.
"""
from __future__ import annotations

import os
from typing import Any


class StdoutError(Exception):
    """Writing to standard output failed (a closed pipe, a full device: '> /dev/full')."""

    def __init__(self, cause: OSError) -> None:
        super().__init__(str(cause))
        self.cause = cause


class Stdout:
    """sys.stdout, but a failed write raises StdoutError, so that it is told apart from the
    failure of a file the command writes."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise StdoutError(exc) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            raise StdoutError(exc) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def silence_stdout(stream: Any) -> None:
    """Point stdout's file at /dev/null, so that what is still buffered is dropped quietly at the
    exit (instead of 'Exception ignored ... BrokenPipeError' and exit code 120)."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())
    except (OSError, ValueError, AttributeError):
        pass
