"""Imports only run down: every module's imports, read from its source, obey the layers.

Within ``pvp`` each part has a rank, and a module may import only parts of a lower rank (and
its own part). ``pvp/policy`` is the learning half: it reads datasets and actions, never the
simulator. Between the top-level packages: ``workbench -> analysis -> teleop -> pvp``; within
``workbench``, ``cli -> tui -> workbench``'s own modules (the CLI opens the app; the app and
the CLI share what lives beside them). Inside a part, module-level imports form no cycle.
Imports by name (``importlib.import_module("...")``, ``__import__("...")``) count too. Outside
``pvp.sim`` no module imports MuJoCo but those :data:`MAY_IMPORT_MUJOCO` names, and none
imports ``pvp.sim.robot`` or names ``SimRobot`` but those :data:`MAY_BUILD_SIM_ROBOT` names:
the rest drive a :class:`pvp.world.World`.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pvp", "teleop", "analysis", "workbench")
PACKAGE_RANK = {"pvp": 0, "teleop": 1, "analysis": 2, "workbench": 3}

# Rank of each part of pvp: a top-level module or a subpackage. A part may import only parts
# of a strictly lower rank; a new part must be given a rank here before it can be imported.
PVP_RANK = {
    "pvp": 0,  # the package itself: sets up headless rendering
    "pvp.errors": 0,
    "pvp.words": 0,
    "pvp.timing": 0,
    "pvp.se3": 1,
    "pvp.outcomes": 1,
    "pvp.seeding": 1,
    "pvp.executor": 1,
    "pvp.locks": 1,
    "pvp.atomic": 1,
    "pvp.tasks": 1,
    "pvp.renames": 1,
    "pvp.filter_keys": 2,
    "pvp.reversal": 2,
    "pvp.noise": 2,
    "pvp.dataset": 3,
    "pvp.placement": 3,  # the test's thresholds and verdict; pvp.sim.placement measures them
    "pvp.actions": 3,  # what an action row commands; pvp.sim.actions executes it
    "pvp.sim": 4,
    "pvp.grasping": 5,
    "pvp.render": 6,
    "pvp.world": 6,
    "pvp.collection": 7,
    "pvp.policy": 7,
    "pvp.evaluation": 8,
    "pvp.envs": 9,
    "pvp.export": 8,
}
# Modules outside pvp.sim that may import MuJoCo: the rest ask pvp.sim (its scene, robot,
# contact and visual helpers) and name the project's errors, so the simulator stays behind it.
MAY_IMPORT_MUJOCO: frozenset[str] = frozenset()
# Modules outside pvp.sim that may build a simulated robot, each with the reason.
MAY_BUILD_SIM_ROBOT: dict[str, str] = {
    "pvp.collection.bundle": "the factory of the simulation a pick-up runs in: it builds the "
    "robot, its SimWorld and cameras, and re-stands the rack",
    "pvp.render.overview": "a picture of a simulated scene's cameras and pads around a reference "
    "grasp, which pvp.sim.reference_grasps holds with the robot",
}
# Parts of workbench: the command line may open the app, the app may not call into the CLI.
WORKBENCH_RANK = {"workbench": 0, "workbench.tui": 1, "workbench.cli": 2}
# The learning half may use these and nothing else of pvp.
POLICY_MAY_IMPORT = frozenset(
    {
        "pvp",
        "pvp.errors",
        "pvp.se3",
        "pvp.seeding",
        "pvp.reversal",
        "pvp.dataset",
        "pvp.locks",
        "pvp.atomic",
        "pvp.timing",
    }
)


@dataclass(frozen=True)
class Import:
    """One import statement: which module makes it, what it names, and where."""

    module: str  # dotted name of the importing module
    target: str  # dotted name of the imported module
    line: int
    lazy: bool = False  # inside a function: runs when called, not when the module loads


def module_name(root: Path, path: Path) -> str:
    """Dotted module name of a source file under ``root``."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(root: Path, dotted: str) -> bool:
    base = root.joinpath(*dotted.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports_of(root: Path, path: Path) -> list[Import]:
    """Every import in a file, functions' lazy imports included, as absolute module names.

    ``from a import b`` names ``a.b`` when that is a module of the tree, else ``a``.
    """
    name = module_name(root, path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), filename=str(path))
    lazy_lines = _lines_inside_functions(tree)
    found: list[Import] = []
    for node in ast.walk(tree):
        lazy = node.lineno in lazy_lines if hasattr(node, "lineno") else False
        if isinstance(node, ast.Import):
            found += [Import(name, alias.name, node.lineno, lazy) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                full = f"{source}.{alias.name}"
                target = full if _is_module(root, full) else source
                found.append(Import(name, target, node.lineno, lazy))
        elif isinstance(node, ast.Call) and _imports_by_name(node):
            found.append(Import(name, node.args[0].value, node.lineno, lazy))
    return found


def _imports_by_name(call: ast.Call) -> bool:
    """``importlib.import_module("a.b")``, ``import_module("a.b")`` or ``__import__("a.b")``."""
    func = call.func
    called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    if called not in ("import_module", "__import__") or not call.args:
        return False
    first = call.args[0]
    return isinstance(first, ast.Constant) and isinstance(first.value, str)


def _lines_inside_functions(tree: ast.Module) -> set[int]:
    """The line numbers of every statement inside a function body."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            for inner in ast.walk(node):
                if hasattr(inner, "lineno") and inner is not node:
                    lines.add(inner.lineno)
    return lines


def part_of(target: str) -> str | None:
    """The layered part a module belongs to (``pvp.sim``, ``workbench.cli``, ``teleop``...),
    None if external."""
    top = target.split(".")[0]
    if top not in PACKAGES:
        return None
    if top == "workbench":
        second = ".".join(target.split(".")[:2])
        return second if second in WORKBENCH_RANK else "workbench"
    if top != "pvp":
        return top
    return ".".join(target.split(".")[:2])


def violation(imp: Import) -> str | None:
    """Why an import runs upward or sideways, or None when it is allowed."""
    source, target = part_of(imp.module), part_of(imp.target)
    if source is None or target is None or source == target:
        return None
    where = f"{imp.module} (line {imp.line}) imports {imp.target}"
    src_pkg, dst_pkg = source.split(".")[0], target.split(".")[0]
    if src_pkg != dst_pkg:
        if PACKAGE_RANK[dst_pkg] > PACKAGE_RANK[src_pkg]:
            return f"{where}: {src_pkg} may not import {dst_pkg}"
        return None
    if src_pkg == "workbench":
        if WORKBENCH_RANK[target] > WORKBENCH_RANK[source]:
            return f"{where}: {source} may not import {target}"
        return None
    if src_pkg != "pvp":
        return None
    for part in (source, target):
        if part not in PVP_RANK:
            return f"{where}: give {part} a rank in PVP_RANK first"
    if source == "pvp.policy":
        if target not in POLICY_MAY_IMPORT:
            return f"{where}: the policy may import only {sorted(POLICY_MAY_IMPORT)}"
        return None
    if PVP_RANK[target] >= PVP_RANK[source]:
        return (
            f"{where}: {target} (rank {PVP_RANK[target]}) is not below "
            f"{source} (rank {PVP_RANK[source]})"
        )
    return None


def layer_violations(root: Path) -> list[str]:
    """Every import under ``root``'s packages that breaks the layers."""
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")) if (root / package).is_dir() else ():
            out += [v for v in map(violation, imports_of(root, path)) if v is not None]
    return out


def test_imports_only_run_down() -> None:
    assert layer_violations(ROOT) == []


def mujoco_importers(root: Path) -> list[str]:
    """Every module outside ``pvp.sim`` and :data:`MAY_IMPORT_MUJOCO` that imports MuJoCo."""
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")) if (root / package).is_dir() else ():
            for imp in imports_of(root, path):
                inside = part_of(imp.module) == "pvp.sim" or imp.module in MAY_IMPORT_MUJOCO
                if imp.target.split(".")[0] == "mujoco" and not inside:
                    out.append(f"{imp.module} (line {imp.line}) imports {imp.target}")
    return out


def test_only_pvp_sim_imports_mujoco() -> None:
    assert mujoco_importers(ROOT) == []


def test_a_new_module_importing_mujoco_is_caught(tmp_path: Path) -> None:
    files = {
        "pvp/sim/s.py": "import mujoco\n",
        "pvp/placement.py": "import mujoco.viewer\n",
        "teleop/t.py": "def f():\n    from mujoco import MjData\n",
        "workbench/w.py": "import numpy\n",
    }
    assert mujoco_importers(_tree(tmp_path, files)) == [
        "pvp.placement (line 1) imports mujoco.viewer",
        "teleop.t (line 2) imports mujoco",
    ]


def _names_sim_robot(tree: ast.Module) -> list[int]:
    """The lines of code (not docstrings) that name ``SimRobot``."""
    return [node.lineno for node in ast.walk(tree) if _named(node) == "SimRobot"]


def _named(node: ast.AST) -> str | None:
    """The name a name, an attribute or an imported alias stands for; None for other nodes."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.alias):
        return node.name.split(".")[-1]
    return None


def sim_robot_users(root: Path) -> list[str]:
    """Every module outside ``pvp.sim`` and :data:`MAY_BUILD_SIM_ROBOT` that imports
    ``pvp.sim.robot`` or names ``SimRobot``."""
    out = []
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")) if (root / package).is_dir() else ():
            name = module_name(root, path)
            if part_of(name) == "pvp.sim" or name in MAY_BUILD_SIM_ROBOT:
                continue
            lines = {i.line for i in imports_of(root, path) if i.target == "pvp.sim.robot"}
            lines |= set(_names_sim_robot(ast.parse(path.read_text(), filename=str(path))))
            out += [f"{name} (line {line}) uses the simulated robot" for line in sorted(lines)]
    return out


def test_outside_pvp_sim_only_the_listed_modules_build_a_sim_robot() -> None:
    assert sim_robot_users(ROOT) == []


def test_every_module_allowed_a_sim_robot_exists_and_uses_one() -> None:
    for name in MAY_BUILD_SIM_ROBOT:
        path = ROOT.joinpath(*name.split(".")).with_suffix(".py")
        assert _names_sim_robot(ast.parse(path.read_text())), name


def test_a_module_driving_the_sim_robot_is_caught(tmp_path: Path) -> None:
    files = {
        "pvp/sim/robot.py": "class SimRobot: ...\n",
        "pvp/sim/world.py": "from pvp.sim.robot import SimRobot\n",
        "pvp/grasping/g.py": "from pvp.sim import robot\n",
        "teleop/t.py": "def f(world):\n    return world.robot\n",
        "workbench/w.py": '"""Not a SimRobot in sight, only in words."""\n',
    }
    assert sim_robot_users(_tree(tmp_path, files)) == [
        "pvp.grasping.g (line 1) uses the simulated robot",
    ]
    (tmp_path / "teleop/t.py").write_text("import pvp.sim.robot as r\n\n\nX = r.SimRobot\n")
    assert sim_robot_users(tmp_path) == [
        "pvp.grasping.g (line 1) uses the simulated robot",
        "teleop.t (line 1) uses the simulated robot",
        "teleop.t (line 4) uses the simulated robot",
    ]


def _module_graph(root: Path) -> dict[str, set[str]]:
    """Each module's module-level imports of other modules in its own part."""
    graph: dict[str, set[str]] = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")) if (root / package).is_dir() else ():
            name = module_name(root, path)
            graph[name] = {
                imp.target
                for imp in imports_of(root, path)
                if not imp.lazy
                and imp.target != name
                and part_of(imp.target) == part_of(name)
                and not name.startswith(imp.target + ".")  # a module's own package
            }
    return graph


def import_cycles(root: Path) -> list[list[str]]:
    """Every cycle of module-level imports inside a part, each once, as a path of modules."""
    graph, cycles, seen = _module_graph(root), [], set()
    for start in sorted(graph):
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph.get(node, ())):
                if nxt == start:
                    key = frozenset(path)
                    if key not in seen:
                        seen.add(key)
                        cycles.append([*path, start])
                elif nxt not in path and nxt > start:
                    stack.append((nxt, [*path, nxt]))
    return cycles


