"""The house as docs/architecture.md draws it: every import of the package runs down a floor
(or stays in its room), and no module imports itself back through others."""

import ast
from pathlib import Path

import rcmac

ROOT = Path(rcmac.__file__).parent
#: room -> floor; a module may import its own room and any room on a lower floor
FLOORS = {
    "envs": 1, "modules": 1, "profiling": 1, "checkpoint": 1, "resources": 1,
    "objectives": 2, "policies": 2,
    "algorithms": 3,
    "evaluation": 4,
    "training": 5, "report": 5, "demo": 5, "export": 5,
    "cli": 6, "tournament": 6,
    "train": 7, "api": 7, "campaign": 7,
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path) -> set[str]:
    """Every ``rcmac`` module that ``name`` imports, at the top or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return {m for m in found if m.split(".")[0] == "rcmac"}


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_room_has_a_floor():
    rooms = {_room(m) for m in _modules()} - {None}
    assert rooms <= set(FLOORS), f"rooms without a floor: {sorted(rooms - set(FLOORS))}"


def test_imports_run_down_the_floors():
    modules = _modules()
    upward = []
    for name, path in modules.items():
        room = _room(name)
        if room is None:
            continue
        for target in _imports(name, path):
            if target not in modules:  # ``from rcmac.x import Name``: Name is not a module
                continue
            other = _room(target)
            if other is None or other == room:
                continue
            if FLOORS[other] >= FLOORS[room]:
                upward.append(f"{name} -> {target}")
    assert not upward, "imports that do not run down a floor:\n" + "\n".join(sorted(upward))


def test_no_import_circle():
    modules = _modules()
    graph = {n: {t for t in _imports(n, p) if t in modules and t != n}
             for n, p in modules.items()}
    # a package imports its own submodules to re-export them: that is not a way back
    for n in graph:
        graph[n] = {t for t in graph[n] if not t.startswith(n + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for t in sorted(graph[n]):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import circle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
