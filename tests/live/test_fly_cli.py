"""`blockrun fly` as a user runs it (a subprocess): the URL is the first line of stdout, SIGINT
stops it cleanly with a complete recording, and `--sticks` replays the flight bit for bit."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from blockrun.engine.app.cli import main

from .conftest import QUAD, Client


def _fly(tmp_path, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "blockrun.engine.app.cli", "fly", str(QUAD), "--port", "0",
                             "--out", str(tmp_path / "live"), "--speed", "4", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_fly_prints_the_url_first_and_a_signal_leaves_a_complete_recording(tmp_path, sig):
    p = _fly(tmp_path)
    try:
        url = p.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/") and ":0/" not in url
        c = Client(url.replace("http://", "ws://") + "ws")
        c.send({"type": "input", "name": "joystick", "value": [0.0, 0.6, 0.0, 0.0]})
        c.next("frame", where=lambda m: m["t"] > 0.5, timeout=30)
        c.send({"type": "control", "action": "reset"})                # a second flight
        c.next("status", where=lambda m: m["flight"] == 2)
        c.send({"type": "control", "action": "resume"})
        c.send({"type": "input", "name": "joystick", "value": [0.3, -0.2, 0.0, 0.5]})
        c.next("frame", where=lambda m: m["t"] > 0.3 and m["inputs"]["joystick"][0] == 0.3, timeout=30)
        c.close()
        p.send_signal(sig)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 0, err
    assert "joystick reads its script in batch runs" in err and "2 flights recorded" in err
    live = tmp_path / "live"
    for folder in (live / "flights" / "001", live / "flights" / "002", live):
        for name in ("signals.csv", "sticks.csv", "run.json"):
            assert (folder / name).is_file(), folder / name
    info = json.loads((live / "run.json").read_text())
    assert info["mode"] == "live" and info["status"] == "ok" and info["flight"] == 2
    assert [f["ended_by"] for f in info["live"]["flights"]] == ["reset", "stop"]
    assert info["live"]["speeds"][0]["speed"] == 4.0 and info["overrides"] == {"joystick.source": "input"}
    lines = (live / "signals.csv").read_text().splitlines()
    assert len(lines) == info["steps"] + 2                               # header, steps 0..K
    # the replay of each flight equals its signals.csv, byte for byte
    for folder in (live, live / "flights" / "001"):
        replay_out = tmp_path / f"replay-{folder.name}"
        assert main([str(QUAD), "--sticks", str(folder / "sticks.csv"), "--out", str(replay_out), "-q"]) == 0
        assert (replay_out / "signals.csv").read_bytes() == (folder / "signals.csv").read_bytes()


def test_replay_says_where_its_params_come_from_and_t_end_shortens_it(tmp_path, capsys):
    live = tmp_path / "live"
    p = _fly(tmp_path, "--set", "k1_z=3", "--t-end", "0.3")
    try:
        url = p.stdout.readline().strip()
        c = Client(url.replace("http://", "ws://") + "ws")
        c.send({"type": "input", "name": "joystick", "value": [0.0, 0.6, 0.0, 0.0]})
        c.next("status", where=lambda m: m["state"] == "ended", timeout=30)
        c.close()
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert main([str(QUAD), "--sticks", str(live / "sticks.csv"), "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert f"replaying with the flight's params from {live / 'run.json'}: k1_z=3, joystick.source=input" in err
    assert (tmp_path / "r" / "signals.csv").read_bytes() == (live / "signals.csv").read_bytes()
    assert main([str(QUAD), "--sticks", str(live / "sticks.csv"), "--out", str(tmp_path / "s"), "--t-end", "0.1",
                 "-q"]) == 0
    rows = (tmp_path / "s" / "signals.csv").read_text().splitlines()
    assert len(rows) == 102 and rows[1:] == (live / "signals.csv").read_text().splitlines()[1:102]
    assert main([str(QUAD), "--sticks", str(live / "sticks.csv"), "--dt", "0.002", "--out", str(tmp_path / "d")]) == 2
    assert "the flight ran with dt = 0.001" in capsys.readouterr().err


def test_bad_sticks_file_and_usage_errors(tmp_path, capsys):
    bad = tmp_path / "sticks.csv"
    bad.write_text("step,joystick.left_x\n0,0\n")
    assert main([str(QUAD), "--sticks", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert f"{bad}:1:22: error: sticks file column 3" in capsys.readouterr().err
    assert main([str(QUAD), "--sticks", str(tmp_path / "missing.csv")]) == 2
    assert "No such file" in capsys.readouterr().err
    assert main(["fly", str(QUAD), "--speed", "20"]) == 2
    assert "--speed 20: must be from 0.1 to 10" in capsys.readouterr().err


def test_fly_without_the_live_extra_says_how_to_install_it(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "uvicorn", None)   # `import uvicorn` raises ImportError
    assert main(["fly", str(QUAD)]) == 2
    assert "pip install 'blockrun[live]'" in capsys.readouterr().err


def test_port_in_use_is_a_usage_error(capsys):
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    try:
        assert main(["fly", str(QUAD), "--port", str(s.getsockname()[1])]) == 2
    finally:
        s.close()
    assert "cannot listen" in capsys.readouterr().err
