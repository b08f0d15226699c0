"""The distribution works outside the checkout (issue 29): the wheel holds the library, its schemas, SQL and
profiles; the pipeline runs from it in a folder that is not the checkout; the logged MLflow model carries
the pincode code that serving needs; ``requirements.lock`` pins what pyproject.toml asks for.

The fast tests read the source and the lock. The slow one builds the wheel and runs it, see
:func:`wheel_env` for how its environments are made.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from importlib.resources import files
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TORCH = "2.13.0"


# ---- fast: the source and the lock -------------------------------------------------------------------
def _top_level_imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_the_library_imports_schemas_as_pincode_schemas_and_never_flows():
    """Pass: no module of pincode/ or schemas/ imports the top-level ``schemas`` or ``flows``, which the wheel
    does not install (schemas/ installs as ``pincode.schemas``; flows/ runs from the checkout)."""
    bad = [
        f"{p.relative_to(ROOT)} imports {name}"
        for folder in ("pincode", "schemas")
        for p in sorted((ROOT / folder).rglob("*.py"))
        for name in _top_level_imports(p) & {"schemas", "flows", "sql"}
    ]
    assert not bad, "import pincode.schemas.<module> (schemas/: relative imports) instead:\n" + "\n".join(bad)


def test_sql_and_schemas_resolve_through_the_package_names():
    """Pass: ``pincode.core.sqlfiles`` finds the statements through ``importlib.resources`` (package
    ``pincode._sql``), here the checkout's sql/ through the editable install's mapping, and
    ``pincode.schemas`` is the checkout's schemas/."""
    import pincode.schemas.poses
    from pincode.core.sqlfiles import SQL_DIR, load_sql

    assert SQL_DIR == Path(str(files("pincode._sql"))).resolve()
    assert sorted(p.name for p in SQL_DIR.glob("*.sql")) == sorted(p.name for p in (ROOT / "sql").glob("*.sql"))
    assert load_sql("views_poses") == (ROOT / "sql" / "views_poses.sql").read_text(encoding="utf-8")
    assert Path(pincode.schemas.poses.__file__).resolve() == ROOT / "schemas" / "poses.py"


def test_package_code_is_the_package_as_a_wheel_installs_it(tmp_path):
    """Pass: the code logged with every model (``package_code``) holds pincode with its schemas, SQL and
    profiles inside, and no byte code."""
    from pincode.forecast.pyfunc import package_code

    code = package_code(tmp_path)
    assert code == tmp_path / "pincode"
    for rel in ("__init__.py", "forecast/pyfunc.py", "schemas/poses.py", "_sql/views_poses.sql", "profiles/demo.toml"):
        assert (code / rel).is_file(), rel
    assert not list(code.rglob("__pycache__")) and not list(code.rglob("*.pyc"))


def _lock() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if line and not line.startswith(("#", " ")):
            name, _, version = line.partition("==")
            pins[name] = version
    return pins


def test_the_lock_pins_every_requirement_within_pyproject():
    """Pass: requirements.lock pins (``==``) each run-time requirement of pyproject.toml at a version its
    specifier admits, torch at the version ``make setup`` installs first, and nothing of the test extra."""
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = _lock()
    assert pins["torch"] == TORCH and f"TORCH_VERSION ?= {TORCH}" in (ROOT / "Makefile").read_text()
    for line in project["dependencies"]:
        req = Requirement(line)
        name = canonicalize_name(req.name)
        assert name in pins, f"requirements.lock misses {name} (rewrite it: make lock)"
        assert req.specifier.contains(pins[name], prereleases=True), f"{name}=={pins[name]} is outside {req}"
    for line in project["optional-dependencies"]["test"]:
        assert canonicalize_name(Requirement(line).name) not in pins, f"the test tool {line} is in the lock"


