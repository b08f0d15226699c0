"""Flows only orchestrate: no flow body talks to MLflow itself, and every task that does retries.

Read from the source (``ast``): from each ``@flow`` function, the code it runs outside tasks is its
own body and the plain functions of ``flows/`` it calls (followed through imports between the flow
modules); none of it may reach the tracking server (a ``Tracker``, ``.tracker()``, the MLflow
logger ``_logger``, or a ``Tracker`` method). A ``@task`` whose code does must declare retries on
transient errors (``retries=`` and ``retry_condition_fn=retry_transient``).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MLFLOW_CALLS = frozenset(
    {
        "tracker",
        "Tracker",
        "_logger",
        "start_run",
        "end_run",
        "log_dataset",
        "log_artifact",
        "log_metrics",
        "set_tags",
        "run_url",
        "champion",
        "download_forecaster",
    }
)
"""Names whose call reaches the tracking server (``pincode.registry.tracking``)."""


def _decorator(fn: ast.FunctionDef) -> str | None:
    for dec in fn.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        if isinstance(target, ast.Name) and target.id in ("flow", "task"):
            return target.id
    return None


def _functions() -> dict[tuple[str, str], ast.FunctionDef]:
    out = {}
    for path in sorted((ROOT / "flows").glob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef):
                out[(path.stem, node.name)] = node
    return out


def _imports() -> dict[str, dict[str, tuple[str, str]]]:
    """module -> local name -> (flows module, name), for ``from flows.X import name`` anywhere in it."""
    out: dict[str, dict[str, tuple[str, str]]] = {}
    for path in sorted((ROOT / "flows").glob("*.py")):
        names = out.setdefault(path.stem, {})
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("flows."):
                for alias in node.names:
                    names[alias.asname or alias.name] = (node.module.split(".", 1)[1], alias.name)
    return out


def _called(fn: ast.FunctionDef) -> list[tuple[str, bool]]:
    """``(name, is_attribute)`` of each call in ``fn``: ``f()`` is ``("f", False)``, ``x.f()`` ``("f", True)``."""
    names = []
    for node in ast.walk(fn):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            names.append((node.func.id, False))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            names.append((node.func.attr, True))
    return names


def _reaches_mlflow(module: str, fn: ast.FunctionDef, functions, imports, seen=()) -> list[str]:
    """The MLflow calls of ``fn`` and of the plain (not task, not flow) flow functions it calls."""
    found = []
    for name, attribute in _called(fn):
        target = None if attribute else (module, name) if (module, name) in functions else imports[module].get(name)
        if target in functions:
            if _decorator(functions[target]) is None and target not in seen:
                found += _reaches_mlflow(target[0], functions[target], functions, imports, (*seen, target))
        elif name in MLFLOW_CALLS:
            found.append(f"{module}.{fn.name}: {name}()")
    return found


def test_no_flow_body_calls_mlflow_outside_a_task():
    functions, imports = _functions(), _imports()
    flows = [(m, fn) for (m, _), fn in functions.items() if _decorator(fn) == "flow"]
    assert len(flows) >= 5  # ingest-month, build-dataset, train-forecaster, evaluate-and-register, monthly-retrain
    outside = [call for m, fn in flows for call in _reaches_mlflow(m, fn, functions, imports)]
    assert outside == [], "MLflow called in a flow body, outside any task (no retries apply): " + ", ".join(outside)


def _task_options(module: str, dec: ast.Call) -> dict[str, ast.expr]:
    """The keywords of a ``@task(...)`` decorator, ``**OPTIONS`` of a module-level ``OPTIONS = dict(...)`` merged in."""
    options = {}
    tree = ast.parse((ROOT / "flows" / f"{module}.py").read_text())
    shared = {
        t.id: node.value
        for node in tree.body
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and isinstance(node.value, ast.Call)
        for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
        if isinstance(t, ast.Name)
    }
    for k in dec.keywords:
        if k.arg is None and isinstance(k.value, ast.Name) and k.value.id in shared:
            options.update({s.arg: s.value for s in shared[k.value.id].keywords if s.arg})
        elif k.arg:
            options[k.arg] = k.value
    return options


def test_every_task_that_talks_to_mlflow_retries_transient_errors():
    functions, imports = _functions(), _imports()
    tasks = [(m, fn) for (m, _), fn in functions.items() if _decorator(fn) == "task"]
    talking = [(m, fn) for m, fn in tasks if _reaches_mlflow(m, fn, functions, imports)]
    assert len(talking) >= 8, [fn.name for _, fn in talking]
    for module, fn in talking:
        (dec,) = [d for d in fn.decorator_list if isinstance(d, ast.Call)]
        options = _task_options(module, dec)
        assert "retries" in options and ast.literal_eval(options["retries"]) >= 1, f"{module}.{fn.name}"
        assert ast.unparse(options.get("retry_condition_fn", ast.Constant(None))) == "retry_transient", fn.name
