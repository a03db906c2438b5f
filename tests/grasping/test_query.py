"""Text queries select the right scene objects, or fail with a listing of the scene."""

from __future__ import annotations

import pytest

from pvp.errors import PvpError, UnknownObjectError
from pvp.grasping.query import select_objects
from pvp.sim.labels import SceneObject


def _obj(name: str, category: str, colour: str, movable: bool = True) -> SceneObject:
    return SceneObject(name, category, colour, (0.5, 0.5, 0.5, 1.0), movable)  # type: ignore[arg-type]


SCENE = [
    _obj("green_plate", "plate", "green"),
    _obj("blue_plate", "plate", "blue"),
    _obj("red_plate", "plate", "red"),
    _obj("straw_plate", "plate", "wheat-straw"),
    _obj("red_bowl", "bowl", "red"),
    _obj("red_mug", "cup", "red"),
    _obj("red_coaster", "coaster", "red", movable=False),
]


def _names(query: str) -> list[str]:
    return [o.name for o in select_objects(query, SCENE)]


@pytest.mark.parametrize(
    ("query", "expected"),
    [
        ("green plate", ["green_plate"]),
        ("  Blue   PLATE ", ["blue_plate"]),
        ("plates", ["green_plate", "blue_plate", "red_plate", "straw_plate"]),
        ("plate", ["green_plate", "blue_plate", "red_plate", "straw_plate"]),
        ("bowl", ["red_bowl"]),
        ("mug", ["red_mug"]),
        ("cup", ["red_mug"]),
        ("red", ["red_plate", "red_bowl", "red_mug"]),
        ("red plate", ["red_plate"]),
        ("wheat-straw plate", ["straw_plate"]),
        ("wheat straw plate", ["straw_plate"]),
        ("Wheat_Straw", ["straw_plate"]),
        ("the green plate", ["green_plate"]),
        ("bowl and mug", ["red_bowl", "red_mug"]),
        ("blue plate, green plate", ["green_plate", "blue_plate"]),
        ("green_plate", ["green_plate"]),
        ("coaster", ["red_coaster"]),
    ],
)
def test_queries_select_expected_objects(query: str, expected: list[str]) -> None:
    assert _names(query) == expected


@pytest.mark.parametrize("query", ["objects", "ALL", "all objects"])
def test_objects_selects_every_movable_object_and_no_fixture(query: str) -> None:
    names = _names(query)
    assert names == [o.name for o in SCENE if o.movable]
    assert "red_coaster" not in names


@pytest.mark.parametrize("query", ["purple plate", "spoon", "", "green plate and purple plate"])
def test_unmatched_query_raises_with_scene_listing(query: str) -> None:
    with pytest.raises(UnknownObjectError) as info:
        select_objects(query, SCENE)
    message = str(info.value)
    assert "\n" not in message
    assert "green_plate (green plate)" in message
    assert "straw_plate (wheat-straw plate)" in message
    assert "red_coaster (red coaster)" in message
    assert isinstance(info.value, PvpError)


def test_colour_of_other_category_does_not_match() -> None:
    with pytest.raises(UnknownObjectError):
        select_objects("green bowl", SCENE)
