"""The byogg import graph, read with ``ast`` from src/byogg: no cycles, no byogg imports inside functions.

(a) No import cycle among byogg modules at module level; every import outside a function counts
    (``if TYPE_CHECKING:`` blocks included).
(b) No ``import byogg...`` inside a function, unless the imported module imports an optional heavy extra
    (torch, timm, transformers, onnx, mujoco, trimesh) at its own top level: a lazy import is allowed only
    where it keeps such an extra out of a light import.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import tomllib

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = frozenset({"torch", "timm", "transformers", "onnx", "mujoco", "trimesh"})


@dataclass(frozen=True)
class Import:
    """One import statement's target in a module."""

    target: str  # the imported module (a byogg module, or the top-level name of another package)
    line: int
    in_function: bool


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((SRC / "byogg").rglob("*.py"))}


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module name of ``from X import ...`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, path: Path, modules: dict[str, Path]) -> list[Import]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out: list[Import] = []
    is_package = path.name == "__init__.py"

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                out.extend(Import(a.name, child.lineno, in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = _resolve(module, is_package, child)
                for a in child.names:
                    sub = f"{base}.{a.name}"
                    out.append(Import(sub if sub in modules else base, child.lineno, in_function))
            visit(child, inner)

    visit(tree, False)
    return out


def _graph() -> tuple[dict[str, Path], dict[str, list[Import]]]:
    modules = _modules()
    return modules, {m: _imports(m, p, modules) for m, p in modules.items()}


def _is_byogg(name: str) -> bool:
    return name == "byogg" or name.startswith("byogg.")


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module, or a module importing itself (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in edges.get(v, ()):
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return found


def test_graph_sees_the_package():
    modules, imports = _graph()
    assert len(modules) > 100 and "byogg.pipeline" in modules and "byogg.run.config" in modules
    assert any(i.target == "byogg.pipeline" and not i.in_function for i in imports["byogg.run.config"])


def test_no_import_cycle_at_module_level():
    modules, imports = _graph()
    edges = {
        m: {i.target for i in imps if not i.in_function and i.target in modules and i.target != m}
        for m, imps in imports.items()
    }
    cycles = _cycles(edges)
    lines = []
    for comp in cycles:
        members = set(comp)
        inner = sorted(f"{a} -> {b}" for a in comp for b in edges[a] if b in members)
        lines.append(f"cycle of {len(comp)} modules: " + "; ".join(inner))
    assert not cycles, "import cycles among byogg modules:\n" + "\n".join(lines)


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_byogg_import_inside_a_function_unless_it_keeps_a_heavy_extra_lazy():
    modules, imports = _graph()
    heavy = {m for m, imps in imports.items() if any(not i.in_function and i.target.split(".")[0] in HEAVY for i in imps)}
    bad: dict[str, list[str]] = {}
    for m, imps in imports.items():
        for i in dict.fromkeys(imps):  # one entry per line and module
            if i.in_function and _is_byogg(i.target) and i.target not in heavy:
                bad.setdefault(str(modules[m].relative_to(SRC.parent)), []).append(f"{i.line}: {i.target}")
    n = sum(len(v) for v in bad.values())
    listing = "\n".join(f"  {f} ({len(v)}): {', '.join(v)}" for f, v in sorted(bad.items()))
    assert not bad, f"{n} byogg imports inside functions (of modules without a heavy extra at their top):\n{listing}"


# -- declared only where used ---------------------------------------------------------------------------

_IMPORT_NAME = {"rerun-sdk": "rerun", "eclipse-zenoh": "zenoh", "pyserial": "serial", "pillow": "PIL",
                "opencv-python": "cv2", "opencv-python-headless": "cv2", "tensorflow-cpu": "tensorflow"}


def _pyproject() -> dict:
    return tomllib.loads((SRC.parent / "pyproject.toml").read_text())


def _requirement_name(req: str) -> str:
    return re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0].strip()


def _required_packages() -> set[str]:
    """Top-level modules imported through ``require_package("module", extra)`` (the lazy import of an extra)."""
    found = set()
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Call)
                and getattr(node.func, "id", getattr(node.func, "attr", None)) == "require_package"
                and node.args
                and isinstance(node.args[0], ast.Constant)
                and isinstance(node.args[0].value, str)
            ):
                found.add(node.args[0].value.split(".")[0])
    return found


def test_every_extra_is_imported_by_byogg():
    """An extra (other than ``dev``) installs only packages that src/byogg imports."""
    _, imports = _graph()
    imported = {i.target.split(".")[0] for imps in imports.values() for i in imps} | _required_packages()
    unused = {}
    for extra, reqs in _pyproject()["project"]["optional-dependencies"].items():
        if extra == "dev":
            continue
        for req in reqs:
            name = _requirement_name(req)
            if name.startswith("byogg"):
                continue
            if _IMPORT_NAME.get(name, name.replace("-", "_")) not in imported:
                unused.setdefault(extra, []).append(name)
    assert not unused, f"extras with packages that src/byogg never imports: {unused}"


def test_every_pytest_marker_is_used():
    markers = [m.split(":")[0].strip() for m in _pyproject()["tool"]["pytest"]["ini_options"]["markers"]]
    text = "\n".join(p.read_text() for p in (SRC.parent / "tests").rglob("*.py"))
    unused = [m for m in markers if f"mark.{m}" not in text]
    assert not unused, f"pytest markers declared in pyproject.toml and used by no test: {unused}"
