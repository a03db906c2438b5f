"""A simulated person who guides the arm through a :class:`TeachingSession`.

It is a model of a human teacher, not a planner. It can only do what a person at the browser
can do: move the handle (``session.set_target``, streamed at the handle's update rate) and
toggle the gripper; it presses Record at the start and Stop at the end. What makes its demos
human-like, each parameter in :class:`TeacherParams` with its reasoning:

- it *hesitates* before moving and near contact ("pauses to think");
- it moves at an *uneven* speed: each segment gets its own speed, and the hand's progress
  wobbles within a segment;
- it *detours*: the transport bows sideways and up through a via point rather than taking the
  straight line, and it carries the plate over the plates standing in the rack before
  lowering it toward its slot (dragging it through their rims knocks it in the pinch);
- it *overshoots*: it arrives above the slot past the target along the direction it came from,
  and corrects the error when the plate is just above the tine tops (where it can see the gap,
  before the rim can catch on a tine);
- it opens the gripper *early* (plate still above the rails, so it drops in) or *late* (after
  pushing the plate onto the rails and waiting), then pulls the hand away and presses Stop;
- all of that varies from demo to demo.

The parameters are calibrated so that demo lengths land near the paper's kinesthetic statistics
(41.66 +- 5.69 steps at 5 Hz); see ``docs/teleop.md`` for the measured values.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pvp.collection.bundle import SimBundle
from pvp.collection.run import MAX_FAILED_IN_A_ROW
from pvp.collection.start import PickUp, Unretrieved, pick_up
from pvp.dataset import DatasetWriter
from pvp.errors import ConfigError, PhysicsFailure
from pvp.se3 import interpolate, pregrasp_of
from pvp.sim.placement import plate_bottom
from pvp.sim.scene import Scene, physics_guard
from pvp.sim.world import SimWorld
from pvp.words import counted
from teleop.errors import TeachingStalled
from teleop.session import Recording, TeachingSession
from teleop.start import HeldObject, place_pose_now

log = logging.getLogger(__name__)

PAPER_KINESTHETIC_LENGTH = (41.66, 5.69)  # mean, std of demo lengths in steps (paper, 5 Hz)


@dataclass(frozen=True)
class TeacherParams:
    """Everything that shapes the simulated teacher's demos (lengths are metres, times s).

    Ranges ``(lo, hi)`` are sampled uniformly per demo; ``*_sigma`` are normal std devs.

    Attributes:
        handle_rate_hz: How often the handle pose updates while dragging. A browser sends a
            drag event per mouse move, 30-60 per second; 50 Hz sits in that range.
        start_pause: Time between Record and the first motion: the person presses Record,
            takes hold of the arm and finds the slot (0.3-1.3 s: reaction time plus getting a
            grip).
        transport_speed: Mean hand speed carrying the plate from clearance over the rack and
            down above the slot. People guiding a 7-DOF arm by a handle move 5-15 cm/s when
            carrying a fragile object; 10-16 cm/s is the confident end, as the transport
            carries the plate over the standing plates and down into the rack, a longer path
            than the straight line.
        speed_jitter: Relative per-segment speed change (lognormal sigma): no two strokes of
            a hand run at the same pace.
        wobble: Relative amplitude of the within-segment speed wobble (hand tremor and
            re-gripping the mouse), at ``wobble_hz``.
        wobble_hz: Frequency of that wobble (1-2 Hz, slow corrections of a hand).
        detour_sigma: Sideways offset of the transport's via point: people do not drag
            along straight lines, they bow around (and over) the rack.
        detour_lift: Range of the extra height of the via point (a person lifts the plate a
            little more than needed over the plates standing in the rack).
        approach_height: Height above the tine tops where the person lines the plate up
            with the slot before descending (the plate must enter between the tines, so
            that is where a person aims, not at the rails).
        overshoot: Fraction of the transport distance by which the hand arrives past the
            target (along the motion): a hand moving fast stops late.
        aim_sigma: Random aiming error above the slot, on top of the overshoot.
        descent_speed: Speed of the descent into the rack, slower than the transport
            (fine positioning near contact; 4-7 cm/s).
        contact_height: Height above the tine tops at which the person stops, checks the
            gap between the tines and corrects the remaining error (before the rim can
            catch on a tine).
        contact_pause: How long that check takes.
        slow_height: Height above the place pose from which the person slows down for the
            last centimetres onto the rails.
        press_depth: Range of how far past the place pose the hand pushes down (the plate
            meets the rails; a person feels the contact and pushes a little).
        early_release_prob: Probability of opening the gripper before the plate touches the
            rails (it then drops the last centimetre into the slot).
        early_release_height: Height above the place pose for an early release.
        late_release_wait: Range of the wait before opening on a late release (the person
            makes sure the plate sits, then lets go).
        release_wait: Range of the wait after opening before pulling away (watching the
            plate settle).
        retreat_distance: How far the hand is pulled back up along the approach axis.
        retreat_speed: Speed of that retreat.
        stop_reaction: Range of time between the end of the motion and pressing Stop.
    """

    handle_rate_hz: float = 50.0
    start_pause: tuple[float, float] = (0.3, 1.3)
    transport_speed: tuple[float, float] = (0.1, 0.16)
    speed_jitter: float = 0.2
    wobble: float = 0.3
    wobble_hz: float = 1.5
    detour_sigma: float = 0.03
    detour_lift: tuple[float, float] = (0.0, 0.04)
    approach_height: float = 0.03
    overshoot: tuple[float, float] = (0.03, 0.12)
    aim_sigma: float = 0.006
    descent_speed: tuple[float, float] = (0.04, 0.07)
    contact_height: tuple[float, float] = (0.005, 0.02)
    contact_pause: tuple[float, float] = (0.2, 0.8)
    slow_height: tuple[float, float] = (0.02, 0.035)
    press_depth: tuple[float, float] = (0.0, 0.006)
    early_release_prob: float = 0.35
    early_release_height: tuple[float, float] = (0.005, 0.015)
    late_release_wait: tuple[float, float] = (0.1, 0.8)
    release_wait: tuple[float, float] = (0.3, 0.8)
    retreat_distance: tuple[float, float] = (0.03, 0.07)
    retreat_speed: tuple[float, float] = (0.05, 0.1)
    stop_reaction: tuple[float, float] = (0.2, 0.7)

    def __post_init__(self) -> None:
        for name in (
            "start_pause",
            "transport_speed",
            "detour_lift",
            "overshoot",
            "descent_speed",
            "contact_height",
            "contact_pause",
            "slow_height",
            "press_depth",
            "early_release_height",
            "late_release_wait",
            "release_wait",
            "retreat_distance",
            "retreat_speed",
            "stop_reaction",
        ):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise ConfigError(f"TeacherParams.{name} must be a range 0 <= lo <= hi")
        if min(self.transport_speed[0], self.descent_speed[0], self.retreat_speed[0]) <= 0:
            raise ConfigError("TeacherParams speeds must be positive")
        if not 0.0 <= self.early_release_prob <= 1.0:
            raise ConfigError("early_release_prob must be in [0, 1]")
        if not 1.0 <= self.handle_rate_hz <= 500.0:
            raise ConfigError("handle_rate_hz must be in [1, 500]")


class SimulatedTeacher:
    """Produces one placing demonstration per :meth:`demonstrate` call."""

    def __init__(self, rng: np.random.Generator, params: TeacherParams | None = None) -> None:
        """A teacher drawing its choices from ``rng``, with ``params`` (the defaults if None)."""
        self.params = params or TeacherParams()
        self.rng = rng

    def _u(self, lo_hi: tuple[float, float]) -> float:
        return float(self.rng.uniform(*lo_hi))

    def _speed(self, lo_hi: tuple[float, float]) -> float:
        return self._u(lo_hi) * float(np.exp(self.rng.normal(0.0, self.params.speed_jitter)))

    # ----- primitive actions of a person at the handle -----------------------------------------
    def _wait(self, session: TeachingSession, seconds: float) -> None:
        if seconds > 0:
            session.advance(seconds)

    def _drag(
        self, session: TeachingSession, start: np.ndarray, goal: np.ndarray, speed: float
    ) -> None:
        """Drag the handle from ``start`` to ``goal`` at a wobbling pace, minimum-jerk shaped."""
        p = self.params
        dist = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
        duration = max(dist / speed, 0.1)
        period = 1.0 / p.handle_rate_hz
        phase = self.rng.uniform(0, 2 * np.pi)
        u, t = 0.0, 0.0
        while u < 1.0:
            rate = 1.0 + p.wobble * np.sin(2 * np.pi * p.wobble_hz * t + phase)
            u = min(1.0, u + period / duration * rate)
            t += period
            s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)  # minimum jerk
            session.set_target(interpolate(start, goal, s))
            session.advance(period)

    # ----- one demonstration --------------------------------------------------------------------
    def demonstrate(self, session: TeachingSession, start: HeldObject) -> Recording:
        """Record one placing demonstration from the held start; returns the samples."""
        scene = _scene_of(session)
        place = place_pose_now(start, scene.tcp_pose(), scene.object_pose(start.object_name))
        here = scene.tcp_pose()
        session.start_recording()
        self._wait(session, self._u(self.params.start_pause))
        self._place_and_leave(session, start, place, here)
        return session.stop_recording()

    def finish(self, session: TeachingSession, held: HeldObject) -> Recording:
        """Take over from wherever the hand is and finish the place; returns the samples.

        The person reacts (the start pause), lifts the plate straight up out of the rack if
        it is down among the tines (dragging it sideways there would knock it on them), then
        places it as in a demonstration.
        """
        scene = _scene_of(session)
        session.start_recording()
        self._wait(session, self._u(self.params.start_pause))
        here = self._lift_clear(session, held.object_name)
        place = place_pose_now(held, scene.tcp_pose(), scene.object_pose(held.object_name))
        self._place_and_leave(session, held, place, here)
        return session.stop_recording()

    def _lift_clear(self, session: TeachingSession, plate: str) -> np.ndarray:
        """Raise the hand until the plate's lowest point clears the tine tops; where it is."""
        scene = _scene_of(session)
        here = scene.tcp_pose()
        depth = scene.rack.tine_top - plate_bottom(scene, plate)[2]
        if depth <= 0.0:
            return here
        up = here.copy()
        up[2, 3] += depth + self.params.approach_height
        self._drag(session, here, up, self._speed(self.params.descent_speed))
        return up

    def _place_and_leave(
        self, session: TeachingSession, start: HeldObject, place: np.ndarray, here: np.ndarray
    ) -> None:
        """Carry, lower, release, pull the hand away and press Stop (recording goes on)."""
        above, aim = self._transport(session, place, here)
        place, near = self._descend(session, start, place, above, aim)
        last = self._release(session, place, near)
        away = pregrasp_of(last, self._u(self.params.retreat_distance))
        self._drag(session, last, away, self._speed(self.params.retreat_speed))
        self._wait(session, self._u(self.params.stop_reaction))

    def _transport(
        self, session: TeachingSession, place: np.ndarray, here: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Carry the plate across and lower it toward the slot, the aiming error still there.

        It goes at the height it is held (over the plates standing in the rack), bows through
        a via point, and arrives over the slot past the target. Returns the pose above the
        tine tops that lines the plate up with the slot, and where the hand is aimed instead.
        """
        p, rng = self.params, self.rng
        above = pregrasp_of(place, _tine_height(_scene_of(session)) + p.approach_height)
        over = above.copy()
        over[2, 3] = max(above[2, 3], here[2, 3])
        travel = over[:3, 3] - here[:3, 3]
        direction = travel / max(float(np.linalg.norm(travel)), 1e-9)
        error = direction * self._u(p.overshoot) * float(np.linalg.norm(travel))
        error += rng.normal(0.0, p.aim_sigma, 3) * np.array([1.0, 1.0, 0.3])
        aim_over = over.copy()
        aim_over[:3, 3] += error
        via = interpolate(here, aim_over, 0.5)
        side = np.cross(direction, [0.0, 0.0, 1.0])
        side /= max(float(np.linalg.norm(side)), 1e-9)
        via[:3, 3] += side * rng.normal(0.0, p.detour_sigma)
        via[2, 3] += self._u(p.detour_lift)
        self._drag(session, here, via, self._speed(p.transport_speed))
        self._drag(session, via, aim_over, self._speed(p.transport_speed))
        aim = above.copy()
        aim[:3, 3] += error
        self._drag(session, aim_over, aim, self._speed(p.transport_speed))
        return above, aim

    def _descend(
        self,
        session: TeachingSession,
        start: HeldObject,
        place: np.ndarray,
        above: np.ndarray,
        aim: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Down to just above the tine tops, correct the aim there, and on toward the rails.

        Returns the place pose as re-aimed (for the plate as it sits in the hand now) and the
        pose a little above it where the last, slow descent starts.
        """
        p, scene = self.params, _scene_of(session)
        gap = pregrasp_of(place, _tine_height(scene) + self._u(p.contact_height))
        gap_off = gap.copy()
        gap_off[:3, 3] += (aim[:3, 3] - above[:3, 3]) * self.rng.uniform(0.3, 0.7)
        self._drag(session, aim, gap_off, self._speed(p.descent_speed))
        self._wait(session, self._u(p.contact_pause))
        # Looking at the gap: re-aim at where the plate must go, as it sits in the hand now.
        place = place_pose_now(start, scene.tcp_pose(), scene.object_pose(start.object_name))
        gap = pregrasp_of(place, float(np.dot(gap[:3, 3] - place[:3, 3], -place[:3, 2])))
        self._drag(session, gap_off, gap, self._speed(p.descent_speed))
        # Lower it between the tines toward the rails.
        near = pregrasp_of(place, self._u(p.slow_height))
        self._drag(session, gap, near, self._speed(p.descent_speed))
        return place, near

    def _release(self, session: TeachingSession, place: np.ndarray, near: np.ndarray) -> np.ndarray:
        """The final descent and the release, early or late; returns where the hand let go."""
        p = self.params
        final = pregrasp_of(place, -self._u(p.press_depth))
        slow = self._speed(p.descent_speed) * 0.6
        if self.rng.random() < p.early_release_prob:
            release_at = pregrasp_of(place, self._u(p.early_release_height))
            self._drag(session, near, release_at, slow)
            session.set_gripper(False)
            last = release_at
        else:
            self._drag(session, near, final, slow)
            self._wait(session, self._u(p.late_release_wait))
            session.set_gripper(False)
            last = final
        self._wait(session, self._u(p.release_wait))
        return last


def _scene_of(session: TeachingSession) -> Scene:
    """The simulated scene the session steers: the teacher reads the simulation's truth (where
    the plate and its slot are), which only a simulated world has."""
    if not isinstance(session.world, SimWorld):
        raise ConfigError("the simulated teacher steers a simulated world only")
    return session.world.scene


def _tine_height(scene: Scene) -> float:
    """How far the rack's tine tops stand above the rails, where a plate rests when placed."""
    assert scene.rack is not None
    return scene.rack.tine_top - scene.rack.rail_height


@dataclass(frozen=True)
class CollectionStats:
    """What a simulated-teacher collection produced.

    Attributes:
        saved: Demos written.
        failed: Demos that failed the placement test (discarded, counted as interventions).
        setup_failures: Starts where the plate slipped before recording (not demos at all).
        lengths: Steps of each saved demo.
    """

    saved: int
    failed: int
    setup_failures: int
    lengths: tuple[int, ...]


def collect_simulated(
    bundle: SimBundle,
    writer: DatasetWriter,
    episodes: int,
    teacher_rng: np.random.Generator,
    params: TeacherParams | None = None,
    query: str = "plates",
    on_attempt: Callable[[int, int, int], None] | None = None,
    max_attempts: int | None = None,
    max_failed_in_a_row: int = MAX_FAILED_IN_A_ROW,
    first_episode: int = 0,
) -> CollectionStats:
    """Have the simulated teacher record ``episodes`` successful demos into ``writer``.

    Each attempt resets the scene, picks up the plate the bundle's schedule gives the next
    demo under ``query`` (:meth:`~pvp.collection.bundle.SimBundle.query_for`, counting on from
    ``first_episode``; the rack re-stood as its ``shuffle_every`` says) and carries it to a
    sampled clearance pose (PvP's own pick-up, so the demos start as PvP's do),
    records one demonstration, and judges it by the placement test; failures are discarded and
    counted with ``writer.add_intervention()``, as a person would redo them.

    Args:
        bundle: The scene, robot and sensors the starts are picked up with (a dish rack;
            its generator draws the pick-ups: the run's teaching streams,
            :meth:`pvp.seeding.SeedTree.teaching`).
        writer: Where demos go (source ``kinesthetic``, teacher ``simulated``).
        episodes: Successful demos wanted.
        teacher_rng: Source of every teacher choice (the teaching streams' ``teacher``).
        params: Teacher parameters.
        query: The objects the planner chooses from (PvP's default, "plates").
        on_attempt: Called after each attempt with (saved, failed, episodes).
        max_attempts: Give up after this many attempts (default 3 x episodes + 5).
        max_failed_in_a_row: Give up after this many failed starts or placements in a row.
        first_episode: Demos the file already holds: where the schedule stands.

    Returns:
        Counts and lengths.

    Raises:
        TeachingError: Too many failed attempts, or ``max_failed_in_a_row`` in a row (failed
            starts or failed placements); the demos saved so far stay in the file.
    """
    teacher = SimulatedTeacher(teacher_rng, params)
    run = _TeachingRun(bundle, writer, teacher, query, first_episode)
    limit = max_attempts if max_attempts is not None else 3 * episodes + 5
    try:
        while run.saved < episodes:
            run.check_progress(episodes, limit, max_failed_in_a_row)
            start = run.held_start()
            if start is None:
                continue
            run.demonstrate(start)
            if on_attempt is not None:
                on_attempt(run.saved, run.failed, episodes)
    finally:
        run.session.close()
    return CollectionStats(run.saved, run.failed, run.setup_failures, tuple(run.lengths))


class _TeachingRun:
    """The state of one :func:`collect_simulated` run: session, teacher and counts."""

    def __init__(
        self,
        bundle: SimBundle,
        writer: DatasetWriter,
        teacher: SimulatedTeacher,
        query: str,
        first_episode: int,
    ) -> None:
        self.bundle = bundle
        self.writer = writer
        self.teacher = teacher
        self.query = query
        self.world = bundle.world
        self.session = TeachingSession(self.world)
        self.saved = self.failed = self.setup_failures = self.attempts = 0
        self.first_episode = first_episode  # where the schedule stands
        self.lengths: list[int] = []
        self.streak, self.last_failure = 0, ""  # failed starts and placements in a row

    def _failed(self, why: str) -> None:
        self.streak += 1
        self.last_failure = why

    def check_progress(self, episodes: int, limit: int, in_a_row: int) -> None:
        """Give up when no plate can be grasped for a start, after ``limit`` attempts, or
        after ``in_a_row`` failures in a row."""
        kept = (
            f"{self.writer.path} keeps {counted(self.writer.episodes, 'demo')}; rerun with "
            "--resume to continue"
        )
        if self.setup_failures > 10 * episodes + 10:
            raise TeachingStalled(
                "no plate could be grasped for a start; check the scene configuration", kept
            )
        if self.streak >= in_a_row:
            raise TeachingStalled(
                f"stopped after {self.streak} failed attempts in a row (the last: "
                f"{self.last_failure})",
                kept,
            )
        if self.attempts >= limit:
            raise TeachingStalled(
                f"the simulated teacher placed {self.saved} of {episodes} plates in "
                f"{self.attempts} attempts; check the scene configuration",
                kept,
            )

    def held_start(self) -> PickUp | None:
        """Reset the scene and pick a plate up to a clearance pose; None if that failed."""
        self.session.release_arm()
        episode = self.first_episode + self.saved  # the schedule's turn for the next demo
        self.bundle.stand_for(episode)
        self.bundle.reset_scene()
        query = self.bundle.query_for(episode, self.query)
        try:
            with physics_guard():
                start = pick_up(self.bundle, query, self.bundle.rng)
        except PhysicsFailure as exc:  # the next attempt's reset recovers the data
            start = Unretrieved("", str(exc))
        if isinstance(start, Unretrieved):
            # Not a demonstration: the start (PvP's pick-up) failed.
            self.setup_failures += 1
            self._failed(f"start: {start.reason}")
            log.info("start %d: %s; retrying", self.setup_failures, start.reason)
            return None
        return start

    def demonstrate(self, start: PickUp) -> None:
        """Record one demonstration from ``start``; keep it if it placed, else count it."""
        self.attempts += 1
        self.session.sync_to_arm()
        plate = start.object_name
        try:
            with physics_guard():
                rec = self.teacher.demonstrate(self.session, start)
                result = self.world.judge(plate)
        except PhysicsFailure as exc:  # the next attempt's reset recovers the data
            self._discard(str(exc))
            return
        if result.success:
            attrs = {
                "plate": plate,
                "slot": start.home,
                "arrangement": self.bundle.arrangement,
                "placed": True,
                "placed_in": str(result.target),
            }
            self.session.save(self.writer, rec, attrs)
            self.saved += 1
            self.streak = 0
            self.lengths.append(rec.num_steps)
        else:
            self._discard(result.reason)

    def _discard(self, reason: str) -> None:
        """A demonstration that did not place: not kept, counted as a person would redo it."""
        log.info("attempt %d failed (%s); discarded", self.attempts, reason)
        self.writer.add_intervention()
        self.failed += 1
        self._failed(f"placement: {reason}")