def test_no_part_imports_itself_in_a_circle() -> None:
    assert import_cycles(ROOT) == []


def test_every_pvp_part_has_a_rank() -> None:
    parts = {
        module_name(ROOT, p) if p.suffix == ".py" else f"pvp.{p.name}"
        for p in (ROOT / "pvp").iterdir()
        if (p.suffix == ".py" and p.name != "__init__.py") or (p / "__init__.py").is_file()
    }
    assert parts - set(PVP_RANK) == set()


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    """A synthetic source tree: every package with an ``__init__.py``, and ``files``."""
    parts = ("pvp", "pvp/sim", "pvp/grasping", "pvp/policy", *PACKAGES[1:])
    for package in (*parts, "workbench/cli", "workbench/tui"):
        (tmp_path / package).mkdir(parents=True, exist_ok=True)
        (tmp_path / package / "__init__.py").write_text("")
    for rel, text in files.items():
        (tmp_path / rel).write_text(text)
    return tmp_path


@pytest.mark.parametrize(
    ("files", "message"),
    [
        (
            {"pvp/grasping/g.py": "X = 1\n", "pvp/sim/s.py": "from pvp.grasping.g import X\n"},
            "pvp.sim.s (line 1) imports pvp.grasping.g: pvp.grasping (rank 5) is not below",
        ),
        (
            {
                "pvp/grasping/g.py": "X = 1\n",
                "pvp/sim/s.py": "def lazy():\n    from ..grasping import g\n",
            },
            "pvp.sim.s (line 2) imports pvp.grasping.g",
        ),
        (
            {"pvp/sim/s.py": "X = 1\n", "pvp/policy/p.py": "import pvp.sim.s\n"},
            "pvp.policy.p (line 1) imports pvp.sim.s: the policy may import only",
        ),
        (
            {"pvp/world.py": "X = 1\n", "pvp/grasping/g.py": "from pvp import world\n"},
            "pvp.grasping.g (line 1) imports pvp.world",
        ),
        (
            {"pvp/se3.py": "from pvp.sim import robot\n", "pvp/sim/robot.py": ""},
            "pvp.se3 (line 1) imports pvp.sim.robot",
        ),
        ({"pvp/sim/s.py": "import teleop\n"}, "pvp.sim.s (line 1) imports teleop: pvp may not"),
        (
            {"teleop/t.py": "from workbench import cli\n"},
            "teleop.t (line 1) imports workbench.cli: teleop may not import workbench",
        ),
        (
            {"analysis/a.py": "import workbench.x\n"},
            "analysis may not import workbench",
        ),
        ({"pvp/newpart.py": "from pvp import se3\n"}, "give pvp.newpart a rank"),
        (
            {"pvp/sim/s.py": "import importlib\nM = importlib.import_module('teleop.t')\n"},
            "pvp.sim.s (line 2) imports teleop.t: pvp may not import teleop",
        ),
        (
            {"pvp/sim/s.py": "def f():\n    return __import__('pvp.grasping')\n"},
            "pvp.sim.s (line 2) imports pvp.grasping",
        ),
        (
            {"workbench/tui/app.py": "from workbench.cli.teach import run\n"},
            "workbench.tui may not import workbench.cli",
        ),
        (
            {"workbench/output.py": "def f():\n    from workbench.tui import app\n"},
            "workbench may not import workbench.tui",
        ),
    ],
)
def test_an_upward_import_is_caught(tmp_path: Path, files: dict[str, str], message: str) -> None:
    found = layer_violations(_tree(tmp_path, files))
    assert len(found) == 1 and message in found[0], found


