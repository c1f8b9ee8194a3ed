"""Cache folders are used only when private (issue 17, item 1: code from a planted numba cache).

A cache holds files blockrun executes or unpickles, so a folder someone else can write into
would let them run code as you. `blockrun.engine.backends.cachedir` gives a folder only if it is yours,
mode 0700, not a symlink and reached through folders nobody else can change; otherwise there
is no disk cache and one `CacheWarning` says why. The planted-cache tests put files that
would create a marker file when executed or unpickled where the old code read them, and
check that the marker never appears.
"""
from __future__ import annotations

import builtins
import hashlib
import importlib.util
import os
import pickle
import shutil
import stat
import subprocess
import sys
import tempfile
import textwrap
from importlib import _bootstrap_external
from pathlib import Path

import numpy as np
import pytest

from blockrun.engine.backends import cachedir
from blockrun.engine import compile, load_text
from blockrun.engine.backends.cachedir import CacheWarning, NotPrivate, private_cache_dir, private_dir
from blockrun.engine.backends.fused import FusedSimulation

OTHER_UID = 65534  # nobody
needs_root = pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0,
                                reason="giving a folder to another uid (chown) needs root")
WITHOUT = "the test works without a cache"


@pytest.fixture(autouse=True)
def fresh_environment(monkeypatch, tmp_path):
    """Each test: its own XDG_CACHE_HOME and HOME, and warnings not yet given."""
    monkeypatch.setattr(cachedir, "_warned", set())
    (tmp_path / "home").mkdir(mode=0o700)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.lstat(path).st_mode)


def _refused(match: str, name: str = "numba", directory=None) -> str:
    """private_cache_dir gives None with one CacheWarning matching `match`; returns its text."""
    with pytest.warns(CacheWarning, match=match) as caught:
        assert private_cache_dir(name, directory, without=WITHOUT) is None
    assert len(caught) == 1
    return str(caught[0].message)


# -- the folder rule ------------------------------------------------------------------------------------


def test_the_cache_folders_are_made_with_mode_0700(tmp_path):
    folder = private_cache_dir("numba", without=WITHOUT)
    assert folder == tmp_path / "xdg" / "blockrun" / "numba" and folder.is_dir()
    for p in (tmp_path / "xdg", tmp_path / "xdg" / "blockrun", folder):
        assert _mode(p) == 0o700
    assert private_cache_dir("numba", without=WITHOUT) == folder   # an existing private folder: used


def test_without_xdg_the_folder_is_in_home(tmp_path, monkeypatch):
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert private_cache_dir("compile", without=WITHOUT) == tmp_path / "home" / ".cache" / "blockrun" / "compile"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/xdg")   # the XDG spec: a relative path is ignored
    assert private_cache_dir("compile", without=WITHOUT) == tmp_path / "home" / ".cache" / "blockrun" / "compile"


def test_an_own_folder_readable_by_others_is_tightened_to_0700(tmp_path):
    folder = tmp_path / "xdg" / "blockrun" / "numba"
    folder.mkdir(parents=True)
    folder.chmod(0o755)   # as an older blockrun made it
    assert private_cache_dir("numba", without=WITHOUT) == folder and _mode(folder) == 0o700


def test_a_world_writable_folder_is_refused_not_repaired(tmp_path):
    folder = tmp_path / "xdg" / "blockrun" / "numba"
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    text = _refused(r"is writable by other users \(mode 0777\)")
    assert str(folder) in text and "set XDG_CACHE_HOME to a folder that only you can write to" in text
    assert WITHOUT in text and _mode(folder) == 0o777


@needs_root
def test_a_folder_of_another_user_is_refused(tmp_path):
    folder = tmp_path / "xdg" / "blockrun" / "numba"
    folder.mkdir(parents=True, mode=0o700)
    os.chown(folder, OTHER_UID, OTHER_UID)
    _refused(f"belongs to uid {OTHER_UID}, not to you")


@needs_root
def test_a_home_of_another_user_is_refused(tmp_path, monkeypatch):
    """`sudo blockrun` keeping alice's HOME: alice could swap ~/.cache/blockrun at any time."""
    monkeypatch.delenv("XDG_CACHE_HOME")
    os.chown(tmp_path / "home", OTHER_UID, OTHER_UID)
    _refused(f"{tmp_path / 'home'} belongs to uid {OTHER_UID}, not to you")


