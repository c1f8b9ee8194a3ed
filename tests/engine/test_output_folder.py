"""The output folder describes exactly one run, and writing it never loses earlier results.

A run writes into a private folder beside --out and puts it in place of --out at the end
(engine/output/outdir.py). These tests cover: no stale files of an earlier run (a smaller sweep, a
single run after a sweep), the refusal of a folder holding files blockrun did not write, the
crash windows of the replacement (leftovers put back or removed), and write failures: a full
disk (a 256 kB tmpfs, and a simulated one that needs no mount), a read-only file system (a
read-only bind mount), a full standard output (/dev/full). Mounting needs root; where the
machine does not allow it those tests are skipped and the simulated full disk still runs.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Iterator

import pytest

from blockrun.engine.output import outdir
from blockrun.engine.app.cli import main

ROOT = Path(__file__).resolve().parents[2]
MASS = str(ROOT / "diagrams" / "mass_spring.yaml")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["run", MASS, "--t-end", "0.05", *argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return code, out, err


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def siblings(folder: Path) -> list[str]:
    """What lies beside `folder` in its parent (private folders and leftovers would show here)."""
    return sorted(p.name for p in folder.parent.iterdir())


# -- one run per folder (issue 17 item 4) ------------------------------------------------------------

def test_a_smaller_sweep_leaves_no_instances_of_the_larger_one(tmp_path: Path, capsys) -> None:
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out), "--sweep", "w=1,2,3")[0] == 0
    assert run(capsys, "--out", str(out), "--sweep", "w=4,5")[0] == 0
    assert sorted(p.name for p in (out / "instances").iterdir()) == ["000", "001"]
    assert siblings(out) == ["r"], "no private folder is left beside --out"
    assert main(["plot", str(out), "-q", "--each"]) == 0
    figures = sorted(str(p.relative_to(out)) for p in out.rglob("*.png"))
    assert figures == ["instances/000/signals.png", "instances/001/signals.png"]


def test_a_single_run_after_a_sweep_leaves_no_sweep_files(tmp_path: Path, capsys) -> None:
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out), "--sweep", "w=1,2", "--format", "npz")[0] == 0
    assert run(capsys, "--out", str(out))[0] == 0
    assert sorted(snapshot(out)) == ["run.json", "signals.csv"]


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2-exchange", "two-renames"])
def test_replacing_keeps_nothing_of_the_old_folder_and_its_mode(exchange: bool, tmp_path: Path, capsys,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    if not exchange:
        monkeypatch.setattr(outdir, "_exchange", lambda a, b: False)
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out), "--plot")[0] == 0
    os.chmod(out, 0o750)
    assert run(capsys, "--out", str(out), "--format", "npz")[0] == 0
    assert sorted(snapshot(out)) == ["run.json", "signals.npz"]
    assert out.stat().st_mode & 0o777 == 0o750, "the replaced folder's permissions are kept"
    assert siblings(out) == ["r"]


def test_a_new_folder_gets_the_ordinary_permissions_not_mkdtemps(tmp_path: Path, capsys) -> None:
    out = tmp_path / "r"
    mask = os.umask(0o022)
    try:
        assert run(capsys, "--out", str(out))[0] == 0
    finally:
        os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o755


def test_a_linked_out_keeps_its_link_and_the_results_go_to_its_target(tmp_path: Path, capsys) -> None:
    target = tmp_path / "real"
    link = tmp_path / "latest"
    assert run(capsys, "--out", str(target), "--sweep", "w=1,2")[0] == 0
    link.symlink_to(target)
    assert run(capsys, "--out", str(link))[0] == 0
    assert link.is_symlink() and sorted(snapshot(target)) == ["run.json", "signals.csv"]


@pytest.mark.parametrize("name, make", [
    ("notes.txt", lambda p: p.write_text("my notes\n")),
    ("signals.csv", lambda p: p.mkdir()),                      # a folder where blockrun writes a file
    ("instances/000/notes.txt", lambda p: p.write_text("x")),
    ("instances/extra", lambda p: p.mkdir()),
    ("link.png", lambda p: p.symlink_to("/etc/hostname")),       # a link is not followed, not owned
])
def test_a_folder_holding_files_blockrun_did_not_write_is_refused(name: str, make, tmp_path: Path,
                                                                  capsys) -> None:
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out), "--sweep", "w=1,2")[0] == 0
    make(out / name)
    before = snapshot(out)
    code, stdout, err = run(capsys, "--out", str(out))
    assert code == 2 and stdout == ""
    assert err.startswith(f"<command line>: error: --out {out}: the folder holds {out / name}, "
                          "which blockrun did not write"), err
    assert "hint: use another --out, or move" in err
    assert snapshot(out) == before and siblings(out) == ["r"]


def test_leftover_temporaries_of_an_interrupted_write_are_blockruns(tmp_path: Path, capsys) -> None:
    """'.signals.csv.XXXX' (what an older version left after a crash) does not block the run and goes."""
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out))[0] == 0
    (out / ".signals.csv.k3j2h1").write_text("time,x\n0,")
    assert run(capsys, "--out", str(out))[0] == 0
    assert sorted(snapshot(out)) == ["run.json", "signals.csv"]


def test_the_current_folder_is_refused(tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path.parent)):
        code, _, err = run(capsys, "--out", out)
        assert code == 2 and "is the current folder (or contains it)" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_foreign_file_written_during_the_run_keeps_both(tmp_path: Path) -> None:
    """The check is repeated when the folder is put in place: nothing is deleted, and the message
    says where the new results are."""
    out = tmp_path / "r"
    out.mkdir()
    (out / "run.json").write_text('{"status": "ok"}\n')
    folder = outdir.prepare(out)
    (folder.work / "run.json").write_text('{"status": "new"}\n')
    (out / "notes.txt").write_text("written meanwhile")
    with pytest.raises(outdir.OutputError) as info:
        folder.commit()
    folder.discard()
    assert f"this run's results are in {folder.work}" in info.value.format()
    assert (folder.work / "run.json").read_text() == '{"status": "new"}\n'
    assert (out / "notes.txt").read_text() == "written meanwhile"
    assert folder.previous == "ok"


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_crash_between_the_two_renames_is_repaired_by_the_next_run(tmp_path: Path) -> None:
    """A run killed after moving the old results aside and before putting the new ones in place
    left .r.old-PID-* and no r: they are put back; a dead run's private folder is removed; a live
    run's folder is left alone."""
    out = tmp_path / "r"
    dead = _dead_pid()
    old = tmp_path / f".r.old-{dead}-abc"
    old.mkdir()
    (old / "run.json").write_text('{"status": "ok"}\n')
    partial = tmp_path / f".r.tmp-{dead}-def"
    partial.mkdir()
    (partial / "signals.csv").write_text("time\n0\n")
    live = tmp_path / f".r.tmp-{os.getpid()}-ghi"
    live.mkdir()
    notes = outdir.recover_leftovers(out)
    assert (out / "run.json").read_text() == '{"status": "ok"}\n'
    assert notes and "put back the results" in notes[0]
    assert not partial.exists() and live.is_dir()


