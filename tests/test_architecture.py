"""The folder tree is the architecture: agents ← world ← launch, with no cycles.

Read from the source (every ``import``, lazy ones inside functions included), so a
shortcut against the layering fails here before a reader meets it.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {"agents": "bcsr.agents", "world": "bcsr.world", "launch": "bcsr.launch"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    name = ".".join((PACKAGES[parts[0]], *parts[1:]))
    return name.removesuffix(".__init__")


def imports() -> dict[str, set[str]]:
    """Each bcsr module and the bcsr modules it imports."""
    graph: dict[str, set[str]] = {}
    for folder in PACKAGES:
        for path in (ROOT / folder).rglob("*.py"):
            found = set()
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and node.module:
                    targets = [node.module] + [
                        f"{node.module}.{alias.name}" for alias in node.names
                    ]
                elif isinstance(node, ast.Import):
                    targets = [alias.name for alias in node.names]
                else:
                    continue
                found |= {t for t in targets if t.startswith("bcsr.")}
            graph[module_name(path)] = found
    # Keep only edges to modules (a "from package import name" may name a function).
    return {
        m: {t for t in targets if t in graph and t != m} for m, targets in graph.items()
    }


def test_layers_point_one_way():
    for module, targets in imports().items():
        for target in targets:
            if module.startswith("bcsr.agents"):
                assert target.startswith("bcsr.agents"), (module, target)
            if module.startswith("bcsr.world"):
                assert not target.startswith("bcsr.launch"), (module, target)


def test_the_physics_knows_no_task_runtime_or_env():
    for module, targets in imports().items():
        if module.startswith("bcsr.world.physics"):
            for target in targets:
                assert target.startswith(("bcsr.agents", "bcsr.world.physics")), (
                    module,
                    target,
                )


def test_no_import_cycles():
    graph = imports()
    # A package's __init__ importing its own modules is how packages re-export.
    edges = {
        module: {t for t in targets if not module.startswith(t + ".")}
        for module, targets in graph.items()
    }
    state: dict[str, str] = {}
    stack: list[str] = []

    def visit(module: str) -> None:
        state[module] = "open"
        stack.append(module)
        for target in sorted(edges[module]):
            if state.get(target) == "open":
                cycle = stack[stack.index(target) :] + [target]
                raise AssertionError(" → ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[module] = "done"

    for module in sorted(edges):
        if module not in state:
            visit(module)