def test_a_folder_on_the_way_writable_by_others_is_refused_unless_sticky(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)  # anyone could rename our folder away and put theirs in its place
    monkeypatch.setenv("XDG_CACHE_HOME", str(shared / "xdg"))
    _refused(f"{shared} is writable by other users")
    shared.chmod(0o1777)  # sticky, as /tmp: only the owner of an entry may rename it
    assert private_cache_dir("numba", without=WITHOUT) == shared / "xdg" / "blockrun" / "numba"


def test_the_cache_folder_itself_must_not_be_a_symlink(tmp_path):
    real = tmp_path / "real"
    real.mkdir(mode=0o700)   # private, and ours: still refused, a cache folder is a real folder
    (tmp_path / "xdg" / "blockrun").mkdir(parents=True)
    (tmp_path / "xdg" / "blockrun" / "numba").symlink_to(real)
    _refused("numba is a symlink")


def test_symlinks_above_the_folder_are_followed_and_checked(tmp_path, monkeypatch):
    real = tmp_path / "disk" / "cache"
    real.mkdir(parents=True)
    (tmp_path / "link").symlink_to(real)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "link"))
    assert private_cache_dir("numba", without=WITHOUT) == real / "blockrun" / "numba"
    (tmp_path / "disk").chmod(0o777)  # the folder the link leads through is not safe
    _refused(f"{tmp_path / 'disk'} is writable by other users")


def test_xdg_cache_home_pointing_at_a_file(tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("x")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "afile"))
    _refused(f"{tmp_path / 'afile'} is not a folder")


def test_a_missing_home_is_not_created(tmp_path, monkeypatch):
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "gone" / "home"))
    _refused(f"{tmp_path / 'gone' / 'home'} does not exist")
    assert not (tmp_path / "gone").exists()


def test_no_home_at_all(monkeypatch):
    monkeypatch.delenv("XDG_CACHE_HOME")

    def no_home():
        raise RuntimeError("Could not determine home directory.")
    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    _refused(r"there is no home folder \(HOME is not set\)")


def test_a_folder_that_cannot_be_created_is_named_with_the_cause(tmp_path, monkeypatch):
    real_mkdir = os.mkdir

    def read_only(path, mode=0o777, **kw):
        if str(path).startswith(str(tmp_path / "xdg")):
            raise OSError(30, "Read-only file system", str(path))   # EROFS
        return real_mkdir(path, mode, **kw)
    monkeypatch.setattr(os, "mkdir", read_only)
    _refused(f"cannot create {tmp_path / 'xdg'}: Read-only file system")


