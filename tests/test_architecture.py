"""The layout of docs/architecture.md, checked: the layers (import-linter's contracts in
pyproject.toml), no import cycle between modules, no private name imported from another
module, and no system named in code outside ``jaxbasin/systems/``."""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "jaxbasin"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(importer: str, node: ast.ImportFrom, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(modules: dict[str, Path], top_level_only: bool):
    """(importer, imported module, names) for every import of a jaxbasin module; with
    ``top_level_only`` the imports run at import time (module body, not functions)."""
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        nodes = tree.body if top_level_only else list(ast.walk(tree))
        if top_level_only:  # imports under module-level if/try run at import time too
            nodes = [n for top in tree.body for n in ast.walk(top)
                     if not isinstance(top, ast.FunctionDef | ast.ClassDef)]
        for node in nodes:
            if isinstance(node, ast.ImportFrom):
                target = _resolve(name, node, path.name == "__init__.py")
                if not target.startswith("jaxbasin"):
                    continue
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    yield name, (sub if sub in modules else target), alias.name
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("jaxbasin"):
                        yield name, alias.name, None


@pytest.mark.skipif(shutil.which("lint-imports") is None and not Path(
    sys.executable).with_name("lint-imports").exists(), reason="import-linter not installed")
def test_import_linter_contracts_hold():
    """pyproject.toml's contracts: the layers of docs/architecture.md (lazy imports too) and
    no dependency cycle between the packages of a layer."""
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    run = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]


def test_no_import_cycle_between_modules():
    """What a module imports when it is imported (its body, not its functions) never leads
    back to it."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for importer, imported, _ in _imports(modules, top_level_only=True):
        if imported in modules and imported != importer:
            graph[importer].add(imported)
    # A package's __init__ runs before its modules: importing a.b imports a.
    for m in modules:
        parent = m.rsplit(".", 1)[0]
        if parent in modules and parent != m:
            graph[m].add(parent)
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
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
                cycles.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    # a package importing its own modules in __init__ is not a cycle of concern
    real = [c for c in cycles if not all(m.startswith(min(c, key=len)) for m in c)]
    assert not real, f"import cycles: {real}"


def test_no_private_name_imported_from_another_module():
    modules = _modules()
    bad = [f"{importer} imports {name} from {imported}"
           for importer, imported, name in _imports(modules, top_level_only=False)
           if name and name.startswith("_") and not name.startswith("__")
           and imported != importer]
    assert not bad, bad


#: Words of the built-in systems' names that name a system wherever they appear; the
#: other words of those names (two, four, link, contact, surface, balance, ...) are
#: ordinary words of the framework too.
SYSTEM_WORDS = ("gridworld", "cubic", "compass", "walker", "walkers", "ball", "carts",
                "multilink", "toy", "bouncing")
#: Keyword arguments whose strings are prose for a person (help texts may give examples).
PROSE_KEYWORDS = ("help", "description", "epilog")


def _system_names() -> list[str]:
    from jaxbasin.problems import registry

    return registry.names()


def _code_strings_and_names(tree: ast.AST):
    """(line, text) of the identifiers and non-prose strings of a module: docstrings and
    help texts left out."""
    prose = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, ast.Module | ast.FunctionDef | ast.ClassDef) and body and \
                isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            prose.add(id(body[0].value))
        if isinstance(node, ast.keyword) and node.arg in PROSE_KEYWORDS:
            prose.update(id(n) for n in ast.walk(node.value))
    for node in ast.walk(tree):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                id(node) not in prose:
            yield line, node.value, "string"
        elif isinstance(node, ast.Name):
            yield line, node.id, "name"
        elif isinstance(node, ast.Attribute):
            yield line, node.attr, "name"
        elif isinstance(node, ast.FunctionDef | ast.ClassDef):
            yield line, node.name, "name"
        elif isinstance(node, ast.arg):
            yield line, node.arg, "name"
        elif isinstance(node, ast.alias):
            yield line, node.name, "name"
            if node.asname:
                yield line, node.asname, "name"
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield line, node.module, "module"


def _names_a_system(text: str, kind: str, names: list[str]) -> bool:
    if kind == "module":
        return text.startswith("jaxbasin.systems.")
    words = set(re.split(r"[^a-z0-9]+", re.sub(r"([a-z])([A-Z])", r"\1_\2", text).lower()))
    if words & set(SYSTEM_WORDS):
        return True
    if kind == "string":
        return any(re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])", text) for n in names)
    return False


def test_no_generic_module_names_a_system():
    """Outside ``jaxbasin/systems/`` no identifier, import or (non-prose) string names a
    system: every command, harness and engine reaches systems through the plans."""
    names = _system_names()
    bad = []
    for module, path in _modules().items():
        if module.startswith("jaxbasin.systems"):
            continue
        for line, text, kind in _code_strings_and_names(ast.parse(path.read_text())):
            if _names_a_system(text, kind, names):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {text[:70]!r}")
    assert not bad, "\n".join(bad)


def test_the_scan_finds_a_system_name():
    """The scan above can fail: a generic-looking module that dispatches on a system is
    caught (by string, by identifier and by import)."""
    code = ('from jaxbasin.systems.cubic.dynamics import CubicLinear\n'
            'def walker_field(x):\n    return x\n'
            'def pick(name):\n    return name == "two-carts"\n')
    found = [text for _, text, kind in _code_strings_and_names(ast.parse(code))
             if _names_a_system(text, kind, ["two-carts", "cubic"])]
    assert "jaxbasin.systems.cubic.dynamics" in found
    assert "walker_field" in found and "two-carts" in found and "CubicLinear" in found


def test_every_system_package_has_dynamics_and_problem():
    for pkg in sorted(p for p in (PACKAGE / "systems").iterdir()
                      if p.is_dir() and p.name != "__pycache__"):
        assert (pkg / "dynamics.py").is_file(), pkg
        assert (pkg / "problem.py").is_file(), pkg
