"""Private cache folders: the one rule every on-disk cache of blockrun follows.

A cache holds files that blockrun later executes or unpickles (numba's index and machine
code, generated modules), so a cache folder another user can write into lets that user run
code as you. `private_cache_dir` therefore gives a folder only if it is private, and
otherwise None after saying once why (a `CacheWarning`): the caller then works without a
disk cache. It never falls back to a shared folder such as ``/tmp``.

The rule (POSIX; on systems without uids, such as Windows, the folder is only created):

* The folder is ``$XDG_CACHE_HOME/blockrun/<name>`` (``~/.cache/blockrun/<name>`` when
  XDG_CACHE_HOME is unset or relative, as the XDG spec says), or one the caller names.
  Missing folders are created with mode 0700; the parent of the cache home must exist
  (blockrun does not create a home folder).
* Every folder a name is looked up in on the way, following symlinks as the kernel does,
  must belong to you or to root and must not be writable by group or others unless it is
  sticky (as ``/tmp`` is): otherwise someone else could rename the cache folder away and
  put their own in its place.
* The cache folder itself must be a real folder (not a symlink: it is opened with
  O_NOFOLLOW | O_DIRECTORY), owned by you and not writable by group or others. A folder
  that passes but can be read by others (an older blockrun made it 0755) is tightened to
  exactly 0700, so the cache ends up readable only by you. A folder writable by others is
  refused, not repaired: what is in it may already be planted.

`untrusted_file` applies the same rule to one file inside such a folder (callers check
every file they would read before reading it).
"""
from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

__all__ = ["CacheWarning", "NotPrivate", "cache_home", "private_dir", "private_cache_dir", "untrusted_file",
           "warn_not_used", "warn_once"]

_POSIX = hasattr(os, "geteuid")
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_MAX_SYMLINKS = 40  # as Linux's MAXSYMLINKS

# the warnings already given in this process: each is said once
_warned: set[str] = set()


class CacheWarning(UserWarning):
    """A cache folder was not used: which one, why, and how to fix it are in the message."""


class NotPrivate(Exception):
    """`path` cannot be used as a private folder; `reason` says why (a phrase, no full stop)."""

    def __init__(self, path: str | os.PathLike, reason: str) -> None:
        super().__init__(reason)
        self.path = os.fspath(path)
        self.reason = reason


def cache_home() -> Path:
    """$XDG_CACHE_HOME when it is an absolute path, else ~/.cache (raises `NotPrivate` when
    there is no home folder)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if base and os.path.isabs(base):
        return Path(base)
    try:
        home = Path.home()
    except (RuntimeError, KeyError):  # HOME unset and no password entry for this uid
        raise NotPrivate("~/.cache", "there is no home folder (HOME is not set)") from None
    if not home.is_absolute():
        raise NotPrivate(home, f"the home folder {str(home)!r} is not an absolute path")
    return home / ".cache"


def _mode(st: os.stat_result) -> str:
    return oct(stat.S_IMODE(st.st_mode))[2:].rjust(4, "0")


def _check_lookup_dir(path: str, st: os.stat_result) -> None:
    """A folder names are looked up in: nobody but you or root may change its entries."""
    if not _POSIX:
        return
    if st.st_uid not in (0, os.geteuid()):
        raise NotPrivate(path, f"{path} belongs to uid {st.st_uid}, not to you (uid {os.geteuid()}) or root")
    if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
        raise NotPrivate(path, f"{path} is writable by other users (mode {_mode(st)})")


def _walk(path: str, depth: int = 0) -> tuple[str, list[str]]:
    """Resolve absolute `path` one name at a time as the kernel does (symlinks followed, ``..``
    taken physically), checking each folder a name is looked up in. Returns the real path of
    the longest existing prefix and the names below it that do not exist yet."""
    if depth > _MAX_SYMLINKS:
        raise NotPrivate(path, f"too many levels of symlinks in {path}")
    parts = path.split(os.sep)
    cur = os.sep
    _check_lookup_dir(cur, os.stat(cur))
    for i, name in enumerate(parts):
        if name in ("", "."):
            continue
        if name == "..":
            cur = os.path.dirname(cur)
            continue
        nxt = os.path.join(cur, name)
        try:
            st = os.lstat(nxt)
        except FileNotFoundError:
            missing = [p for p in parts[i:] if p not in ("", ".")]
            if ".." in missing:
                raise NotPrivate(path, f"{path} has '..' below the missing folder {nxt}") from None
            return cur, missing
        if stat.S_ISLNK(st.st_mode):
            target = os.path.join(cur, os.readlink(nxt))  # an absolute target replaces cur
            real, missing = _walk(target, depth + 1)
            if missing:
                raise NotPrivate(path, f"{nxt} is a symlink to the missing folder {target}")
            nxt, st = real, os.stat(real)
        if not stat.S_ISDIR(st.st_mode):
            raise NotPrivate(path, f"{nxt} is not a folder")
        _check_lookup_dir(nxt, st)
        cur = nxt
    return cur, []


def _mkdir_checked(path: str) -> None:
    """Create one folder with mode 0700 (umask can only take bits away); if it appeared in
    the meantime it must pass as a folder names are looked up in."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        st = os.lstat(path)
        if not stat.S_ISDIR(st.st_mode):
            raise NotPrivate(path, f"{path} is not a folder") from None
        _check_lookup_dir(path, st)