def test_a_cycle_inside_a_part_is_caught_and_a_lazy_import_breaks_it(tmp_path: Path) -> None:
    files = {
        "pvp/sim/scene.py": "from pvp.sim import robot\n",
        "pvp/sim/robot.py": "from pvp.sim.scene import Scene\n",
        "teleop/a.py": "import teleop.b\n",
        "teleop/b.py": "import teleop.c\n",
        "teleop/c.py": "from teleop import a\n",
    }
    assert import_cycles(_tree(tmp_path, files)) == [
        ["pvp.sim.robot", "pvp.sim.scene", "pvp.sim.robot"],
        ["teleop.a", "teleop.b", "teleop.c", "teleop.a"],
    ]
    (tmp_path / "pvp/sim/robot.py").write_text("def f():\n    from pvp.sim.scene import S\n")
    assert import_cycles(tmp_path) == [["teleop.a", "teleop.b", "teleop.c", "teleop.a"]]


def test_downward_imports_pass(tmp_path: Path) -> None:
    files = {
        "pvp/se3.py": "",
        "pvp/dataset.py": "",
        "pvp/sim/s.py": "from pvp import se3\nimport numpy\n",
        "pvp/grasping/g.py": "from pvp.sim.s import X\nfrom . import h\n",
        "pvp/grasping/h.py": "",
        "pvp/policy/p.py": "from pvp.dataset import Episode\nfrom pvp.se3 import invert\n",
        "teleop/t.py": "from pvp.grasping import g\n",
        "workbench/w.py": "import teleop.t\nimport analysis\n",
        "workbench/cli/c.py": "from workbench.tui import app\nfrom workbench import w\n",
        "workbench/tui/app.py": "from workbench.w import X\n",
    }
    assert layer_violations(_tree(tmp_path, files)) == []
