"""The package's import graph: no cycles among ``areapo_torchrl`` modules (function-level imports included) and the
layering below (lower layers never import higher ones); a missing dependency of the evaluation is an import error
that names it, not a quiet change of evaluator."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
PACKAGE = PROJECT_ROOT / "areapo_torchrl"

#: subpackage / module → the subpackages it must never import (the layering: robots, kinematics, point_pid,
#: checkpoint, envs, transforms, modules, objectives at the bottom; evaluation above them; training above evaluation;
#: export on top)
FORBIDDEN = {
    "robots": {"envs", "transforms", "modules", "objectives", "evaluation", "training", "export", "checkpoint"},
    "kinematics": {"envs", "transforms", "modules", "objectives", "evaluation", "training", "export", "checkpoint"},
    "point_pid": {"envs", "transforms", "modules", "objectives", "evaluation", "training", "export", "checkpoint"},
    "checkpoint": {"envs", "transforms", "objectives", "evaluation", "training", "export"},
    "envs": {"objectives", "modules", "evaluation", "training", "export"},
    "transforms": {"objectives", "modules", "evaluation", "training", "export"},
    "modules": {"envs", "transforms", "objectives", "evaluation", "training", "export"},
    "objectives": {"envs", "transforms", "evaluation", "training", "export"},
    "evaluation": {"training", "export"},
    "training": {"export"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PROJECT_ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def import_graph() -> dict[str, set[str]]:
    """``module → the areapo_torchrl modules it imports`` (any import statement in the file, at any depth)."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(module, path.name == "__init__.py", node)
                # `from pkg import sub` imports the submodule pkg.sub when there is one
                names = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            else:
                continue
            for name in names:
                while name and name not in files:  # `import a.b.c` of an attribute: its nearest module
                    name = name.rpartition(".")[0]
                if name.startswith("areapo_torchrl") and name != module:
                    targets.add(name)
        graph[module] = targets
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (a package importing its own submodules is not one), or None."""
    edges = {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in graph.items()}
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for target in sorted(edges.get(node, ())):
            if state.get(target) == 1:
                return [*stack[stack.index(target) :], target]
            if target not in state and (found := visit(target)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_the_parser_sees_module_level_function_level_and_relative_imports():
    graph = import_graph()
    assert "areapo_torchrl.robots" in graph["areapo_torchrl.evaluation.lqr"]
    assert "areapo_torchrl.evaluation.evaluation_log" in graph["areapo_torchrl.evaluation.plots"]
    # a function-level import: load_controller builds the LQR baseline lazily
    assert "areapo_torchrl.evaluation.lqr" in graph["areapo_torchrl.evaluation.controllers"]
    # evaluate(backend="ray") imports the sharded backend in the function; the shards run the local engine
    assert "areapo_torchrl.evaluation.sharding" in graph["areapo_torchrl.evaluation.evaluator"]
    assert "areapo_torchrl.evaluation.trials" in graph["areapo_torchrl.evaluation.sharding"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"a.b"}, "a.b": {"c"}, "c": set()}) is None


def test_no_import_cycles_among_package_modules():
    cycle = _cycle(import_graph())
    assert cycle is None, "import cycle: " + " → ".join(cycle)


def test_lower_layers_never_import_higher_ones():
    upward = [
        f"{module} imports {target}"
        for module, targets in import_graph().items()
        for target in targets
        if _part(target) in FORBIDDEN.get(_part(module), set())
    ]
    assert not upward, "upward imports:\n  " + "\n  ".join(sorted(upward))


def test_the_transforms_import_first_in_a_fresh_interpreter():
    # the graph above has no cycle of modules, but importing a submodule runs its package's __init__ first:
    # areapo_torchrl.transforms → envs.dynamics → envs/__init__ → the training factory → transforms (half-loaded)
    code = "import areapo_torchrl.transforms; from areapo_torchrl.envs import make_training_env"
    proc = subprocess.run([sys.executable, "-c", code], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


@pytest.mark.parametrize("missing", ["scipy"])
def test_a_missing_evaluation_dependency_is_an_error_that_names_it(missing):
    code = f"import sys; sys.modules[{missing!r}] = None; import areapo_torchrl.training.loop"
    proc = subprocess.run([sys.executable, "-c", code], cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr and f"'{missing}'" in proc.stderr


def test_the_evaluate_function_is_not_shadowed_by_a_submodule_of_its_name():
    import areapo_torchrl.evaluation as evaluation
    from areapo_torchrl.evaluation import evaluator, trials

    assert evaluation.evaluate is evaluator.evaluate and callable(evaluation.evaluate)
    assert not (PACKAGE / "evaluation" / "evaluate.py").exists()
    assert evaluation.EvaluationResult is trials.EvaluationResult
