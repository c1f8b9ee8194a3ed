"""A run's output folder: built privately beside ``--out``, then put in place as a whole.

A run never writes into ``--out`` itself. It writes into a fresh sibling folder
``.NAME.tmp-PID-XXXXXX`` (same parent, so the same file system; owner-only, as mkdtemp makes
it) and, once everything is written, puts that folder in place of ``--out`` in one step:
``renameat2(RENAME_EXCHANGE)`` where Linux and the file system offer it, otherwise a rename
of the old folder to ``.NAME.old-PID-XXXXXX`` and of the new one to NAME. So

- the folder describes exactly one run: nothing of an earlier run is left in it (a smaller
  sweep leaves no stale ``instances/NNN/``);
- a reader never sees a half-written folder, and the earlier results survive any
  interruption: until the swap they are untouched, and a crash between the two renames of
  the fallback leaves them in ``.NAME.old-PID-*``, which the next run into the same ``--out``
  puts back (`recover_leftovers`);
- a write that fails leaves the earlier results as they were and removes the new partial
  files (`OutputFolder.discard`).

A folder is replaced only if blockrun wrote everything in it (`first_foreign`): a file of the
user's (``notes.txt``) makes the run refuse before it starts (exit 2), never silently lose it.
"""
from __future__ import annotations

import ctypes
import errno
import os
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ..base.errors import DiagramError, Location, OutputError

#: The files blockrun writes into a run's folder and into each instances/NNN/ of a sweep.
RUN_FILES = frozenset({"run.json", "signals.csv", "signals.npz", "signals.parquet"})
TOP_FILES = RUN_FILES | {"summary.csv", "summary.parquet"}
#: A batch's traces/ dataset (traceset.py): instance=K/ folders, each with its part file.
TRACES, PART = "traces", "part-0.parquet"
TRACE_PARTITION = re.compile(r"instance=(0|[1-9][0-9]*)\Z")
#: Figures (--plot, 'blockrun plot'): any name, these suffixes.
FIGURE_SUFFIXES = frozenset({".png", ".svg", ".pdf"})
INSTANCE_FOLDER = re.compile(r"[0-9]{3,}\Z")
#: Longest NAME in the private folder names, so that they stay within NAME_MAX (255 bytes).
_NAME_CHARS = 100


def _owned_file(entry: os.DirEntry, names: frozenset[str]) -> bool:
    """A regular file (not a link) blockrun writes: one of `names`, a figure, or the temporary of
    one of `names` that an interrupted write left (``.signals.csv.XXXX``, atomic.py)."""
    if not entry.is_file(follow_symlinks=False):
        return False
    name = entry.name
    if name in names:
        return True
    if name.startswith("."):
        return any(name.startswith(f".{n}.") for n in names)
    return os.path.splitext(name)[1] in FIGURE_SUFFIXES


def first_foreign(folder: Path) -> Path | None:
    """The first entry (in name order) of an existing output folder that blockrun did not
    write, or None when blockrun owns all of it. Links count as foreign: they are not followed."""
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        if entry.name == "instances" and entry.is_dir(follow_symlinks=False):
            for inst in sorted(os.scandir(entry.path), key=lambda e: e.name):
                if not (INSTANCE_FOLDER.match(inst.name) and inst.is_dir(follow_symlinks=False)):
                    return Path(inst.path)
                for f in sorted(os.scandir(inst.path), key=lambda e: e.name):
                    if not _owned_file(f, RUN_FILES):
                        return Path(f.path)
        elif entry.name == TRACES and entry.is_dir(follow_symlinks=False):
            foreign = _first_foreign_part(Path(entry.path))
            if foreign is not None:
                return foreign
        elif not _owned_file(entry, TOP_FILES):
            return Path(entry.path)
    return None


