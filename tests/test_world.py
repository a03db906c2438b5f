"""The World protocol and its one implementation: every member named, each said in a line."""

from __future__ import annotations

import inspect

from pvp.sim.world import SimWorld
from pvp.world import World


def _members(cls: type) -> set[str]:
    return {n for n in vars(cls) if not n.startswith("_")}


def test_sim_world_has_every_member_the_protocol_names() -> None:
    assert _members(World) - set(dir(SimWorld)) == set()


def test_every_protocol_member_is_documented_in_one_line() -> None:
    for name in _members(World):
        member = vars(World)[name]
        doc = inspect.getdoc(member.fget if isinstance(member, property) else member)
        assert doc and "\n" not in doc, name
