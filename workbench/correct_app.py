"""The interactive correction app: the simulation thread behind the browser's correction view.

It plays the policy's rollouts one after another from the seed tree's correction branch,
paced to wall time (the policy steps at 5 Hz). Between two policy steps it reads the view's
queue: Take over ends the policy's control there, the proposed action not executed
(:func:`teleop.correction.watch_policy`). A teaching session then makes the arm follow the
handle, which snaps to the hand first, so the arm does not jump, and records the person's
part. Stop and save judges the place as ``teach`` does (:meth:`pvp.world.World.resting`) and
writes one episode, the policy's steps and the person's marked in ``obs/expert``
(:func:`teleop.correction.outcome_corrected`). A correction that did not place the plate is
kept only on a second Stop and save (``placed`` False; until then the person may go on
guiding it). Discard drops the correction in progress unwritten and plays the same start's
rollout again (the policy's draws are the start's, so it replays as before), so episode ``i``
of the file stays the rollout of start ``i``. A rollout the policy ends alone is judged and
written as the simulated corrector's run writes it, and the next one starts. Episodes are
written one at a time, so stopping loses only the rollout in progress.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from pvp.dataset import DatasetWriter
from pvp.errors import PvpError
from pvp.evaluation.rollout import EvalStart, Rollout
from pvp.evaluation.starts import StartSource
from pvp.placement import PlacementResult
from pvp.policy.runner import PlacePolicy
from pvp.se3 import matrix_to_quat, pose_from_pos_quat
from pvp.sim.scene import Scene
from pvp.sim.world import SimWorld
from pvp.words import counted
from teleop.correct_run import CorrectionSettings
from teleop.correction import (
    CorrectionOutcome,
    PolicySteps,
    outcome_alone,
    outcome_corrected,
    watch_policy,
)
from teleop.session import TeachingSession
from workbench.commands import (
    DiscardCmd,
    GripperCmd,
    HandleCmd,
    StopSaveCmd,
    TakeOverCmd,
    TeachCommand,
    drain,
)
from workbench.correct_view import DISCARD_KEY, TAKE_OVER_KEY, CorrectView

log = logging.getLogger(__name__)

PERSON = "person"  # the trigger of a takeover from the browser


class Discarded:
    """What a correction ends as when the person discards it: nothing to write."""


DISCARDED = Discarded()


class WallClock:
    """Holds simulated time to wall time: called in sim time, it sleeps off any lead.

    A lag longer than ``max_lag`` (a stall, a start being drawn) or a jump of the clock (a
    state restored) is dropped rather than raced or slept through.
    """

    def __init__(self, max_lag: float = 0.1) -> None:
        self.max_lag = max_lag
        self._anchor: tuple[float, float] | None = None  # (wall, sim) seconds
        self.hurry = threading.Event()  # set: no more sleeping (the app is stopping)

    def restart(self) -> None:
        """Take the next call's times as the pair to keep in step."""
        self._anchor = None

    def __call__(self, sim_time: float) -> None:
        now = time.perf_counter()
        if self._anchor is None:
            self._anchor = (now, sim_time)
            return
        wall0, sim0 = self._anchor
        lead = (sim_time - sim0) - (now - wall0)
        if abs(lead) > max(self.max_lag, 1.0) or -lead > self.max_lag:
            self._anchor = (now, sim_time)  # a jump or a stall: go on from here
        elif lead > 0 and not self.hurry.is_set():
            time.sleep(lead)


