"""A PvP cycle drives its world through the World protocol alone, and places as it did."""

from __future__ import annotations

from typing import Any

from pvp.collection.bundle import SimBundle
from pvp.collection.config import CollectionConfig
from pvp.collection.cycle import PvPCycle
from pvp.world import World

PROTOCOL = frozenset(n for n in vars(World) if not n.startswith("_"))


class RecordingWorld:
    """A world that hands every member asked for on to a simulated one and records its name."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner
        self.calls: list[str] = []

    def __getattr__(self, name: str) -> Any:
        self.calls.append(name)
        return getattr(self._inner, name)


def _in_order(wanted: list[str], calls: list[str]) -> bool:
    """Whether ``wanted`` occurs in ``calls`` in this order (other calls between allowed)."""
    rest = iter(calls)
    return all(any(call == name for call in rest) for name in wanted)


def test_a_pvp_cycle_runs_on_the_world_protocol_alone() -> None:
    with SimBundle(CollectionConfig(seed=0)) as bundle:
        recording = RecordingWorld(bundle.world)
        bundle.world = recording  # type: ignore[assignment]
        result = PvPCycle(bundle).run_cycle()
    assert result.outcome == "success", result.reason
    assert set(recording.calls) <= PROTOCOL, set(recording.calls) - PROTOCOL
    # Grasp (open to width, approach, close, feel), retrieve (logged), place, judge.
    phases = ["set_gripper_width", "move_to", "move_to", "grip", "tactile", "log_tcp"]
    assert _in_order([*phases, "move_to", "steer", "act", "judge"], recording.calls)


def test_in_order_reads_a_subsequence() -> None:
    assert _in_order(["a", "c"], ["a", "b", "c"])
    assert not _in_order(["c", "a"], ["a", "b", "c"])
    assert not _in_order(["a", "a"], ["a", "b"])
