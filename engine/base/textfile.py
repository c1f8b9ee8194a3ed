"""Reading a user's text file (a diagram, a subsystem, a sweep or sticks table) safely.

One place for what every such read must refuse, each as a located `DiagramError`: a path
with a NUL byte, a missing or unreadable file, anything that is not a regular file (a FIFO
would block forever, ``/dev/zero`` never ends, a folder has no text), a file over the
``file_bytes`` limit (read with a bound, never to the end first), and bytes that are not
UTF-8 (located at the first bad byte's line and column). A leading byte-order mark (what
Excel writes as "CSV UTF-8") is dropped.
"""
from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from . import limits
from .errors import DiagramError, Location

BOM = "\ufeff"
LINE_BREAKS = "\n\r\x85\u2028\u2029"


def read_text(path: Path | str, shown: str | None = None) -> str:
    """The text of the file at `path` (messages name it as `shown`, default the path)."""
    shown = shown or str(path)
    max_bytes = limits.get("file_bytes")
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused below)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except ValueError:  # a NUL byte in the path
        raise DiagramError("the path contains a NUL byte", Location(_printable(shown)),
                           hint="check how the path was written (a stray \\0 in the file name)") from None
    except FileNotFoundError:
        raise DiagramError("file not found", Location(shown),
                           hint="check the path (relative paths in a diagram are relative to that file)") from None
    except OSError as exc:
        raise DiagramError(f"cannot read file: {_reason(exc)}", Location(shown)) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise DiagramError(f"not a file: {_kind(info.st_mode)}", Location(shown),
                               hint="give the path of a text file")
        if info.st_size > max_bytes:
            raise DiagramError(f"file is larger than {max_bytes:,} bytes", Location(shown),
                               hint=limits.how_to_raise("file_bytes"))
        data = _read_at_most(fd, max_bytes + 1)
    except OSError as exc:
        raise DiagramError(f"cannot read file: {_reason(exc)}", Location(shown)) from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:  # grew while being read
        raise DiagramError(f"file is larger than {max_bytes:,} bytes", Location(shown),
                           hint=limits.how_to_raise("file_bytes"))
    return decode_utf8(data, shown)


def decode_utf8(data: bytes, shown: str) -> str:
    """`data` as text without a leading BOM; invalid UTF-8 is located at its first bad byte."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, col = position_of(data, exc.start)
        raise DiagramError(f"file is not valid UTF-8: byte 0x{data[exc.start]:02x} at offset {exc.start}",
                           Location(shown, line, col),
                           hint="save the file as UTF-8 (most editors: 'Save with encoding')") from None
    return text[1:] if text.startswith(BOM) else text


def position_of(data: bytes, offset: int) -> tuple[int, int]:
    """1-based line and column (in characters) of byte `offset` in `data`, whose first `offset`
    bytes are UTF-8; lines break as YAML's do (LF, CR, CR LF, NEL, LS, PS)."""
    before = data[:offset].decode("utf-8", errors="replace").replace("\r\n", "\n")
    last = max(before.rfind(c) for c in LINE_BREAKS)
    return 1 + sum(before.count(c) for c in LINE_BREAKS), len(before) - last


def _read_at_most(fd: int, n: int) -> bytes:
    chunks, got = [], 0
    while got < n:
        chunk = os.read(fd, min(1 << 20, n - got))
        if not chunk:
            break
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "of an unknown kind"


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ELOOP:
        return "a loop of symbolic links"
    return exc.strerror or str(exc)


def _printable(text: str) -> str:
    return text.replace("\0", "\\0")
