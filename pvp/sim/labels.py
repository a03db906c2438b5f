"""What each object in a scene is, in the words a text query matches: name, category, colour."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pvp.errors import ConfigError

Category = Literal["plate", "bowl", "cup", "coaster"]
CATEGORIES: tuple[str, ...] = ("plate", "bowl", "cup", "coaster")


@dataclass(frozen=True)
class SceneObject:
    """One object in a scene.

    Attributes:
        name: Unique name, also the MuJoCo body name (e.g. ``"green_plate"``).
        category: What kind of object it is; queries match it in singular or plural.
        colour: A colour word a query can match (``"green"``, ``"wheat-straw"``...).
        rgba: Display colour.
        movable: Whether it is something to pick and place (supports such as the coaster
            and the dinner plate under the bowl are not).
    """

    name: str
    category: Category
    colour: str
    rgba: tuple[float, float, float, float]
    movable: bool = True

    def __post_init__(self) -> None:
        if self.category not in CATEGORIES:
            raise ConfigError(f"category {self.category!r} is not one of {', '.join(CATEGORIES)}")
