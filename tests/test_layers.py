"""The package's rooms (ARCHITECTURE.md): every import points down, and no module circles."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "robolab"

LAYERS = {
    "errors": 0,
    "core": 1,
    "arm": 2,
    "inputs": 3,
    "lessons": 4,
    "classroom": 4,
    "app": 5,
    "tools": 6,
    "cli": 7,
    "__main__": 7,
}
"""Floor of each top-level module or package of src/robolab (higher floors import lower)."""


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path) -> set[str]:
    """robolab modules ``path`` imports (module level, in functions, under TYPE_CHECKING)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("robolab")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("robolab"):
                continue
            out.add(mod)
            for a in node.names:  # "from . import format" names a module
                if (SRC.parent / (mod.replace(".", "/") + "/" + a.name + ".py")).exists():
                    out.add(f"{mod}.{a.name}")
    out.discard(name)
    return out


def floor(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports(p) for p in SRC.rglob("*.py")}


def test_every_import_points_down_or_sideways() -> None:
    """No module imports one on a higher floor (the studio never reaches into tools, etc.)."""
    up = []
    for mod, deps in graph().items():
        f = floor(mod)
        if f is None:  # the package's face re-exports from below
            continue
        for d in deps:
            g = floor(d)
            if g is not None and g > f:
                up.append(f"{mod} -> {d}")
    assert up == []


def test_no_import_circles() -> None:
    """The module graph (lazy imports included) has no cycle."""
    g = graph()
    known = set(g)

    def resolve(d: str) -> str | None:
        while d and d not in known:
            d = d.rsplit(".", 1)[0] if "." in d else ""
        return d or None

    edges = {m: {r for d in deps if (r := resolve(d)) and r != m} for m, deps in g.items()}
    # A package's __init__ re-exporting its modules is not a circle with them.
    for m in edges:
        edges[m] = {d for d in edges[m] if not m.startswith(d + ".")}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(edges.get(m, ())):
            if state.get(d) == 1:
                cycles.append([*stack[stack.index(d) :], d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [])
    assert cycles == []
