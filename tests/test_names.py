"""One meaning per name. ``task`` is a scene (:mod:`pvp.tasks`); what an executor runs is a
job. ``home`` is where an object stood before it was picked up (text: ``slot_3``, ``coaster``,
``table``), never a pose of the arm (that is the scan pose). A depth model and a policy head
never share a name."""

from __future__ import annotations

import ast
import inspect
from collections.abc import Iterator
from pathlib import Path

from pvp.executor import Executor, LocalPool, RayCluster
from pvp.policy.config import HEADS
from pvp.sim.config import DEPTH_MODELS

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pvp", "teleop", "analysis", "workbench", "benchmarks")


def _trees() -> Iterator[tuple[str, ast.AST]]:
    for folder in SOURCES:
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield str(path.relative_to(ROOT)), ast.parse(path.read_text(), filename=str(path))


def test_the_only_class_named_task_is_the_scene_record():
    found = [
        f"{where}:{node.name}"
        for where, tree in _trees()
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef) and node.name.endswith("Task")
    ]
    assert found == ["pvp/tasks.py:Task"]


def test_every_executor_runs_jobs():
    for cls in (Executor, LocalPool, RayCluster):
        assert list(inspect.signature(cls.run).parameters) == ["self", "fn", "jobs"], cls


def _is_str(annotation: ast.expr | None) -> bool:
    return isinstance(annotation, ast.Name) and annotation.id == "str"


def _homes(tree: ast.AST) -> Iterator[tuple[int, str]]:
    """Every ``home`` that is not text: a parameter or a field not annotated ``str``, and
    any attribute ``home`` assigned (``self.home = ...``)."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs]:
                if arg.arg == "home" and not _is_str(arg.annotation):
                    yield node.lineno, "a parameter home that is not str"
        elif (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and node.target.id == "home"
            and not _is_str(node.annotation)
        ):
            yield node.lineno, "a field home that is not str"
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Attribute) and target.attr == "home":
                    yield node.lineno, "an attribute home set"


def test_home_is_text_naming_where_an_object_stood():
    found = [f"{where}:{line}: {what}" for where, tree in _trees() for line, what in _homes(tree)]
    assert found == []


def test_no_depth_model_is_named_as_a_policy_head():
    assert not set(DEPTH_MODELS) & set(HEADS)
