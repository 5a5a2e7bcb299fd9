"""The layers, as docs/architecture.md draws them: every import runs down, and no module imports itself
back through others.

Read from the source (ast), not by importing it: every ``import`` and ``from ... import`` of each
module, inside functions too, is checked against what its package may import; the module-level imports
among first-party modules must form no cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# What each package may import of the first-party ones (itself always). bench's own modules are
# imported by their bare names (the scripts put bench/ on sys.path).
MAY_IMPORT: dict[str, set[str]] = {
    "engine": set(),
    "jobs": {"engine"},
    "worker": {"jobs", "engine"},
    "service": {"jobs", "engine"},
    "cli": {"service", "worker", "jobs", "engine"},
    "bench": {"service", "jobs", "engine"},
    "scripts": {"engine"},
}
FIRST_PARTY = set(MAY_IMPORT)


def modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of the first-party packages under ``root``."""
    out = {}
    for pkg in FIRST_PARTY:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, top_level_only: bool) -> list[tuple[str, int]]:
    """(imported module, line) of each import in the file; relative imports resolved against ``name``."""
    tree = ast.parse(path.read_text(), str(path))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    if top_level_only:  # module-level ``if TYPE_CHECKING`` / try blocks hold imports too
        nodes = [
            n
            for top in tree.body
            for n in ast.walk(top)
            if not isinstance(top, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
        ]
    is_pkg = path.name == "__init__.py"
    out = []
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((mod, node.lineno))
            out += [(f"{mod}.{a.name}", node.lineno) for a in node.names]  # ``from pkg import module``
    return out


def package_of(module: str, bench_local: set[str]) -> str | None:
    top = module.split(".")[0]
    if top in FIRST_PARTY:
        return top
    return "bench" if top in bench_local else None


def violations(root: Path) -> list[str]:
    """Each import that runs up or sideways: 'file:line: pkg imports other (module)'."""
    mods = modules(root)
    bench_local = {p.stem for p in (root / "bench").glob("*.py")}
    out = []
    for name, path in mods.items():
        pkg = name.split(".")[0]
        for imported, line in _imports(name, path, top_level_only=False):
            other = package_of(imported, bench_local)
            if other is None or other == pkg or other in MAY_IMPORT[pkg]:
                continue
            out.append(f"{path.relative_to(root)}:{line}: {pkg} imports {other} ({imported})")
    return sorted(set(out))


def cycles(root: Path) -> list[list[str]]:
    """The cycles of the module-level import graph among first-party modules (strongly connected
    components of more than one module, or a module importing itself)."""
    mods = modules(root)
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps = set()
        for imported, _ in _imports(name, path, top_level_only=True):
            while imported and imported not in mods:
                imported = imported.rpartition(".")[0]
            if imported and imported != name and not name.startswith(imported + "."):
                deps.add(imported)  # a package's own __init__ is not a cycle of its submodules
        graph[name] = deps
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_every_import_runs_down_the_layers() -> None:
    assert violations(REPO) == []


def test_no_import_cycles() -> None:
    assert cycles(REPO) == []


def _tree(tmp: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for pkg in FIRST_PARTY:
        (tmp / pkg).mkdir(exist_ok=True)
    return tmp


@pytest.mark.parametrize(
    ("rel", "text", "wanted"),
    [
        ("engine/run.py", "def f():\n    from service.app import create_app\n", "engine imports service"),
        ("jobs/store.py", "import worker.tasks\n", "jobs imports worker"),
        ("worker/tasks.py", "from service import cases\n", "worker imports service"),
        ("service/app.py", "from worker.app import app\n", "service imports worker"),
        ("engine/spec.py", "from ..jobs import db\n", "engine imports jobs"),
    ],
)
def test_the_check_sees_an_import_that_runs_up(tmp_path: Path, rel: str, text: str, wanted: str) -> None:
    root = _tree(tmp_path, {rel: text, "engine/__init__.py": "", "jobs/__init__.py": ""})
    assert any(wanted in v for v in violations(root)), violations(root)


def test_the_check_sees_a_cycle(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "engine/__init__.py": "",
            "engine/a.py": "from engine.b import x\n",
            "engine/b.py": "from engine import c\nx = 1\n",
            "engine/c.py": "import engine.a\n",
            "engine/d.py": "def f():\n    import engine.a\n",  # inside a function: not a cycle
        },
    )
    assert cycles(root) == [["engine.a", "engine.b", "engine.c"]]