def _first_foreign_part(traces: Path) -> Path | None:
    """The first entry of a traces/ dataset that blockrun did not write (see `first_foreign`)."""
    for part in sorted(os.scandir(traces), key=lambda e: e.name):
        if not (TRACE_PARTITION.match(part.name) and part.is_dir(follow_symlinks=False)):
            return Path(part.path)
        for f in sorted(os.scandir(part.path), key=lambda e: e.name):
            if not _owned_file(f, frozenset({PART})) or os.path.splitext(f.name)[1] in FIGURE_SUFFIXES:
                return Path(f.path)
    return None


def _stem(target: Path) -> str:
    return target.name[:_NAME_CHARS]


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # someone else's process (or not ours to judge): leave its folder alone
    return True


def _leftovers(target: Path) -> list[tuple[str, Path]]:
    """('tmp' | 'old', path) of the private folders of runs into `target` whose process is gone
    (killed, or a crash), owned by this user; never a link."""
    pattern = re.compile(re.escape(f".{_stem(target)}.") + r"(tmp|old)-([0-9]+)-[^/]*\Z")
    found = []
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return []
    for entry in entries:
        m = pattern.match(entry.name)
        if not m or not entry.is_dir(follow_symlinks=False):
            continue
        try:
            if entry.stat(follow_symlinks=False).st_uid != os.getuid() or _pid_alive(int(m.group(2))):
                continue
        except (OSError, ValueError):
            continue
        found.append((m.group(1), Path(entry.path)))
    return sorted(found, key=lambda kp: kp[1].name)


def recover_leftovers(target: Path) -> list[str]:
    """Tidy what runs into `target` that died (SIGKILL, power loss) left beside it: a run that
    died between the two renames of a replacement left its earlier results as ``.NAME.old-*``
    and no NAME, so they are put back; the other private folders hold a dead run's partial
    output (or results it had already replaced) and are removed. Returns notes to print."""
    notes = []
    for kind, path in _leftovers(target):
        if kind == "old" and not os.path.lexists(target):
            try:
                os.rename(path, target)
                notes.append(f"note: put back the results in {target}/ that an interrupted run had "
                             f"moved to {path.name}")
                continue
            except OSError:
                pass
        shutil.rmtree(path, ignore_errors=True)
    return notes


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 with RENAME_EXCHANGE). False where the
    system or the file system does not offer it; OSError for any other failure."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _usage(out: Path, message: str, hint: str) -> DiagramError:
    return DiagramError(f"--out {out}: {message}", Location("<command line>"), hint=hint)


@dataclass
class OutputFolder:
    """Where a run writes (`work`) and what it will replace (`target`, the resolved --out)."""

    out: Path              # --out as the user gave it (for messages)
    target: Path           # the folder that is replaced (links resolved)
    work: Path             # the private folder the run writes into
    previous: str | None   # the status in the run.json being replaced (None: there is none)
    had_results: bool      # `target` existed and was not empty
    mode: int              # permissions of the finished folder (the old folder's, or umask's)
    notes: list[str] = field(default_factory=list)
    committed: bool = False
    kept: bool = False     # a failed commit leaves the results in `work` (and says so)

    def shown(self, path: str | os.PathLike) -> Path:
        """The path a file written in `work` will have once the folder is in place."""
        p = Path(path)
        try:
            return self.out / p.relative_to(self.work)
        except ValueError:
            return p

    def commit(self) -> None:
        """Put `work` in place of `target` (OutputError if that fails: the new results are then
        left in `work` and the message says so)."""
        try:
            os.chmod(self.work, self.mode)
            try:
                os.rename(self.work, self.target)  # no folder there, or an empty one: one atomic step
                self.committed = True
                return
            except OSError as exc:
                if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
            foreign = first_foreign(self.target)
            if foreign is not None:  # written while the run went: keep both, say where the run is
                raise OutputError(self.target, OSError(errno.EEXIST, f"{self.shown_foreign(foreign)} appeared "
                                  "there during the run, and blockrun does not replace a folder holding "
                                  "files it did not write"), action="replace",
                                  hint=f"this run's results are in {self.work}; move them where you want them")
            if _exchange(self.work, self.target):
                self.committed = True
                shutil.rmtree(self.work, ignore_errors=True)  # (it now holds the earlier results)
                return
            old = Path(tempfile.mkdtemp(prefix=f".{_stem(self.target)}.old-{os.getpid()}-", dir=self.target.parent))
            os.rename(self.target, old)   # replaces the empty `old`
            os.rename(self.work, self.target)
            self.committed = True
            shutil.rmtree(old, ignore_errors=True)
        except OSError as exc:
            self.kept = True
            raise OutputError(self.target, exc, action="replace",
                              hint=f"this run's results are in {self.work}") from None
        except OutputError:
            self.kept = True
            raise

    def shown_foreign(self, path: Path) -> Path:
        return self.out / path.relative_to(self.target)

    def discard(self) -> None:
        """Remove the private folder of a run that is not put in place (nothing partial is left)."""
        if not (self.committed or self.kept):
            shutil.rmtree(self.work, ignore_errors=True)

    def restart(self) -> None:
        """A fresh, empty private folder (after `discard`), e.g. for a run.json that says the run failed."""
        self.work = Path(tempfile.mkdtemp(prefix=f".{_stem(self.target)}.tmp-{os.getpid()}-", dir=self.target.parent))
        self.committed = self.kept = False