def test_a_planted_leftover_of_another_user_is_not_adopted(tmp_path: Path) -> None:
    if os.getuid() != 0:
        pytest.skip("needs root to make a folder owned by another user")
    planted = tmp_path / f".r.old-{_dead_pid()}-xyz"
    planted.mkdir()
    os.chown(planted, 12345, 12345)
    assert outdir.recover_leftovers(tmp_path / "r") == []
    assert planted.is_dir() and not (tmp_path / "r").exists()


# -- summary.csv of an interrupted sweep (item 19) ---------------------------------------------------

def test_every_summary_row_has_every_column(tmp_path: Path) -> None:
    from blockrun.engine.app.runwrite import write_summary as _write_summary
    path = tmp_path / "summary.csv"
    _write_summary(path, [{"w": "1"}, {"w": "2"}, {"w": "3"}], ["interrupted", "not run", "not run"],
                   [[1.0, 2.0], [], []], ["time", "x", "v"])
    rows = list(csv.reader(path.open(newline="")))
    assert rows[0] == ["instance", "w", "status", "final x", "final v"]
    assert rows[1:] == [["0", "1", "interrupted", "1.0", "2.0"], ["1", "2", "not run", "", ""],
                        ["2", "3", "not run", "", ""]]


# -- write failures (item 11) ------------------------------------------------------------------------

