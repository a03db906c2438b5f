"""The Teach tab's browser view app: the teach app, counting the demos a person drops."""

from __future__ import annotations

from workbench.commands import TeachCommand
from workbench.teach_app import TeachApp


class CountingTeachApp(TeachApp):
    """The teach app, also counting the demos a person dropped (Discard, or too short to save).

    A demo is in hand while recording or while an unplaced one waits for a second save; a
    command that leaves no demo in hand without a new save dropped it.
    """

    discarded = 0

    def _in_hand(self) -> tuple[bool, bool]:
        session = self.session
        return (session is not None and session.recording, self.unconfirmed is not None)

    def apply(self, cmd: TeachCommand) -> None:
        recording, waiting = self._in_hand()
        saved = self.saved
        super().apply(cmd)
        if self.saved != saved:
            return
        still_recording, still_waiting = self._in_hand()
        dropped_waiting = waiting and not still_waiting
        dropped_recording = recording and not still_recording and not still_waiting
        if dropped_waiting or dropped_recording:
            self.discarded += 1