# ---- slow: the wheel, outside the checkout -----------------------------------------------------------
PROFILE = """
extends = "demo"

[simulate]
robots = 3
days = 3
workers = 1

[ingest]
workers = 1

[dataset]
window_s = 60
slide_s = 120
top_n = 2
history_s = 30
workers = 1

[model]
ae_hidden = 8
ae_layers = 2
field_hidden = 8
field_hidden_layers = 1
history_s = 0
history_correction = false
history_calibration = false

[train]
threads = 1
horizon_s = 20
curriculum_horizons_s = [40]
ae_horizon_s = 60
eval_every = 1000
eval_windows = 8
select_horizon_s = 20

[train.cde]
epochs = 1
max_steps = 2
batch_size = 8

[train.curriculum]
epochs = 1
max_steps = 1
batch_size = 8

[train.autoencoder]
epochs = 1
max_steps = 2
batch_size = 8

[evaluate]
horizons_s = [5, 10, 20]
curriculum_horizons_s = [40]
stride = 4
batch_size = 32
baselines = "unicycle,constant_velocity"
examples = 1
histogram_horizon_s = 20
"""
"""The demo profile at toy sizes: 3 robots x 3 simulated days, 60 s windows, a few training steps."""

LOG_MODEL = """
import json, sys
from pathlib import Path
import pandas as pd
import pincode
from pincode.forecast.pyfunc import forecast_frame, log_forecaster
from pincode.model.artifact import load_artifact
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import Tracker

uri, model_dir, out = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
tracker = Tracker(TrackingConfig(tracking_uri=uri, artifact_location=str(out / "artifacts")))
run_id = tracker.start_run("wheel", {"profile": "tiny"})
model_uri = log_forecaster(tracker, run_id, model_dir)
tracker.end_run(run_id)
frame = pd.DataFrame({
    "table": ["initial"] * 2 + ["controls"] * 10,
    "robot_id": ["a", "b"] + ["a"] * 5 + ["b"] * 5,
    "x": [0.0, 3.0] + [None] * 10, "y": [0.0, 1.0] + [None] * 10, "theta": [0.0, 1.5] + [None] * 10,
    "step": [None, None] + list(range(5)) * 2,
    "v": [None, None] + [0.8] * 5 + [0.5] * 5, "omega": [None, None] + [0.1] * 5 + [-0.2] * 5,
})
frame.to_parquet(out / "request.parquet")
forecast_frame(load_artifact(model_dir), frame).to_parquet(out / "expected.parquet")
print(json.dumps({"model_uri": model_uri, "pincode": pincode.__file__}))
"""
"""Run by the wheel's environment: log the trained model as the pipeline does and answer a request with it."""

SERVE = """
import json, sys
import mlflow, pandas as pd
mlflow.set_tracking_uri(sys.argv[1])
model = mlflow.pyfunc.load_model(sys.argv[2])
got = model.predict(pd.read_parquet(sys.argv[3]))
import pincode
print(json.dumps({"pincode": pincode.__file__, "answer": got.to_dict(orient="list")}))
"""
"""Run by an environment without pincode: load the logged model as ``mlflow models serve`` does, and predict."""


def _env() -> dict[str, str]:
    """The test's environment less what could put the checkout or a tracking server in reach."""
    drop = ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV", "MLFLOW_TRACKING_URI", "MLFLOW_REGISTRY_URI")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    return {**env, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "MPLBACKEND": "Agg", "PYTHONSAFEPATH": "1"}


