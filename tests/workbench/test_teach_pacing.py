"""The teach app's clock: after a stall, simulated time goes on at the pace of wall time."""

from __future__ import annotations

import threading
import time

from pvp.dataset import DatasetMeta
from pvp.sim.scene import build_scene
from workbench.commands import GripperCmd
from workbench.teach_app import TeachApp
from workbench.teach_view import TeachView

STALL_S = 0.6  # longer than any lag the loop makes up by stepping faster
MEASURE_S = 1.5


def test_simulated_time_tracks_wall_time_after_a_stall(server, tmp_path, monkeypatch) -> None:
    scene = build_scene()
    plates = [n for n, o in scene.objects.items() if o.category == "plate"]
    view = TeachView(server, scene.model, plates, [s.name for s in scene.slots])
    meta = DatasetMeta("kinesthetic", "human", "dishrack", False, 0, {})
    app = TeachApp(scene, view, tmp_path / "human.hdf5", meta)
    stalled = threading.Event()
    apply = app.apply

    def stalling_apply(cmd) -> None:
        # One command that holds up the simulation thread, as a slow step or a long save would.
        apply(cmd)
        time.sleep(STALL_S)
        stalled.set()

    monkeypatch.setattr(app, "apply", stalling_apply)
    stop = threading.Event()
    thread = threading.Thread(target=app.run, args=(stop,), daemon=True)
    thread.start()
    try:
        assert app.ready.wait(60) and app.error is None
        view.commands.put(GripperCmd(closed=True))  # already closed: only the stall matters
        assert stalled.wait(30)
        wall0, sim0 = time.perf_counter(), app.world.time
        time.sleep(MEASURE_S)
        wall1, sim1 = time.perf_counter(), app.world.time
    finally:
        stop.set()
        thread.join(timeout=10)
    assert app.error is None
    ratio = (sim1 - sim0) / (wall1 - wall0)
    assert 0.95 <= ratio <= 1.05, f"simulated / wall time after the stall: {ratio:.2f}"