@pytest.mark.skipif(shutil.which("unshare") is None, reason="needs unshare(1) for a private mount")
def test_a_read_only_home_gives_no_cache_and_says_so(tmp_path):
    """A real read-only file system as HOME: a tmpfs mounted read-only in a private mount
    namespace of a child process (nothing to clean up)."""
    home = tmp_path / "rohome"
    home.mkdir()
    child = textwrap.dedent("""
        import os, warnings
        from blockrun.engine.backends.cachedir import private_cache_dir
        os.environ.pop("XDG_CACHE_HOME", None)
        warnings.simplefilter("always")
        print(private_cache_dir("numba", without="no cache"))
    """)
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("no permission for a private mount namespace")
    script = 'mount -t tmpfs -o ro,size=64k tmpfs "$1" && exec "$2" -c "$3"'
    out = subprocess.run(["unshare", "-m", "sh", "-c", script, "sh", str(home), sys.executable, child],
                         env=dict(os.environ, HOME=str(home)), capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "None"
    assert f"cannot create {home / '.cache'}: Read-only file system" in out.stderr
    assert "To keep a cache, set XDG_CACHE_HOME" in out.stderr


def test_each_warning_is_given_once_per_process(tmp_path):
    (tmp_path / "xdg").write_text("not a folder")
    _refused("is not a folder")
    with pytest.warns() as caught:  # nothing new to say the second time
        assert private_cache_dir("numba", without=WITHOUT) is None
        import warnings
        warnings.warn("sentinel", UserWarning)
    assert [str(w.message) for w in caught] == ["sentinel"]


def test_private_dir_raises_with_the_reason(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(NotPrivate) as err:
        private_dir(tmp_path / "f")
    assert err.value.reason == f"{tmp_path / 'f'} is not a folder" and err.value.path == str(tmp_path / "f")
    with pytest.raises(NotPrivate, match="too many levels of symlinks"):
        (tmp_path / "loop").symlink_to(tmp_path / "loop")
        private_dir(tmp_path / "loop" / "x")


# -- planted numba caches ---------------------------------------------------------------------------------

import numba  # noqa: E402  (the `test` extra installs it)

from blockrun.engine.backends import numba_backend, numbacache  # noqa: E402
from blockrun.engine.backends.numba_backend import NumbaSimulation  # noqa: E402
from blockrun.engine.backends.numbagen import NumbaGenerator  # noqa: E402


class _Payload:
    """Unpickling it runs `code` (what a planted numba index would do)."""

    def __init__(self, code: str) -> None:
        self.code = code

    def __reduce__(self):
        return (exec, (self.code,))


def _tiny(value: float):
    """The smallest diagram numba compiles (a different `value`: a different module)."""
    return compile(load_text(textwrap.dedent(f"""
    blockrun: 1
    simulation: {{t_end: 0.05, dt: 0.01}}
    blocks:
      c: {{type: Constant, value: {value}}}
      x: {{type: Integrator, inputs: [c]}}
    record: {{x: x}}
    """), "<test>"))


def _plant(folder: Path, plan, marker: Path) -> str:
    """Put in `folder` what numba and the import would run: the module br_<sha>.py, numba's
    index of each of its functions (a pickle) and an unchecked hash-based .pyc (Python loads
    it without looking at the source); each creates `marker`. Returns the module's sha."""
    source = NumbaGenerator(plan).generate_module()
    sha = hashlib.sha256(source.encode()).hexdigest()
    run = f"open({str(marker)!r}, 'w').close()\n"
    (folder / "__pycache__").mkdir(parents=True, exist_ok=True)
    module = folder / f"br_{sha}.py"
    module.write_text(run + source)
    pyc = _bootstrap_external._code_to_hash_pyc(builtins.compile(run, str(module), "exec"),
                                                importlib.util.source_hash(module.read_bytes()), checked=False)
    Path(importlib.util.cache_from_source(str(module))).write_bytes(pyc)
    tag = f"py{sys.version_info[0]}{sys.version_info[1]}{getattr(sys, 'abiflags', '')}"
    for code in builtins.compile(source, str(module), "exec").co_consts:
        if hasattr(code, "co_firstlineno"):  # step, observe, run_chunk: as numba names their index
            index = folder / "__pycache__" / f"br_{sha}.{code.co_name}-{code.co_firstlineno}.{tag}.nbi"
            index.write_bytes(pickle.dumps(_Payload(run)))
    return sha


def _gave_the_fused_trace(sim, plan) -> None:
    np.testing.assert_allclose(sim.run().table(), FusedSimulation(plan).run().table(), rtol=1e-12)


@pytest.mark.parametrize("case", ["fallback in TMPDIR", "cache folder of another user", "cache folder 0777",
                                  "cache folder a symlink"])
def test_a_planted_numba_cache_is_never_loaded(tmp_path, monkeypatch, case):
    """The old code fell back to $TMPDIR/blockrun-numba-<uid> when its folder could not be
    made, and used a folder of someone else's as it found it: numba unpickled the index.
    The planted folder and files are mode 0777 (and, as root, belong to another uid)."""
    root = hasattr(os, "geteuid") and os.geteuid() == 0
    if case == "cache folder of another user" and not root:
        pytest.skip("giving a folder to another uid (chown) needs root")
    monkeypatch.setattr(numba_backend, "_MODULES", {})
    plan, marker = _tiny(1.0 + len(case)), tmp_path / "marker"
    xdg = tmp_path / "xdg"
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    if case == "fallback in TMPDIR":
        xdg.write_text("")   # XDG_CACHE_HOME is a file: the cache folder cannot be made
        planted = tmp_path / "tmp" / f"blockrun-numba-{os.getuid()}"
    elif case == "cache folder a symlink":
        planted = tmp_path / "tmp" / "theirs"
        (xdg / "blockrun").mkdir(parents=True)
        (xdg / "blockrun" / "numba").symlink_to(planted)
    else:
        planted = xdg / "blockrun" / "numba"
    planted.mkdir(parents=True)
    _plant(planted, plan, marker)
    for p in [planted, *planted.rglob("*")]:
        if root:
            os.chown(p, OTHER_UID, OTHER_UID)
        p.chmod(0o777)
    before = sorted(p.name for p in planted.rglob("*"))
    with pytest.warns(CacheWarning, match="not using the cache folder .* numba compiles in memory"):
        sim = NumbaSimulation(plan)
    assert not marker.exists()
    assert sim.code.path is None and sorted(p.name for p in planted.rglob("*")) == before  # nothing written
    _gave_the_fused_trace(sim, plan)
    assert not marker.exists()


def test_a_tampered_module_and_a_planted_pyc_in_the_own_cache_are_not_run(tmp_path, monkeypatch):
    """The module is compiled from the generated text: a br_<sha>.py that does not match its
    name is replaced (and said so), a .pyc beside it is never imported; numba's own cache goes
    to the checked __pycache__, even with NUMBA_CACHE_DIR set elsewhere."""
    monkeypatch.setattr(numba_backend, "_MODULES", {})
    elsewhere = tmp_path / "numba-cache-dir"
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(elsewhere))
    plan, marker = _tiny(7.0), tmp_path / "marker"
    folder = private_cache_dir("numba", without=WITHOUT)
    sha = _plant(folder, plan, marker)
    for index in (folder / "__pycache__").glob("*.nbi"):
        index.unlink()  # ours would be accepted: this test is about the module and its .pyc
    with pytest.warns(CacheWarning, match=r"replaced .*br_\w+\.py: its content did not match"):
        sim = NumbaSimulation(plan)
    assert not marker.exists()
    assert sim.code.path == folder / f"br_{sha}.py" and sim.code.path.read_text() == sim.code.source
    assert len(list((folder / "__pycache__").glob(f"br_{sha}.*.nbi"))) == 3 and not elsewhere.exists()
    assert _mode(folder / "__pycache__") == 0o700
    _gave_the_fused_trace(sim, plan)
    assert not marker.exists()


@pytest.mark.parametrize("how", ["foreign", "world-writable", "symlink"])
def test_a_suspicious_file_in_numbas_cache_folder_turns_the_disk_cache_off(tmp_path, how):
    """Checked before numba could read it (no compile needed to see the decision)."""
    if how == "foreign" and os.geteuid() != 0:
        pytest.skip("chown needs root")
    folder = private_cache_dir("numba", without=WITHOUT)
    sha = "ab" * 32
    index = folder / "__pycache__" / f"br_{sha}.step-12.py311.nbi"
    index.parent.mkdir(mode=0o700)
    if how == "symlink":
        (tmp_path / "planted.nbi").write_bytes(pickle.dumps(_Payload("raise SystemExit")))
        index.symlink_to(tmp_path / "planted.nbi")
    else:
        index.write_bytes(pickle.dumps(_Payload("raise SystemExit")))
        if how == "foreign":
            os.chown(index, OTHER_UID, OTHER_UID)
        else:
            index.chmod(0o666)
    with pytest.warns(CacheWarning, match=r"numba would unpickle it\); numba compiles in memory") as caught:
        path, _ = numbacache.place(None, sha, "# source\n")
    assert path is None and f"delete the folder {folder}" in str(caught[0].message)
    (folder / "__pycache__" / f"br_{'cd' * 32}.step-12.py311.nbi").write_bytes(b"")  # another module's: ours
    assert numbacache.place(None, "cd" * 32, "# source\n")[0] == folder / f"br_{'cd' * 32}.py"


def test_the_cli_says_why_there_is_no_cache_and_runs(tmp_path, monkeypatch, capsys):
    from blockrun.engine.app import cli

    monkeypatch.setattr(numba_backend, "_MODULES", {})
    (tmp_path / "xdg").write_text("")
    diagram = tmp_path / "tiny.yaml"
    diagram.write_text("blockrun: 1\nname: tiny\nsimulation: {t_end: 0.05, dt: 0.01}\nblocks:\n"
                       "  c: {type: Constant, value: 3.5}\n  x: {type: Integrator, inputs: [c]}\nrecord: {x: x}\n")
    assert cli.main([str(diagram), "--backend", "numba", "--out", str(tmp_path / "out"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.startswith(f"warning: not using the cache folder {tmp_path / 'xdg' / 'blockrun' / 'numba'}: "
                          f"{tmp_path / 'xdg'} is not a folder; numba compiles in memory instead")
    assert err.count("warning:") == 1 and "set XDG_CACHE_HOME" in err and "Traceback" not in err
    assert (tmp_path / "out" / "signals.csv").exists()