def _run(cmd: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    out = subprocess.run(cmd, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout)
    said = f"{out.stdout[-3000:]}\n{out.stderr[-6000:]}"
    assert out.returncode == 0, f"{' '.join(map(str, cmd))} exited {out.returncode}:\n{said}"
    return out


def _venv(path: Path, base: Path) -> Path:
    """A fresh venv at ``path`` (no pip) that sees the third-party packages of this interpreter through
    ``base``; its python."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(path)], check=True, timeout=120)
    python = path / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-I", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    (Path(purelib) / "zz_base_packages.pth").write_text(f"{base}\n")  # after the venv's own site-packages
    return python


def _base_packages(folder: Path) -> Path:
    """``folder``: a link to each entry of this interpreter's site-packages except pincode's own (its
    editable install, dist-info, .pth files): the heavy dependencies without pincode or the checkout."""
    folder.mkdir()
    site = Path(sysconfig.get_paths()["purelib"])
    for entry in site.iterdir():
        name = entry.name.lower()
        if name.startswith(("pincode", "__editable__", "_pincode")) or name.endswith(".pth"):
            continue
        (folder / entry.name).symlink_to(entry)
    return folder


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    """The wheel, built from a copy of the sources, installed in a fresh venv outside the checkout.

    Environments: a fresh ``python -m venv`` without the checkout anywhere on its path. Installing its
    dependencies from the registry would take minutes (``pip install torch==2.13.0`` alone took 49 s
    into a fresh venv on this 2-core machine, with no pip cache; the rest comes from PyPI) and need the
    network, so the venv is made as ``--system-site-packages`` would make it, on a base that has the
    heavy dependencies but not pincode: a ``.pth`` file names a folder of links to this interpreter's
    site-packages without pincode's editable install (its finder, dist-info, .pth files). The wheel is
    then installed with pip ``--no-deps`` from the file; every python runs isolated (``-I``) in a
    folder outside the checkout. What this does not check: that pip resolves pincode's dependencies
    (``make setup-locked`` installs them from requirements.lock).
    """
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    for folder in ("pincode", "schemas", "sql", "flows"):
        shutil.copytree(ROOT / folder, src / folder, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    _run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(tmp / "dist"), str(src)], tmp)
    (wheel,) = (tmp / "dist").glob("pincode-*.whl")
    base = _base_packages(tmp / "base")
    python = _venv(tmp / "venv", base)
    _run([str(python), "-I", "-m", "pip", "install", "--no-deps", "--no-index", "--force-reinstall", str(wheel)], tmp)
    work = tmp / "work"
    work.mkdir()
    return {"tmp": tmp, "wheel": wheel, "python": python, "base": base, "work": work}


@pytest.mark.slow
def test_the_wheel_holds_the_package_and_nothing_generic(wheel_env):
    """Pass: the wheel's top-level names are pincode and its dist-info only; schemas, SQL and profiles are
    inside pincode; flows/ is not in it."""
    import zipfile

    names = zipfile.ZipFile(wheel_env["wheel"]).namelist()
    assert {n.split("/")[0] for n in names} == {"pincode", "pincode-0.1.0.dist-info"}
    for rel in ("schemas/poses.py", "_sql/__init__.py", "_sql/views_poses.sql", "profiles/production.toml"):
        assert f"pincode/{rel}" in names, rel
    assert {Path(n).name for n in names if n.startswith("pincode/_sql/") and n.endswith(".sql")} == {
        p.name for p in (ROOT / "sql").glob("*.sql")
    }
    assert not any("flows" in n.split("/") for n in names)


@pytest.mark.slow
def test_the_pipeline_runs_from_the_wheel_outside_the_checkout(wheel_env):
    """Pass: from a folder outside the checkout, with the wheel the only pincode on the path (the checkout's
    ``schemas``/``flows`` not importable), ``pincode simulate -> ingest -> dataset build -> train all ->
    evaluate -> forecast`` on a toy profile that extends ``demo`` each exit 0 and write their outputs;
    the model is then logged to MLflow (a SQLite store) as the retrain logs it, and an environment without
    pincode installed loads it with ``mlflow.pyfunc.load_model``, imports pincode from the model's own
    code and answers a request as the model folder does."""
    import numpy as np
    import pandas as pd

    python, work = wheel_env["python"], wheel_env["work"]
    pincode = python.parent / "pincode"
    where = _run(
        [
            str(python),
            "-I",
            "-c",
            "import importlib.util as u, json, pincode, pincode.core.sqlfiles as s, pincode.core.config as c\n"
            "print(json.dumps([pincode.__file__, str(s.SQL_DIR), str(c.PROFILE_DIR),"
            " [m for m in ('schemas', 'flows', 'sql') if u.find_spec(m)]]))",
        ],
        work,
    )
    package, sql_dir, profile_dir, generic = json.loads(where.stdout)
    venv = str(wheel_env["tmp"] / "venv")
    assert package.startswith(venv) and sql_dir.startswith(venv) and profile_dir.startswith(venv), where.stdout
    assert generic == [], f"importable outside the checkout: {generic}"

    (work / "tiny.toml").write_text(PROFILE)
    p = ["--profile", "tiny.toml"]
    _run([str(pincode), "simulate", *p, "--out", "source", "--json", "sim.json"], work)
    assert len(list((work / "source" / "poses").glob("poses_*.parquet"))) == 3
    _run([str(pincode), "ingest", "source/poses", "--lake", "lake", *p, "--quiet"], work)
    assert len(list((work / "lake" / "poses").glob("date=*"))) == 3
    _run(
        [str(pincode), "dataset", "build", "--lake", "lake", "--out", "datasets", *p, "--quiet", "--json", "ds.json"],
        work,
    )
    dataset = json.loads((work / "ds.json").read_text())
    assert all(dataset["windows"][s] > 0 for s in ("train", "val", "test")), dataset["windows"]
    data = work / dataset["path"]
    _run([str(pincode), "train", "all", "--dataset", str(data), "--out", "run", *p, "--quiet"], work)
    assert (work / "run" / "model" / "weights.safetensors").is_file()
    _run([str(pincode), "evaluate", "--model", "run", "--dataset", str(data), *p, "--quiet"]
         + ["--json", "eval.json", "--report", "report"], work)  # fmt: skip
    evaluation = json.loads((work / "eval.json").read_text())
    assert {"pincode", "unicycle", "constant_velocity"} <= set(evaluation["models"])
    assert (work / "report" / "report.md").is_file()
    _run([str(pincode), "forecast", "--model", "run/model", "--lake", "lake", "--at", "2026-01-07T12:00:00Z"]
         + ["--horizon", "20", "--out", "forecast.parquet", *p], work)  # fmt: skip
    forecast = pd.read_parquet(work / "forecast.parquet")
    assert len(forecast) > 0 and np.isfinite(forecast[["x", "y", "theta"]].to_numpy()).all()

    # the logged model carries pincode: served by an environment that has MLflow and torch but no pincode
    uri = f"sqlite:///{work / 'mlflow.db'}"
    (work / "log_model.py").write_text(LOG_MODEL)
    logged = json.loads(
        _run([str(python), "-I", "log_model.py", uri, "run/model", str(work)], work).stdout.splitlines()[-1]
    )
    assert logged["pincode"].startswith(venv)
    bare = _venv(wheel_env["tmp"] / "bare", wheel_env["base"])
    nothing = _run([str(bare), "-I", "-c", "import importlib.util as u; print(u.find_spec('pincode'))"], work)
    assert nothing.stdout.strip() == "None"
    (work / "serve.py").write_text(SERVE)
    served = json.loads(
        _run([str(bare), "-I", "serve.py", uri, logged["model_uri"], "request.parquet"], work).stdout.splitlines()[-1]
    )
    assert "/code/pincode/" in served["pincode"] and not served["pincode"].startswith(venv), served["pincode"]
    expected = pd.read_parquet(work / "expected.parquet")
    got = pd.DataFrame(served["answer"])
    assert list(got["robot_id"]) == list(expected["robot_id"])
    cols = ["x", "y", "theta"]
    np.testing.assert_allclose(got[cols].to_numpy(float), expected[cols].to_numpy(float), rtol=1e-5, atol=1e-5)
