"""The import layers of ``pincode/`` and ``flows/``, read from the source with ``ast`` (nothing is imported).

Each module's imports are collected with their line, whether they run at import time (module level,
class bodies included) or only when a function is called, and without ``if TYPE_CHECKING:`` blocks
(annotations only). The rules (STYLE.md, issue #18):

- ``pincode/`` never imports Prefect, not even inside a function;
- ``pincode.registry.tracking`` (the MLflow client) never reaches ``pincode.forecast`` at import time;
- the import-time graph of ``pincode`` has no cycle;
- a module imports only from its own layer of :data:`LAYERS` or a lower one.
"""

from __future__ import annotations

import ast
import functools
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pincode", "flows")

LAYERS: tuple[tuple[str, ...], ...] = (
    # foundation: the vocabulary (channels, angles, stats, the unicycle integrator), config, errors, atomic writes
    ("pincode", "pincode.core"),
    # sources: the simulator, the lake
    ("pincode.sim", "pincode.lake"),
    # data: 1 Hz series, windows, datasets, plans read into known-at-t0 references, spatial groups
    ("pincode.data",),
    # models: autoencoder, latent CDE, history encoder, losses
    ("pincode.model",),
    # baselines: analytic and learned forecasters
    ("pincode.baselines",),
    # the MLflow client and the ADE gate (below everything that loads or judges a model)
    ("pincode.registry",),
    # training: the one loop, the stages, the learned baselines' training
    ("pincode.train",),
    # scoring: metrics, evaluation, intervals, models loaded for it
    ("pincode.eval",),
    # the Forecaster facade, the served pyfunc, the live and 100-robot forecasts
    ("pincode.forecast",),
    # reports: Table III, plots, docs/results.md
    ("pincode.report",),
    # products: the retrain's evaluate/register/gate/alerts; benchmarks
    ("pincode.retrain", "pincode.bench"),
    # the one composition point: a profile read into every section's config
    ("pincode.settings",),
    ("pincode.cli", "pincode.__main__"),
    ("flows",),
)
"""Layers, lowest first: each entry lists module prefixes (a package stands for all its modules; the
longest prefix that matches a module places it)."""

EXCEPTIONS: dict[tuple[str, str], str] = {}
"""(importing module, imported module) -> why this upward import stays; empty is the goal."""


@dataclass(frozen=True)
class Import:
    """One import of a pincode/flows module (or of Prefect) found in a file."""

    importer: str
    imported: str
    file: str
    line: int
    at_import: bool
    """True when it runs at import time (not inside a function)."""

    def where(self) -> str:
        return f"{self.file}:{self.line}: {self.importer} imports {self.imported}"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found[_module_name(path)] = path
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The known module ``name`` is, or the nearest known package above it (None: not ours)."""
    while name:
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports_of(module: str, source: str, file: str, modules: dict[str, Path]) -> list[Import]:
    """The imports in ``source`` (the text of ``file``, module ``module``) of known modules and of Prefect."""
    tree = ast.parse(source, filename=file)
    package = module if file.endswith("__init__.py") else module.rpartition(".")[0]
    out: list[Import] = []

    def add(name: str, line: int, at_import: bool) -> None:
        target = name if name == "prefect" or name.startswith("prefect.") else _resolve(name, modules)
        found = Import(module, target, file, line, at_import) if target not in (None, module) else None
        if found is not None and found not in out:  # ``from a import b, c``: one import of ``a``
            out.append(found)

    def visit(node: ast.AST, at_import: bool) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child, at_import)
            return
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node.lineno, at_import)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:  # ``from pincode.forecast import service`` imports the submodule
                sub = f"{base}.{alias.name}"
                add(sub if sub in modules else base, node.lineno, at_import)
        inner = at_import and not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        for child in ast.iter_child_nodes(node):
            visit(child, inner)

    visit(tree, True)
    return out


@functools.cache
def _graph() -> tuple[Import, ...]:
    """Every import in ``pincode/`` and ``flows/`` (parsed once per test session)."""
    modules = _modules()
    return tuple(
        imp
        for name, path in modules.items()
        for imp in _imports_of(name, path.read_text(), str(path.relative_to(ROOT)), modules)
    )


def _layer(module: str) -> int:
    best, index = "", -1
    for i, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > len(best):
                best, index = prefix, i
    assert index >= 0, f"{module} is in no layer of LAYERS; add it to the layer it belongs to"
    return index


def _cycle(edges: dict[str, list[Import]]) -> list[Import] | None:
    """One cycle of the graph as the imports along it, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[Import] = []

    def walk(node: str) -> list[Import] | None:
        state[node] = 1
        for imp in edges.get(node, []):
            if state.get(imp.imported) == 1:
                start = next(i for i, p in enumerate(path + [imp]) if p.importer == imp.imported)
                return (path + [imp])[start:]
            if imp.imported not in state:
                path.append(imp)
                found = walk(imp.imported)
                if found:
                    return found
                path.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state:
            found = walk(node)
            if found:
                return found
    return None


