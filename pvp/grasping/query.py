"""Text query -> scene objects: the stand-in for Grounding-DINO + Segment Anything.

The paper asks an open-vocabulary detector for boxes matching phrases such as "green plate",
"plates", "cup" or "objects". In simulation we know what every object is, so a query is matched
against each :class:`~pvp.sim.labels.SceneObject`'s colour, category and name.

Grammar (case and whitespace insensitive; ``-`` and ``_`` count as spaces):

* ``objects`` / ``all`` / ``everything`` (optionally ``all objects``): every movable object.
* a category, singular or plural (``plate``, ``plates``, ``bowl``, ``cup``; ``mug`` is a cup).
* a colour, alone (``red``: every movable object of that colour) or before a category
  (``green plate``, ``wheat straw plate``).
* an object's exact name (``green_plate``).
* several phrases joined by ``,`` or ``and`` (``bowl and mug``): the union, in scene order;
  every phrase must match something.

Fixtures (``movable=False``, e.g. coasters) are only selected when named by category or name,
never by ``objects`` or a colour alone: they are not things to pick up.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence

from pvp.errors import UnknownObjectError
from pvp.sim.labels import SceneObject

logger = logging.getLogger(__name__)

# Words (after normalisation) that name a category, mapped to the category.
_CATEGORY_WORDS: dict[str, str] = {
    "plate": "plate",
    "plates": "plate",
    "dish": "plate",
    "dishes": "plate",
    "bowl": "bowl",
    "bowls": "bowl",
    "cup": "cup",
    "cups": "cup",
    "mug": "cup",
    "mugs": "cup",
    "coaster": "coaster",
    "coasters": "coaster",
}
_ALL_PHRASES = frozenset({"objects", "object", "all", "everything", "all objects", "things"})
_ARTICLES = frozenset({"the", "a", "an", "any", "every"})


def _normalise(text: str) -> str:
    """Lower-case, hyphens/underscores to spaces, whitespace collapsed."""
    return " ".join(re.sub(r"[-_]", " ", text.lower()).split())


def _phrases(query: str) -> list[str]:
    parts = re.split(r",|\band\b|&|\+", query.lower())
    return [p for p in (_normalise(part) for part in parts) if p]


def _match_phrase(phrase: str, objects: Sequence[SceneObject]) -> list[SceneObject]:
    if phrase in _ALL_PHRASES:
        return [o for o in objects if o.movable]
    by_name = [o for o in objects if _normalise(o.name) == phrase]
    if by_name:
        return by_name
    words = [w for w in phrase.split() if w not in _ARTICLES]
    if not words:
        return []
    category = _CATEGORY_WORDS.get(words[-1])
    colour_words = words[:-1] if category is not None else words
    colour = " ".join(colour_words)
    # "wheat straw" and "wheatstraw" both match a colour spelt "wheat-straw".
    colour_key = colour.replace(" ", "")
    matches = []
    for obj in objects:
        if category is not None and obj.category != category:
            continue
        if category is None and not obj.movable:
            continue  # a bare colour never selects fixtures
        if colour_key and _normalise(obj.colour).replace(" ", "") != colour_key:
            continue
        matches.append(obj)
    return matches


def describe_scene(objects: Sequence[SceneObject]) -> str:
    """One-line listing of a scene's objects, e.g. ``green_plate (green plate), ...``."""
    if not objects:
        return "nothing"
    return ", ".join(f"{o.name} ({o.colour} {o.category})" for o in objects)


def select_objects(query: str, objects: Sequence[SceneObject]) -> list[SceneObject]:
    """Select the scene objects that a text query describes.

    Args:
        query: Text such as ``"green plate"``, ``"plates"``, ``"mug"``, ``"objects"`` or
            ``"bowl and mug"``; see the module docstring for the grammar.
        objects: Everything the scene holds.

    Returns:
        The matching objects, without duplicates, in the order of ``objects``.

    Raises:
        UnknownObjectError: Nothing matches; the message lists what the scene holds.
    """
    phrases = _phrases(query)
    chosen: set[int] = set()
    for phrase in phrases:
        hits = _match_phrase(phrase, objects)
        logger.debug("query phrase %r matched %s", phrase, [o.name for o in hits])
        if not hits:
            # Every phrase must match: "green plate and purple plate" is a typo, not a wish.
            what = repr(query.strip()) if len(phrases) == 1 else f"{phrase!r} in {query.strip()!r}"
            raise UnknownObjectError(
                f"no object matches {what}; the scene holds: {describe_scene(objects)}"
            )
        chosen.update(id(o) for o in hits)
    if not chosen:
        raise UnknownObjectError(
            f"empty query {query!r}; the scene holds: {describe_scene(objects)}"
        )
    return [o for o in objects if id(o) in chosen]