class _FullAfter:
    """A file object that accepts `limit` bytes in all (across every file opened) and then fails
    like a full disk."""

    budget = 0

    def __init__(self, f: io.IOBase) -> None:
        self._f = f

    def write(self, data):  # noqa: ANN001
        if len(data) > _FullAfter.budget:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        _FullAfter.budget -= len(data)
        return self._f.write(data)

    def __enter__(self):  # noqa: ANN204
        return self

    def __exit__(self, *exc) -> None:  # noqa: ANN002
        self._f.close()

    def __getattr__(self, name: str):  # noqa: ANN204
        return getattr(self._f, name)


@pytest.fixture
def disk_full_after(monkeypatch: pytest.MonkeyPatch):
    """Call with a byte count: every file blockrun writes then fails once that many bytes are written."""
    from blockrun.engine.output import atomic
    real = os.fdopen

    def arm(limit: int) -> None:
        _FullAfter.budget = limit
        monkeypatch.setattr(atomic.os, "fdopen", lambda *a, **k: _FullAfter(real(*a, **k)))
    yield arm


@pytest.mark.parametrize("extra", [[], ["--format", "npz"], ["--sweep", "w=1,2,3"],
                                   ["--sweep", "w=1,2", "--format", "parquet"]],
                         ids=["csv", "npz", "one-by-one", "parquet-sweep"])
def test_a_full_disk_keeps_the_earlier_results_and_removes_the_partial_ones(extra: list[str], tmp_path: Path,
                                                                            capsys, disk_full_after) -> None:
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out), "--t-end", "0.01")[0] == 0
    before = snapshot(out)
    disk_full_after(3000)
    code, _, err = run(capsys, "--out", str(out), "--t-end", "1", *extra)
    assert code == 1, err
    assert f"output error: cannot write {out}/" in err and ": No space left on device" in err, err
    assert "hint: the device is full" in err
    assert f"the earlier results in {out}/ are unchanged" in err
    assert snapshot(out) == before and siblings(out) == ["r"]


def test_a_full_disk_with_no_earlier_results_leaves_a_run_json_that_says_so(tmp_path: Path, capsys,
                                                                           disk_full_after) -> None:
    out = tmp_path / "r"
    disk_full_after(50_000)  # the run records more than this; its failed run.json fits
    code, _, err = run(capsys, "--out", str(out), "--t-end", "10")
    assert code == 1, err
    assert sorted(snapshot(out)) == ["run.json"] and siblings(out) == ["r"]
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "failed"
    assert info["message"].startswith(f"output error: cannot write {out / 'signals.csv'}: No space left")


def _mount(*argv: str) -> None:
    r = subprocess.run(["mount", *argv], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"mount is not permitted here: {r.stderr.strip()}")


@pytest.fixture
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    """A 256 kB tmpfs, unmounted afterwards."""
    if shutil.which("mount") is None or os.getuid() != 0:
        pytest.skip("needs root and mount")
    where = tmp_path / "disk"
    where.mkdir()
    _mount("-t", "tmpfs", "-o", "size=256k", "tmpfs", str(where))
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=True)


@pytest.fixture
def read_only(tmp_path: Path) -> Iterator[Path]:
    """A read-only bind mount of a folder holding an earlier run's results in r/."""
    if shutil.which("mount") is None or os.getuid() != 0:
        pytest.skip("needs root and mount")
    src, where = tmp_path / "src", tmp_path / "ro"
    src.mkdir()
    where.mkdir()
    assert main(["run", MASS, "--t-end", "0.01", "--out", str(src / "r"), "-q"]) == 0
    _mount("--bind", str(src), str(where))
    try:
        r = subprocess.run(["mount", "-o", "remount,ro,bind", str(where)], capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"a read-only remount is not permitted here: {r.stderr.strip()}")
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=True)