def private_dir(path: str | os.PathLike) -> Path:
    """Create or check the folder `path` under the rule of this module; returns its real path
    (symlinks above it resolved). Raises `NotPrivate` with the reason."""
    full = os.path.join(os.getcwd(), os.fspath(path)).rstrip(os.sep)
    parent, leaf = os.path.split(full)
    if leaf in ("", ".", ".."):
        raise NotPrivate(full, f"{full} does not name a folder")
    if not _POSIX:  # no uids to check (Windows: the profile's folders are the user's own)
        try:
            os.makedirs(full, exist_ok=True)
        except OSError as exc:
            raise NotPrivate(full, f"cannot create {full}: {exc.strerror or exc}") from None
        return Path(full)
    try:
        real, missing = _walk(parent)
        for name in missing:
            real = os.path.join(real, name)
            _mkdir_checked(real)
        final = os.path.join(real, leaf)
        try:
            os.mkdir(final, 0o700)
        except FileExistsError:
            pass
        try:
            fd = os.open(final, os.O_RDONLY | _DIRECTORY | _NOFOLLOW)
        except OSError as exc:
            if os.path.islink(final):
                raise NotPrivate(final, f"{final} is a symlink (a cache folder must be a real folder)") from None
            if not os.path.isdir(final):
                raise NotPrivate(final, f"{final} is not a folder") from None
            raise NotPrivate(final, f"cannot open {final}: {exc.strerror}") from None
        try:
            st = os.fstat(fd)
            if st.st_uid != os.geteuid():
                raise NotPrivate(final, f"{final} belongs to uid {st.st_uid}, not to you (uid {os.geteuid()})")
            if st.st_mode & 0o022:
                raise NotPrivate(final, f"{final} is writable by other users (mode {_mode(st)})")
            if stat.S_IMODE(st.st_mode) != 0o700:
                os.fchmod(fd, 0o700)  # ours and not writable by others: only tighten
        finally:
            os.close(fd)
        return Path(final)
    except NotPrivate:
        raise
    except OSError as exc:  # cannot create (read-only, a file in the way, no permission, ...)
        where = exc.filename if exc.filename else full
        raise NotPrivate(where, f"cannot create {where}: {exc.strerror or exc}") from None


def untrusted_file(path: str | os.PathLike) -> str | None:
    """Why the file `path` in a private folder must not be read (a symlink, not a regular
    file, someone else's, writable by others), or None if it is fine or does not exist."""
    path = os.fspath(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(st.st_mode):
        return f"{path} is a symlink"
    if not stat.S_ISREG(st.st_mode):
        return f"{path} is not a regular file"
    if _POSIX and st.st_uid != os.geteuid():
        return f"{path} belongs to uid {st.st_uid}, not to you (uid {os.geteuid()})"
    if _POSIX and st.st_mode & 0o022:
        return f"{path} is writable by other users (mode {_mode(st)})"
    return None


def warn_once(message: str) -> None:
    """Issue `message` as a `CacheWarning`, once per process."""
    if message in _warned:
        return
    _warned.add(message)
    warnings.warn(message, CacheWarning, stacklevel=3)


def warn_not_used(path: str | os.PathLike, reason: str, without: str, fix: str | None = None) -> None:
    """Say once (a `CacheWarning`) that the cache folder `path` is not used, why (`reason`),
    what happens instead (`without`) and how to fix it (`fix`, by default: set XDG_CACHE_HOME)."""
    fix = fix or ("set XDG_CACHE_HOME to a folder that only you can write to "
                  "(blockrun creates its folders there with mode 0700)")
    warn_once(f"not using the cache folder {os.fspath(path)}: {reason}; {without}. To keep a cache, {fix}")


def private_cache_dir(name: str, directory: str | os.PathLike | None = None, *, without: str) -> Path | None:
    """The private folder ``cache_home()/blockrun/<name>``, or `directory` when given (made and
    checked by `private_dir`); None, after one `CacheWarning`, when there is none.

    `without` says what the caller does instead (e.g. "numba compiles in memory"), for the
    warning."""
    if directory is not None:
        where: str | os.PathLike = directory
        fix = "pass a cache folder that only you can write to (it is made with mode 0700)"
    else:
        fix = None
        try:
            home = cache_home()
        except NotPrivate as exc:
            warn_not_used(exc.path, exc.reason, without, fix)
            return None
        where = home / "blockrun" / name
        if not home.parent.is_dir():
            warn_not_used(where, f"{home.parent} does not exist", without, fix)
            return None
    try:
        return private_dir(where)
    except NotPrivate as exc:
        warn_not_used(where, exc.reason, without, fix)
        return None