class CorrectApp:
    """Runs a policy's rollouts for a :class:`CorrectView` and writes what the person does.

    Args:
        scene: The scene the rollouts run in (the view mirrors it; built on any thread).
        view: The browser view.
        policy: The policy to correct.
        writer: The corrections file (its episodes so far are the run's first rollouts).
        settings: The run (``corrector`` ``human``).
    """

    mirror_hz = 25.0
    status_hz = 5.0
    step_chunk = 0.01  # sim seconds per physics batch between command checks while correcting

    def __init__(
        self,
        scene: Scene,
        view: CorrectView,
        policy: PlacePolicy,
        writer: DatasetWriter,
        settings: CorrectionSettings,
    ) -> None:
        self.scene, self.view, self.policy = scene, view, policy
        self.writer, self.settings = writer, settings
        self.outcomes: list[CorrectionOutcome] = []  # written by this run, in order
        self.phase = "starting"  # then "drawing", "watching", "correcting", "done"
        self.index = -1  # the rollout (start) in play
        self.step = 0  # the policy steps executed in it so far
        self.message = ""
        self.last_saved = ""  # what the last write said: shown on through the next rollout
        self.session: TeachingSession | None = None  # while correcting
        self.confirming = False  # True while an unplaced correction waits for a second save
        self.clock = WallClock()
        self.ready = threading.Event()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._taken = False
        self._next_mirror = 0.0
        self._world: SimWorld | None = None

    # ----- the loop ------------------------------------------------------------------------------
    def run(self, stop: threading.Event) -> None:
        """The simulation thread's body: returns when every rollout is written, or on ``stop``."""
        self._stop = stop
        try:
            self._run()
        except BaseException as exc:  # surfaced by the caller; the thread must not die silently
            self.error = exc
            self.ready.set()
            raise
        finally:
            self.ready.set()

    def _run(self) -> None:
        # The cameras hold EGL contexts: made and used on this thread only.
        s = self.settings
        with (
            StartSource(s.task, s.seed, branch="correction") as source,
            SimWorld.on(self.scene) as world,
        ):
            world.every(self.mirror_hz, self._paced)
            self._world = world
            self.ready.set()
            for index in range(self.writer.episodes, s.rollouts):
                if self._stop.is_set():
                    return
                self.index, self.phase = index, "drawing"
                self._show_between(f"drawing start {index + 1} of {s.rollouts}")
                start = source.draw(index)
                outcome = self._play(world, start)
                while isinstance(outcome, Discarded):
                    outcome = self._play(world, start, f"discarded: rollout {index + 1} again")
                if outcome is None or not self._write(outcome):
                    return
        self.phase = "done"
        self.message = f"all {counted(s.rollouts, 'rollout')} done"
        self._show_between(f"all {s.rollouts} done")

    def _paced(self, sim_time: float) -> None:
        """A periodic hook in sim time: keep to wall time, mirror the scene."""
        if self._stop.is_set():  # the judging of a rollout in play finishes unpaced
            self.clock.hurry.set()
        self.clock(sim_time)
        now = time.perf_counter()
        if now >= self._next_mirror:
            d = self.scene.data
            self.view.update_scene(d.xpos.copy(), d.xquat.copy())
            self._next_mirror = now + 1.0 / self.mirror_hz

    # ----- one rollout ---------------------------------------------------------------------------
    def _play(
        self, world: SimWorld, start: EvalStart, note: str = ""
    ) -> CorrectionOutcome | Discarded | None:
        """The policy's rollout, and the person's part if they take over (None: stopped;
        :data:`DISCARDED`: the person dropped the correction). ``note``: the first message."""
        # A press made while the last rollout ended or this start was drawn is not for this one.
        late = any(isinstance(c, TakeOverCmd) for c in drain(self.view.commands))
        self.message = (
            f"Take over came between rollouts; watch rollout {self.index + 1}"
            if late
            else note or self.last_saved
        )
        self._taken, self.phase = False, "watching"
        self.clock.restart()
        rollout, steps, taken = watch_policy(
            world, self.policy, start, self._between_steps, self.settings.rollout
        )
        if self._stop.is_set():
            return None
        if not taken:
            self._show_between(f"judging rollout {self.index + 1}")
            return outcome_alone(start, rollout, steps)
        return self._correct(world, start, rollout.steps, steps)

    def _between_steps(self, rollout: Rollout, _action: np.ndarray) -> bool:
        """The hook between policy steps: read the queue, show the step; whether to stop the
        policy here (a takeover, or the app stopping)."""
        self.step = rollout.steps
        for cmd in drain(self.view.commands):
            if isinstance(cmd, TakeOverCmd):
                self._taken = True
            elif not isinstance(cmd, HandleCmd):  # a drag while watching snaps back
                self.message = f"the policy is acting: press Take over ({TAKE_OVER_KEY}) first"
        tcp = self.scene.tcp_pose()
        self.view.set_handle_pose(tcp[:3, 3], matrix_to_quat(tcp[:3, :3]))
        self.view.set_gripper_closed(rollout.world.gripper_closed())
        self.view.set_wrist_image(rollout.frame)
        line = f"Rollout {self.index + 1} of {self.settings.rollouts}, step {rollout.steps}"
        self.view.set_phase("watching", f"{line}; {TAKE_OVER_KEY} takes over")
        self.view.set_status(self.status_line())
        return self._taken or self._stop.is_set()

    def _correct(
        self, world: SimWorld, start: EvalStart, at: int, steps: PolicySteps
    ) -> CorrectionOutcome | Discarded | None:
        """The person guides the arm from step ``at`` until Stop and save or Discard (None:
        stopped)."""
        session = TeachingSession(world)  # targets the hand: no jump
        self.phase, self.confirming = "correcting", False
        try:
            tcp = self.scene.tcp_pose()
            self.view.snap_handle(tcp[:3, 3], matrix_to_quat(tcp[:3, :3]))
            self.view.set_gripper_closed(session.gripper_closed)
            session.start_recording()
            self.message = (
                f"taken over at step {at}: drag the handle, then Stop and save "
                f"(Discard or {DISCARD_KEY}: drop it and replay the rollout)"
            )
            self._show_correcting(session)
            self.session = session  # the view shows it from here
            next_status = time.perf_counter() + 1.0 / self.status_hz
            while not self._stop.is_set():
                for cmd in drain(self.view.commands):
                    done = self._apply(session, cmd, start, at, steps)
                    if done is not None:
                        return done
                world.wait(self.step_chunk)
                if time.perf_counter() >= next_status:
                    self._show_correcting(session)
                    next_status = time.perf_counter() + 1.0 / self.status_hz
            log.warning("stopped mid-correction: the correction in progress is not saved")
            return None
        finally:
            self.session = None
            session.release_arm()  # the arm's posture back to the one rollouts start with
            session.close()

    def _apply(
        self,
        session: TeachingSession,
        cmd: TeachCommand,
        start: EvalStart,
        at: int,
        steps: PolicySteps,
    ) -> CorrectionOutcome | Discarded | None:
        """One command while correcting; the finished correction on its Stop and save,
        :data:`DISCARDED` on Discard."""
        if isinstance(cmd, DiscardCmd):
            session.discard()
            return DISCARDED
        if isinstance(cmd, HandleCmd):
            session.set_target(pose_from_pos_quat(np.array(cmd.position), np.array(cmd.wxyz)))
        elif isinstance(cmd, GripperCmd):
            session.set_gripper(cmd.closed)
        elif isinstance(cmd, StopSaveCmd):
            return self._stop_and_save(session, start, at, steps)
        return None

    def _stop_and_save(
        self, session: TeachingSession, start: EvalStart, at: int, steps: PolicySteps
    ) -> CorrectionOutcome | None:
        """Judge the place where it is; the correction, or None while it waits for a second
        press (unplaced) or more recording (under one step)."""
        if session.steps_recorded < 1:
            self.message = "too short to save (under 0.2 s): guide the plate, then Stop and save"
            return None
        result = session.world.resting(start.object_name)
        placed = result.success and result.target not in start.taken
        if not placed and not self.confirming:
            self.confirming = True
            self.message = (
                f"{start.object_name} is not placed ({_why_not(result)}): guide it on and "
                "press Stop and save once placed, press it again to keep it as an unplaced "
                "correction, or Discard to drop it"
            )
            return None
        return outcome_corrected(start, at, PERSON, steps, session.stop_recording(), result)

    # ----- writing -------------------------------------------------------------------------------
    def _write(self, outcome: CorrectionOutcome) -> bool:
        """Write a rollout's episode; a failed write waits for Stop and save to try again
        (False: stopped before it was written)."""
        while True:
            try:
                index = self.writer.add_episode(outcome.episode)
            except PvpError as exc:
                self.message = f"not saved: {exc}; press Stop and save to try again"
                if not self._wait_for_retry():
                    log.warning("stopped with a rollout whose write failed: it is not saved")
                    return False
                continue
            self.outcomes.append(outcome)
            self.message = self.last_saved = _saved_words(index, outcome)
            return True

    def _wait_for_retry(self) -> bool:
        """Hold the world until Stop and save is pressed (False: the app stops first)."""
        world = self._world
        assert world is not None
        self.view.set_phase("correcting", "not saved yet: Stop and save")
        self.view.set_status(self.status_line())
        while not self._stop.is_set():
            if any(isinstance(c, StopSaveCmd) for c in drain(self.view.commands)):
                return True
            world.wait(self.step_chunk)
        return False

    # ----- what the view shows -------------------------------------------------------------------
    def status_line(self) -> str:
        """The rollout in play, what the person can do, the rollouts saved, the last message."""
        taken = sum(o.takeover_step >= 0 for o in self.outcomes)
        parts = [f"rollout {self.index + 1} of {self.settings.rollouts}"]
        if self.session is not None:
            parts.append(self.session.status)
        parts.append(f"{counted(len(self.outcomes), 'rollout')} saved ({taken} taken over)")
        if self.message:
            parts.append(self.message)
        return "; ".join(parts)

    def _show_between(self, line: str) -> None:
        self.view.set_phase("between", line)
        self.view.set_status(self.status_line())

    def _show_correcting(self, session: TeachingSession) -> None:
        self.view.set_wrist_image(session.wrist_image())
        steps = counted(session.steps_recorded, "step")
        self.view.set_phase("correcting", f"{steps}; Stop and save once placed")
        self.view.set_status(self.status_line())


def _why_not(result: PlacementResult) -> str:
    if result.success:  # placed, but where another plate stands
        return f"{result.target} already holds another plate"
    return result.reason


def _saved_words(index: int, outcome: CorrectionOutcome) -> str:
    where = f"placed in {outcome.target}" if outcome.placed else "unplaced"
    if outcome.takeover_step < 0:
        return f"saved demo_{index}: the policy alone, {where}"
    return f"saved demo_{index}: taken over at step {outcome.takeover_step}, {where}"