def test_a_full_tmpfs_keeps_the_earlier_results_and_frees_the_space(tiny_disk: Path, capsys) -> None:
    out = tiny_disk / "r"
    assert run(capsys, "--out", str(out), "--t-end", "0.01")[0] == 0
    before = snapshot(out)
    code, _, err = run(capsys, "--out", str(out), "--t-end", "20")  # about 1 MB of CSV
    assert code == 1, err
    assert f"output error: cannot write {out / 'signals.csv'}: No space left on device" in err, err
    assert snapshot(out) == before and siblings(out) == ["r"]
    free = os.statvfs(tiny_disk)
    assert free.f_bavail * free.f_frsize > 200_000, "no temporary keeps the disk full"
    assert run(capsys, "--out", str(out), "--t-end", "0.02")[0] == 0, "the next run that fits works"


def test_a_full_tmpfs_in_a_sweep_and_with_plots(tiny_disk: Path, capsys) -> None:
    out = tiny_disk / "s"
    code, _, err = run(capsys, "--out", str(out), "--t-end", "8", "--sweep", "w=1,2,3,4", "--plot")
    assert code == 1, err
    assert "No space left on device" in err
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
    assert sorted(snapshot(out)) == ["run.json"] and siblings(out) == ["s"]


def test_a_read_only_file_system_is_refused_before_the_run(read_only: Path, capsys) -> None:
    for out in (read_only / "r", read_only / "new"):
        code, _, err = run(capsys, "--out", str(out))
        assert code == 2, err
        assert err.startswith(f"<command line>: error: --out {out}: cannot create the output folder"), err
        assert "Read-only file system" in err and "hint: the file system is read-only" in err
    assert json.loads((read_only / "r" / "run.json").read_text())["status"] == "ok"
    assert siblings(read_only / "r") == ["r"]


def test_blockrun_plot_into_a_read_only_folder_says_so(read_only: Path, capsys) -> None:
    code = main(["plot", str(read_only / "r"), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert f"output error: cannot write {read_only / 'r' / 'signals.png'}: Read-only file system" in err, err


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
@pytest.mark.parametrize("argv", [["run", MASS, "--t-end", "0.05"], ["blocks"], ["schema"],
                                  ["compile", MASS]], ids=["run", "blocks", "schema", "compile"])
def test_a_full_standard_output_is_an_error_not_a_traceback(argv: list[str], tmp_path: Path) -> None:
    if argv[0] == "run":
        argv = [*argv, "--out", str(tmp_path / "r")]
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "blockrun.engine.app.cli", *argv], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=60, cwd=tmp_path)
    assert r.returncode == 1, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "error: cannot write to standard output: No space left on device"
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr
    if argv[0] == "run":  # the results are written all the same
        assert json.loads((tmp_path / "r" / "run.json").read_text())["status"] == "ok"


def test_plot_draws_only_the_instances_run_json_counts(tmp_path: Path, capsys) -> None:
    """A folder written by an older blockrun may hold a larger earlier sweep's extra instances."""
    out = tmp_path / "r"
    assert run(capsys, "--out", str(out), "--sweep", "w=1,2")[0] == 0
    shutil.copytree(out / "instances" / "001", out / "instances" / "002")
    assert main(["plot", str(out), "-q", "--each"]) == 0
    err = capsys.readouterr().err
    assert f"note: {out / 'instances' / '002'} is not part of the run in {out} (2 instances" in err, err
    assert not (out / "instances" / "002" / "signals.png").exists()
    assert (out / "instances" / "001" / "signals.png").exists()


def test_graph_on_a_full_disk_leaves_no_partial_picture(tmp_path: Path, capsys, disk_full_after) -> None:
    picture = tmp_path / "g.dot"
    disk_full_after(100)
    code = main(["graph", MASS, "-o", str(picture), "--format", "dot", "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert f"output error: cannot write {picture}: No space left on device" in err, err
    assert list(tmp_path.iterdir()) == []
