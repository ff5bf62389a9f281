"""The one direction of imports (docs/design.md, "Packages"), checked on the source itself.

Every ``import`` statement of every module is read with :mod:`ast`, those inside functions
included, so a lazy import cannot hide an arrow.

- ``executive/`` imports nothing from ``plugins/`` or ``experiments/``;
- a plugin imports ``executive`` and its own family's shared modules, never another plugin
  (another family, or another plugin package of its family);
- ``plugins/`` never imports ``experiments/``;
- nothing imports ``executive.cli`` (the command line only imports);
- no import cycle between modules;
- a module over 500 lines says in its docstring why it is one module.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TOP = ("executive", "plugins", "experiments")
LONG_MODULE = 500


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    found = {}
    for top in TOP:
        for path in (REPO / top).rglob("*.py"):
            if "assets" not in path.parts:
                found[_module_name(path)] = path
    return found


MODULES = _modules()


def _runtime_nodes(tree: ast.AST):
    """Every node except those under ``if TYPE_CHECKING:`` (annotations only, never imported)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and getattr(child.test, "id", getattr(child.test, "attr", None)) == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _imports(name: str, path: Path) -> set[str]:
    """The project modules ``name`` imports (``from a import b`` counts ``a.b`` where that is a module)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = [module] + [f"{module}.{alias.name}" for alias in node.names]
        else:
            continue
        for target in targets:
            if target.split(".")[0] not in TOP:
                continue
            # the longest prefix that is a module of ours
            parts = target.split(".")
            while parts and ".".join(parts) not in MODULES:
                parts.pop()
            if parts and ".".join(parts) != name:
                out.add(".".join(parts))
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _plugin_unit(module: str) -> tuple[str, str | None]:
    """``plugins.<family>.<package>...`` -> (family, package); a family's shared module -> (family, None)."""
    parts = module.split(".")
    family = parts[1] if len(parts) > 1 else ""
    package = None
    if len(parts) > 2 and (REPO / "plugins" / family / parts[2]).is_dir():
        package = parts[2]
    return family, package


def test_the_walk_sees_the_packages():
    # a walker that found nothing would pass everything below
    assert len(MODULES) > 100
    assert "plugins.planners.hsrn_pomdp" in MODULES and "experiments.planner_table" in MODULES
    assert "plugins.planners.principle" in GRAPH["plugins.planners.traversal"]


def test_executive_imports_no_plugin_and_no_experiment():
    wrong = [f"{m} -> {t}" for m, targets in GRAPH.items() if m.startswith("executive")
             for t in targets if not t.startswith("executive")]
    assert wrong == []


def test_no_plugin_imports_another_plugin_or_an_experiment():
    wrong = []
    for module, targets in GRAPH.items():
        if not module.startswith("plugins."):
            continue
        family, package = _plugin_unit(module)
        for target in targets:
            if target.startswith("experiments"):
                wrong.append(f"{module} -> {target}")
            elif target.startswith("plugins."):
                other_family, other_package = _plugin_unit(target)
                if other_family != family or (other_package is not None and other_package != package):
                    wrong.append(f"{module} -> {target}")
    assert wrong == []


def test_a_family_shared_module_imports_no_plugin_of_its_family():
    # plugins/planners/principle.py serves every planner; it must not depend on one of them
    wrong = [f"{m} -> {t}" for m, targets in GRAPH.items() if m.startswith("plugins.") and _plugin_unit(m)[1] is None
             for t in targets if t.startswith("plugins.") and _plugin_unit(t)[1] is not None]
    assert wrong == []


def test_nothing_imports_the_command_line():
    assert [m for m, targets in GRAPH.items() if "executive.cli" in targets] == []


def test_no_import_cycle():
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(module: str, stack: list[str]) -> None:
        state[module] = 1
        stack.append(module)
        for target in sorted(GRAPH.get(module, ())):
            # a package's __init__ re-exporting its own submodules is no cycle of meaning
            if target.startswith(module + ".") or module.startswith(target + "."):
                continue
            if state.get(target) == 1:
                cycles.append(stack[stack.index(target):] + [target])
            elif state.get(target) is None:
                visit(target, stack)
        stack.pop()
        state[module] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module, [])
    assert cycles == []


def test_a_long_module_says_why_it_is_one_module():
    silent = []
    for module, path in sorted(MODULES.items()):
        source = path.read_text()
        if source.count("\n") > LONG_MODULE and "one module" not in (ast.get_docstring(ast.parse(source)) or "").lower():
            silent.append(f"{path.relative_to(REPO)} ({source.count(chr(10))} lines)")
    assert silent == []
