"""The table of tasks: one record per task, looked up by name, an unknown name refused."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from pvp.collection.config import CollectionConfig
from pvp.errors import ConfigError
from pvp.evaluation.kinds import check_kind
from pvp.sim.config import SceneConfig
from pvp.tasks import TASK_TABLE, TASKS, task_named

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["kitchen", "", "DISHRACK", None])
def test_an_unknown_task_is_refused_in_one_line_naming_the_valid_ones(name) -> None:
    with pytest.raises(ConfigError) as info:
        task_named(name)
    message = str(info.value)
    assert "\n" not in message and all(t in message for t in TASKS)


def test_configs_refuse_an_unknown_task_through_the_table() -> None:
    for make in (SceneConfig, CollectionConfig):
        with pytest.raises(ConfigError, match="valid tasks are dishrack, table"):
            make(task="kitchen")


@pytest.mark.parametrize("name", TASKS)
def test_a_collection_takes_its_defaults_from_the_task_record(name: str) -> None:
    task, cfg = task_named(name), CollectionConfig(task=name)
    assert cfg.query == task.default_query
    assert cfg.clearance_offset == task.clearance_offset


def test_only_a_task_with_a_rack_re_stands_plates_or_takes_rack_options() -> None:
    for task in TASK_TABLE.values():
        if task.has_rack:
            CollectionConfig(task=task.name, shuffle_every=2)
        else:
            with pytest.raises(ConfigError, match="has no rack"):
                CollectionConfig(task=task.name, shuffle_every=2)


def test_the_start_kinds_a_task_has_are_the_ones_its_record_lists() -> None:
    for task in TASK_TABLE.values():
        for kind in ("rack", "table"):
            if kind in task.start_kinds:
                check_kind(task.name, kind)
            else:
                with pytest.raises(ConfigError, match="needs a dishrack policy"):
                    check_kind(task.name, kind)


def test_a_setting_places_each_vessel_on_an_object_of_the_same_setting() -> None:
    for task in TASK_TABLE.values():
        names = {o.name for o in task.setting}
        assert set(task.targets) <= names and set(task.targets.values()) <= names


def _compares_to_a_task_name(node: ast.AST) -> bool:
    """``x == "dishrack"``, ``"table" != task``, ``task in ("dishrack",)``..."""
    if not isinstance(node, ast.Compare):
        return False
    sides = [node.left, *node.comparators]
    named = any(isinstance(s, ast.Constant) and s.value in TASKS for s in sides)
    named |= any(
        isinstance(s, (ast.Tuple, ast.List, ast.Set))
        and any(isinstance(e, ast.Constant) and e.value in TASKS for e in s.elts)
        for s in sides
    )
    mentions_task = "task" in ast.unparse(node)
    return named and mentions_task


def _places_where(matches) -> list[str]:
    """``file:line`` of every syntax node of the project's code that ``matches``."""
    found = []
    for package in ("pvp", "teleop", "analysis", "workbench"):
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text(), filename=str(path))
            found += [
                f"{path.relative_to(ROOT)}:{node.lineno}"
                for node in ast.walk(tree)
                if matches(node)
            ]
    return found


def test_no_code_branches_on_a_task_name_outside_the_table() -> None:
    assert _places_where(_compares_to_a_task_name) == []


def _task_defaults_to_a_name(node: ast.AST) -> bool:
    """A function with a parameter named ``task`` whose default is a task's name written out."""
    if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
        return False
    node = node.args
    positional = [*node.posonlyargs, *node.args]
    pairs = list(
        zip(positional[len(positional) - len(node.defaults) :], node.defaults, strict=True)
    )
    pairs += [
        (a, d) for a, d in zip(node.kwonlyargs, node.kw_defaults, strict=True) if d is not None
    ]
    return any(
        a.arg == "task" and isinstance(d, ast.Constant) and d.value in TASKS for a, d in pairs
    )


def test_no_function_defaults_its_task_to_a_name_outside_the_table() -> None:
    assert _places_where(_task_defaults_to_a_name) == []