def test_pincode_never_imports_prefect():
    bad = [imp.where() for imp in _graph() if imp.importer.startswith("pincode") and imp.imported.startswith("prefect")]
    assert not bad, "pincode/ must not import prefect (flows/ orchestrates):\n" + "\n".join(bad)


def test_tracking_does_not_reach_forecast_at_import():
    edges: dict[str, list[Import]] = {}
    for imp in _graph():
        if imp.at_import:
            edges.setdefault(imp.importer, []).append(imp)
    seen, stack = {"pincode.registry.tracking"}, [("pincode.registry.tracking", [])]
    while stack:
        node, via = stack.pop()
        for imp in edges.get(node, []):
            chain = via + [imp.where()]
            assert not imp.imported.startswith("pincode.forecast"), (
                "pincode.registry.tracking must not import pincode.forecast:\n" + "\n".join(chain)
            )
            if imp.imported not in seen:
                seen.add(imp.imported)
                stack.append((imp.imported, chain))


def test_tracking_does_not_import_forecast_anywhere():
    bad = [
        imp.where()
        for imp in _graph()
        if imp.importer == "pincode.registry.tracking" and imp.imported.startswith("pincode.forecast")
    ]
    assert not bad, (
        "pincode.registry.tracking is the MLflow client only; the served model is pincode.forecast.pyfunc:\n"
        + "\n".join(bad)
    )


def test_pincode_import_graph_has_no_cycle():
    edges: dict[str, list[Import]] = {}
    for imp in _graph():
        if imp.at_import and imp.importer.startswith("pincode") and imp.imported.startswith("pincode"):
            edges.setdefault(imp.importer, []).append(imp)
    cycle = _cycle(edges)
    assert cycle is None, "import cycle at import time:\n" + "\n".join(imp.where() for imp in cycle)


def test_pincode_import_graph_has_no_cycle_even_through_function_level_imports():
    """A function-level import is no excuse for a circle: the owner of a shared part sits below both users."""
    edges: dict[str, list[Import]] = {}
    for imp in _graph():
        if imp.importer.startswith("pincode") and imp.imported.startswith("pincode"):
            edges.setdefault(imp.importer, []).append(imp)
    cycle = _cycle(edges)
    assert cycle is None, "import cycle (function-level imports included):\n" + "\n".join(imp.where() for imp in cycle)


def test_modules_import_only_their_own_layer_or_below():
    bad = []
    for imp in _graph():
        if imp.imported.startswith("prefect") or (imp.importer, imp.imported) in EXCEPTIONS:
            continue
        if _layer(imp.imported) > _layer(imp.importer):
            bad.append(f"{imp.where()} (layer {_layer(imp.importer)} imports layer {_layer(imp.imported)})")
    assert not bad, (
        "imports from a higher layer (move the name down, or list it in EXCEPTIONS with a reason):\n" + "\n".join(bad)
    )


def test_the_graph_sees_lazy_imports_and_skips_type_checking():
    source = (
        "from typing import TYPE_CHECKING\nimport pincode.core.config\n"
        "if TYPE_CHECKING:\n    import pincode.core.errors\n"
        "class A:\n    from pincode.lake import read\n"
        "def f():\n    from pincode.core import atomic\n    import prefect\n"
    )
    modules = dict.fromkeys(
        (
            "pincode",
            "pincode.core.config",
            "pincode.core.errors",
            "pincode.core.atomic",
            "pincode.lake",
            "pincode.lake.read",
        ),
        ROOT,
    )
    found = [
        (imp.imported, imp.line, imp.at_import) for imp in _imports_of("pincode.x", source, "pincode/x.py", modules)
    ]
    assert found == [
        ("pincode.core.config", 2, True),
        ("pincode.lake.read", 6, True),
        ("pincode.core.atomic", 8, False),
        ("prefect", 9, False),
    ]


def test_a_cycle_is_reported_as_its_imports():
    edges = {
        "a": [Import("a", "b", "a.py", 3, True)],
        "b": [Import("b", "c", "b.py", 4, True)],
        "c": [Import("c", "a", "c.py", 5, True)],
        "d": [Import("d", "a", "d.py", 1, True)],
    }
    assert [imp.where() for imp in _cycle(edges)] == [
        "a.py:3: a imports b",
        "b.py:4: b imports c",
        "c.py:5: c imports a",
    ]
    assert _cycle({"a": [Import("a", "b", "a.py", 3, True)]}) is None