def _previous_status(path: Path) -> str | None:
    import json
    try:
        status = json.loads(path.read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError, AttributeError):
        return None
    return status if isinstance(status, str) else None


def _ordinary_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def prepare(out: Path) -> OutputFolder:
    """Check --out before a run starts and make the private folder the run writes into.
    A usage problem (a file in the way, a folder holding files blockrun did not write, the
    current folder, a mount point, a place that cannot be written) is a DiagramError (exit 2)."""
    out = Path(out)
    target = Path(os.path.realpath(out))
    if os.path.lexists(target) and not target.is_dir():
        raise _usage(out, "cannot create the output folder: it is an existing file",
                     "give --out a folder path (it is created if needed), not an existing file")
    cwd = Path(os.path.realpath(os.getcwd()))
    if target == cwd or target in cwd.parents:
        raise _usage(out, "is the current folder (or contains it); a run replaces its output folder as a whole",
                     f"give a folder inside it, e.g. --out {out / 'run'}")
    if target.is_dir() and os.path.ismount(target):
        raise _usage(out, "is a mount point; a run replaces its output folder as a whole",
                     f"give a folder inside it, e.g. --out {out / 'run'}")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        where = f" ({exc.filename} is a file)" if isinstance(exc, (FileExistsError, NotADirectoryError)) else ""
        raise _usage(out, f"cannot create the output folder ({exc.strerror}){where}",
                     "give --out a folder path (it is created if needed), not an existing file") from None
    notes = recover_leftovers(target)
    had_results, previous, mode = False, None, _ordinary_mode()
    if target.is_dir():
        try:
            foreign = first_foreign(target)
            had_results = any(os.scandir(target))
            mode = os.stat(target).st_mode & 0o7777
        except OSError as exc:
            raise _usage(out, f"cannot read the folder ({exc.strerror})", "choose another --out") from None
        if foreign is not None:
            shown = out / foreign.relative_to(target)
            raise _usage(out, f"the folder holds {shown}, which blockrun did not write; a run replaces its "
                              "output folder as a whole",
                         f"use another --out, or move {shown} out of it (blockrun owns run.json, "
                         "signals.*, summary.csv, instances/ and figures)")
        previous = _previous_status(target / "run.json")
    try:
        work = Path(tempfile.mkdtemp(prefix=f".{_stem(target)}.tmp-{os.getpid()}-", dir=target.parent))
    except OSError as exc:
        raise _usage(out, f"cannot create the output folder in {target.parent} ({exc.strerror})",
                     OutputError(target, exc).hint or "choose another --out") from None
    return OutputFolder(out, target, work, previous, had_results, mode, notes)
