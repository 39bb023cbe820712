"""The house's layering (README "How the parts fit"), read from every import in the source,
those inside functions included: the pure libraries import nothing of activenav, the simulator
and task know no agent, the agent loop knows neither learning nor the app, learning not the app,
and only app/ prints, draws progress bars (tqdm) or talks to rerun."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BASE = ("activenav.errors", "activenav.io", "activenav.heap", "activenav.registry", "activenav.ray_cluster")
AGENT_LOOP = ("activenav.camera", "activenav.agent", "activenav.episode_loop", "activenav.navigation",
              "activenav.ground_truth", "activenav.suite", "activenav.env", "activenav.robot", "activenav.endtoend",
              "activenav.recurrent")
FORBIDDEN = {  # module prefix -> project modules it must not import
    "mapping": ("activenav",),
    "planners": ("activenav",),
    **{base: ("mapping", "planners", "activenav.sim", "activenav.task", *AGENT_LOOP, "activenav.learn", "activenav.app")
       for base in BASE},
    "activenav.sim": (*AGENT_LOOP, "activenav.learn", "activenav.app"),
    "activenav.task": (*AGENT_LOOP, "activenav.learn", "activenav.app"),
    **{loop: ("activenav.learn", "activenav.app") for loop in AGENT_LOOP},
    "activenav.learn": ("activenav.app",),
}


def _modules():
    for package in ("activenav", "mapping", "planners"):
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            yield ".".join(parts[:-1] if parts[-1] == "__init__" else parts), path


def _imports(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


MODULES = dict(_modules())


def test_the_scan_sees_the_house():
    assert {"activenav.agent", "activenav.app.cli", "activenav.learn.ppo", "mapping.mapper", "planners.fbe"} <= set(MODULES)
    assert "activenav.learn.ppo" in _imports(ast.parse(MODULES["activenav.app.train"].read_text()))


def _violations(module: str, source: str) -> list[str]:
    tree = ast.parse(source)
    imported = _imports(tree)
    rules = [b for prefix, banned in FORBIDDEN.items() if _within(module, prefix) for b in banned]
    bad = [f"imports {name}" for name in sorted(imported) if any(_within(name, b) for b in rules)]
    if not _within(module, "activenav.app"):
        bad += [f"imports {name}" for name in sorted(imported) if _within(name, "rerun") or _within(name, "tqdm")]
        bad += [f"prints at line {node.lineno}" for node in ast.walk(tree) if isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name) and node.func.id == "print"]
    return bad


def test_the_checker_catches_an_upward_import_a_print_and_rerun():
    lazy_up = "def f():\n    from activenav.app.cli import main\n"
    assert _violations("activenav.learn.ppo", lazy_up) == ["imports activenav.app.cli", "imports activenav.app.cli.main"]
    assert _violations("activenav.app.train", lazy_up) == []
    assert _violations("planners.fbe", "from activenav import errors\n") == ["imports activenav", "imports activenav.errors"]
    assert _violations("activenav.sim.world", "import activenav.agent\nprint(1)\n") == [
        "imports activenav.agent", "prints at line 2"]
    assert _violations("activenav.camera.base", "import rerun as rr\n") == ["imports rerun"]
    assert _violations("activenav.learn.occant_train", "from tqdm import tqdm\n") == ["imports tqdm", "imports tqdm.tqdm"]


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_run_down_the_house(module):
    assert not _violations(module, MODULES[module].read_text()), module
