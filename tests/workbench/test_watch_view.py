"""Watching PvP collection: the view follows the bundle's simulation thread."""

import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from tests.processes import spawn
from tests.workbench.conftest import free_port
from workbench.server import port_is_free
from workbench.watch_view import MIRROR_HZ, WatchView, attach


def test_view_mirrors_the_bundles_bodies_at_its_rate(server):
    with SimBundle(CollectionConfig()) as bundle:
        view = WatchView(server, bundle.scene.model)
        sent = []
        original = view.update_scene

        def spy(xpos, xquat):
            sent.append(xpos.copy())
            original(xpos, xquat)

        view.update_scene = spy
        attach(view, bundle)
        robot = bundle.robot
        target = bundle.scene.tcp_pose()
        target[2, 3] += 0.05
        robot.move_to(target, settle=0.0)  # about 0.35 s of sim time
        seconds = robot.time
        assert len(sent) >= int(seconds * MIRROR_HZ) - 1
        hand = bundle.scene.model.body("hand").id
        frame = view.mirror.body_frames[hand]
        np.testing.assert_allclose(frame.position, sent[-1][hand], atol=1e-9)
        assert sent[-1][hand][2] - sent[0][hand][2] > 0.02  # the hand rose in the view too
        view.set_status("2/8 episodes")
        assert "2/8 episodes" in view._status.content


def test_collect_view_on_a_taken_port_is_a_one_line_error(tmp_path, capsys):
    import socket

    from workbench.cli import main

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = tmp_path / "never.hdf5"
        code = main(
            ["collect", "--episodes", "1", "--out", str(out), "--view", "--port", str(port)]
        )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert "already in use" in err and "\n" not in err
    assert not out.exists()


def test_collect_view_stays_up_after_the_run_until_ctrl_c(tmp_path):
    port = free_port()
    out = tmp_path / "one.hdf5"
    root = Path(__file__).resolve().parents[2]
    args = ["collect", "--episodes", "1", "--out", str(out), "--view", "--port", str(port)]
    proc = spawn(
        [sys.executable, "-m", "workbench.cli", *args],
        env=dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(root)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = []
        while not any("collection finished" in line for line in lines):
            line = proc.stdout.readline()
            assert line, f"ended before the run finished: {proc.stderr.read()}"
            lines.append(line)
        time.sleep(1.0)
        assert proc.poll() is None, "the view went away with the run"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as page:
            assert page.status == 200
        proc.send_signal(signal.SIGINT)  # the normal end of a watched run
        assert proc.wait(timeout=60) == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert port_is_free("127.0.0.1", port)
