"""The browser view for correcting a policy: watch its rollout, take over, guide, save.

It is the teach view (:class:`~workbench.teach_view.TeachView`: the mirrored scene, the
handle, one steering browser, the status line and the wrist image) with the correction's
controls: Take over (a button, and the key T) while the policy acts; Stop and save, Discard
(and the key D) and the gripper toggle once the person guides the arm. A button that does
nothing in the current phase is disabled rather than hidden, so that none moves under the
pointer.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from typing import Literal

import numpy as np
import viser

from pvp.sim.visual import MjModel
from workbench.commands import DiscardCmd, StopSaveCmd, TakeOverCmd
from workbench.scene_mirror import DEFAULT_GROUPS
from workbench.teach_view import TeachView, gripper_label

TAKE_OVER_KEY = "T"
"""The key that takes over, as the Take over button does (viser's command hotkey)."""

DISCARD_KEY = "D"
"""The key that drops the correction in progress, as the Discard button does."""

Phase = Literal["between", "watching", "correcting"]


class CorrectView(TeachView):
    """GUI for taking over a policy's rollout and guiding the arm by the handle.

    Attributes:
        commands: Queue of :class:`~workbench.commands.TakeOverCmd`, ``StopSaveCmd``,
            ``DiscardCmd``, ``GripperCmd`` and ``HandleCmd`` values, in click order.
        buttons: Button handles by role: "take_over", "stop_save", "discard", "gripper".
        take_over_key: The command palette's entry whose hotkey is :data:`TAKE_OVER_KEY`.
        discard_key: The command palette's entry whose hotkey is :data:`DISCARD_KEY`.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        model: MjModel,
        *,
        tcp_position: Sequence[float] = (0.4, 0.0, 0.4),
        tcp_wxyz: Sequence[float] = (0.0, 1.0, 0.0, 0.0),
        groups: Collection[int] = DEFAULT_GROUPS,
        handle_scale: float = 0.3,
        camera_position: Sequence[float] = (1.4, -1.2, 1.0),
    ) -> None:
        """Build the scene mirror and the GUI (the arguments are :class:`TeachView`'s, less
        the reset's plates and slots: the starts come from the run)."""
        # No plate or slot choices to check: the teach view's own construction, with these
        # controls in place of its own.
        self._build(server, model, tcp_position, tcp_wxyz, groups, handle_scale, camera_position)
        self.set_phase("between")

    def _add_controls(self, gui: viser.GuiApi) -> None:
        self._recording = gui.add_markdown(_banner("between", ""))
        self.buttons: dict[str, viser.GuiButtonHandle] = {
            "take_over": gui.add_button(
                "Take over", color="orange", hint=f"or press {TAKE_OVER_KEY}"
            ),
            "stop_save": gui.add_button("Stop and save", color="green"),
            "discard": gui.add_button("Discard", hint=f"or press {DISCARD_KEY}"),
            "gripper": gui.add_button(gripper_label(True)),
        }
        take_over = self._make_simple(TakeOverCmd())
        self.buttons["take_over"].on_click(take_over)
        self.buttons["stop_save"].on_click(self._make_simple(StopSaveCmd()))
        self.buttons["gripper"].on_click(self._on_gripper)
        self.take_over_key = gui.add_command(
            "Take over", description="the arm follows the handle", hotkey=TAKE_OVER_KEY
        )
        self.take_over_key.on_trigger(take_over)  # type: ignore[arg-type]  # same client fields
        discard = self._make_simple(DiscardCmd())
        self.buttons["discard"].on_click(discard)
        self.discard_key = gui.add_command(
            "Discard", description="drop this correction, replay the rollout", hotkey=DISCARD_KEY
        )
        self.discard_key.on_trigger(discard)  # type: ignore[arg-type]

    # ---- simulation thread -> browser ----

    def set_phase(self, phase: Phase, line: str = "") -> None:
        """Enable the controls of a phase and show its banner.

        Args:
            phase: ``watching`` (the policy acts: Take over), ``correcting`` (the person
                guides: Stop and save, Discard, the gripper) or ``between`` (a start is being drawn,
                or a rollout judged: nothing to press).
            line: The banner's second line, short enough for one line of the panel (the
                rollout and its step, or the steps recorded).
        """
        self.buttons["take_over"].disabled = phase != "watching"
        self.take_over_key.disabled = phase != "watching"
        self.buttons["stop_save"].disabled = phase != "correcting"
        self.buttons["discard"].disabled = phase != "correcting"
        self.discard_key.disabled = phase != "correcting"
        self.buttons["gripper"].disabled = phase != "correcting"
        self._recording.content = _banner(phase, line)
        with self._lock:
            self._marker_shown = phase == "correcting"
        self._recording_marker.visible = phase == "correcting"

    def snap_handle(self, position: Sequence[float], wxyz: Sequence[float]) -> None:
        """Put a new handle at the hand (the TCP's position and orientation), so that a drag
        starts where the hand is, whatever a page did with the old one while watching."""
        with self._lock:
            self._tcp = (np.asarray(position, dtype=float), np.asarray(wxyz, dtype=float))
        self._add_handle()


def _banner(phase: Phase, line: str) -> str:
    # Two short lines in every phase, so the buttons below never move when it changes.
    title = {
        "between": "## Between rollouts",
        "watching": "## Watching the policy",
        "correcting": "## 🔴 Correcting",
    }[phase]
    return f"{title}\n{line or 'the next rollout starts by itself'}"
