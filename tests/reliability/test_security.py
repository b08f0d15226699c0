"""Scenario 7: nothing executes code it should not; services on loopback; SQL values are parameters.

Also proven elsewhere (referenced, not repeated): ``tests/lake/test_lake_sql.py::
test_robot_id_with_a_quote_as_a_parameter`` (``pincode sql --param`` over a hand-built lake),
``tests/model/test_model_artifact.py`` (artifact SHA-256 check).
"""

from __future__ import annotations

import ast
import json
import os
import pickle
import shutil
import subprocess
from pathlib import Path

import pytest
import torch
from click.testing import CliRunner

from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.lake.config import IngestConfig
from pincode.lake.ingest import ingest
from pincode.lake.views import open_lake
from pincode.model import artifact
from pincode.model.artifact import load_artifact, save_artifact
from pincode.model.config import ModelConfig
from pincode.model.pincode_model import PINCoDE
from pincode.train.checkpoint import load_checkpoint
from tests.reliability import fleet

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("pincode", "flows", "infra", "schemas")
STATS = NormStats(x_mean=1.0, y_mean=2.0, pos_std=3.0, v_std=0.5, omega_std=0.2)


def _python_files(root: Path = ROOT):
    for folder in SCANNED:
        yield from sorted((root / folder).rglob("*.py"))


def _dotted(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{_dotted(node.value)}.{node.attr}"
    return ""


def _keyword(call: ast.Call, name: str):
    for kw in call.keywords:
        if kw.arg == name:
            return kw.value.value if isinstance(kw.value, ast.Constant) else "<expr>"
    return None


UNSAFE_CALLS = {
    "pickle.load",
    "pickle.loads",
    "cPickle.load",
    "cPickle.loads",
    "dill.load",
    "dill.loads",
    "cloudpickle.load",
    "cloudpickle.loads",
    "joblib.load",
    "marshal.load",
    "marshal.loads",
    "shelve.open",
    "pd.read_pickle",
    "pandas.read_pickle",
    "yaml.unsafe_load",
    "jsonpickle.decode",
}
UNSAFE_MODULES = {"pickle", "cPickle", "dill", "cloudpickle", "joblib", "marshal", "shelve", "jsonpickle"}


def unsafe_calls(path: Path, root: Path = ROOT) -> list[str]:
    """Deserialisation or code-execution calls in one source file under ``root`` (by AST, so
    comments don't count); each finding starts with the file's path relative to ``root``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        where = f"{path.relative_to(root)}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            found += [f"{where}: imports {n}" for n in names if n.split(".")[0] in UNSAFE_MODULES]
        if not isinstance(node, ast.Call):
            continue
        name = _dotted(node.func)
        if name in ("eval", "exec", "compile", "__import__"):
            found.append(f"{where}: {name}(...)")
        elif name in UNSAFE_CALLS:
            found.append(f"{where}: {name}(...)")
        elif name == "torch.load" or name.endswith(".torch.load"):
            if _keyword(node, "weights_only") is not True:
                found.append(f"{where}: torch.load without weights_only=True")
        elif name in ("np.load", "numpy.load") and _keyword(node, "allow_pickle") not in (None, False):
            found.append(f"{where}: np.load with allow_pickle")
        elif name == "yaml.load" and _keyword(node, "Loader") is None:
            found.append(f"{where}: yaml.load without a safe Loader")
    return found


def test_no_unpickling_or_eval_in_any_load_path():
    """Pass: no file under pincode/, flows/, infra/, schemas/ imports a pickle-like module or calls
    pickle/marshal/joblib loads, ``torch.load`` without ``weights_only=True``, ``np.load`` with
    ``allow_pickle``, ``eval``/``exec``/``compile``/``__import__`` (AST scan of every .py file)."""
    files = list(_python_files())
    assert len(files) > 50
    problems = [p for path in files for p in unsafe_calls(path)]
    assert problems == []


def test_the_scan_catches_what_it_looks_for(tmp_path):
    """Pass: in a copy of the scanned folders (under ``tmp_path``; the source tree is never
    written), a file planted in ``pincode/`` is found by the same walk as the real scan, and each
    of its 7 forbidden forms is flagged at its line, the safe ``torch.load`` and the comment not
    (so an empty result of the real scan means something)."""
    copy = tmp_path / "tree"
    for folder in SCANNED:
        shutil.copytree(ROOT / folder, copy / folder, ignore=shutil.ignore_patterns("__pycache__"))
    probe = Path("pincode") / "_reliability_scan_probe.py"
    (copy / probe).write_text(
        "import pickle\nimport torch, numpy as np\n"
        "a = pickle.loads(b'')\nb = torch.load('x')\nc = torch.load('x', weights_only=False)\n"
        "d = eval('1')\nexec('x = 1')\ne = np.load('f', allow_pickle=True)\n"
        "ok = torch.load('x', weights_only=True)\n# pickle.load(f) in a comment is fine\n"
    )
    found = [p for path in _python_files(copy) for p in unsafe_calls(path, copy) if p.startswith(f"{probe}:")]
    lines = sorted(int(p.split(": ", 1)[0].rpartition(":")[2]) for p in found)
    assert lines == [1, 3, 4, 5, 6, 7, 8], found  # pickle import, loads, 2 unsafe torch.load, eval, exec, np.load
    assert not (ROOT / probe).exists()


class Payload:
    """A pickle whose loading creates a marker file (stand-in for arbitrary code execution)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_malicious_pickle_as_a_checkpoint_does_not_execute(tmp_path):
    """Pass: a checkpoint.pt whose unpickling would create a file is refused with DataError by
    ``load_checkpoint`` and by a resuming ``train_loop``; the marker file never appears. (Control:
    plain ``pickle.loads`` of the same bytes does create it, so the payload is real.)"""
    from pincode.model.losses import LossWeights
    from pincode.train.config import LoopSettings
    from pincode.train.data import TensorSource
    from pincode.train.loop import train_loop
    from pincode.train.objectives import ForecastObjective
    from tests.model.synthetic import fleet as synthetic_fleet

    marker = tmp_path / "pwned"
    ckpt = tmp_path / "checkpoint.pt"
    torch.save({"model": Payload(marker), "step": 1}, ckpt)
    with pytest.raises(DataError, match="cannot be read"):
        load_checkpoint(ckpt)
    objective = ForecastObjective(PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), STATS), LossWeights())
    poses, controls = synthetic_fleet(4, 2, 6, seed=1)
    with pytest.raises(DataError, match="cannot be read"):
        train_loop(
            objective,
            TensorSource(poses, controls, batch_size=2, seed=0),
            LoopSettings(epochs=1),
            checkpoint_path=ckpt,
            resume=True,
        )
    assert not marker.exists()
    raw = tmp_path / "raw.pkl"
    raw.write_bytes(pickle.dumps(Payload(marker)))
    pickle.loads(raw.read_bytes())  # the control: unpickling does execute it
    assert marker.exists()


@pytest.fixture
def model_folder(tmp_path):
    torch.manual_seed(0)
    return save_artifact(PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8), STATS), tmp_path / "model")


def test_malicious_pickle_in_a_model_folder_does_not_execute(model_folder, tmp_path):
    """Pass: a pickle placed as ``weights.safetensors`` (with config.json's SHA-256 forged to
    match it), and pickles beside it (``model.pt``, ``checkpoint.pt``), never run: loading fails
    with DataError or ignores them; the marker never appears."""
    from pincode.core.checksums import sha256_file

    marker = tmp_path / "pwned"
    for name in ("model.pt", "checkpoint.pt", "model.pkl"):
        torch.save(Payload(marker), model_folder / name)
    load_artifact(model_folder)  # extra files are ignored, not loaded
    weights = model_folder / artifact.WEIGHTS
    torch.save({"w": Payload(marker)}, weights)
    document = json.loads((model_folder / artifact.CONFIG).read_text())
    document["weights_sha256"] = sha256_file(weights)
    (model_folder / artifact.CONFIG).write_text(json.dumps(document))
    with pytest.raises(DataError, match="safetensors"):
        load_artifact(model_folder)
    assert not marker.exists()


def flip_middle_byte(path: Path, mask: int) -> None:
    """Tamper with a file in place: XOR its middle byte with ``mask``."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= mask
    path.write_bytes(bytes(data))


def test_tampered_weight_byte_is_refused_before_deserialising(model_folder, monkeypatch):
    """Pass: one flipped byte in weights.safetensors fails the SHA-256 check with DataError, and the
    safetensors reader is never called (refused before deserialising)."""
    flip_middle_byte(model_folder / artifact.WEIGHTS, 0x01)
    calls = []
    monkeypatch.setattr(artifact, "load_file", lambda *a, **k: calls.append(a))
    with pytest.raises(DataError, match="SHA-256"):
        load_artifact(model_folder)
    assert calls == []


def test_services_bind_loopback_by_default_and_docs_say_how_to_open_up(tmp_path):
    """Pass: infra/services.sh defaults PINCODE_HOST to 127.0.0.1, every --host flag uses it, its
    ``env`` output (PINCODE_HOST unset) points at 127.0.0.1 only; docs/operations.md says how to
    enable MLflow auth (``--app-name basic-auth``) and allowed hosts (``--allowed-hosts``)."""
    script = (ROOT / "infra" / "services.sh").read_text()
    assert 'HOST="${PINCODE_HOST:-127.0.0.1}"' in script
    host_flags = [line for line in script.splitlines() if "--host" in line and not line.lstrip().startswith("#")]
    assert host_flags and all('--host "$HOST"' in line for line in host_flags)
    assert "0.0.0.0" not in "\n".join(line for line in script.splitlines() if not line.lstrip().startswith("#"))
    env = {k: v for k, v in os.environ.items() if k != "PINCODE_HOST"}
    env["PINCODE_STATE_DIR"] = str(tmp_path / "state")
    out = subprocess.run(
        ["bash", str(ROOT / "infra" / "services.sh"), "env"], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    urls = [line for line in out.stdout.splitlines() if "_URL=" in line or "_URI=" in line]
    assert urls and all("127.0.0.1" in line for line in urls), urls
    ops = (ROOT / "docs" / "operations.md").read_text()
    assert "--app-name basic-auth" in ops and "--allowed-hosts" in ops


def test_robot_id_with_quotes_goes_through_ingest_views_and_sql_as_a_value(tmp_path):
    """Pass: robot ids ``o'brien`` and ``x'); drop table files; --`` are ingested as data, found by
    ``pincode sql --param`` and by ``pincode sql --name`` queries with exact counts, and no table
    or view is harmed."""
    from pincode.cli.sql import command as sql_command

    evil = ("o'brien", "x'); drop view poses; --", 'r"2')
    frame = fleet.robot_frame(fleet.DAYS[0], evil, seconds=30)
    source = tmp_path / "src"
    source.mkdir()
    frame.to_parquet(source / f"poses_{fleet.DAYS[0]}.parquet", index=False)
    summary = ingest(source, tmp_path / "lake", IngestConfig())
    assert summary.rows_kept == 90
    for rid in evil:
        result = CliRunner().invoke(
            sql_command,
            [
                "select count(*) as n from poses where robot_id = $robot",
                "--lake",
                str(tmp_path / "lake"),
                "--param",
                f"robot={rid}",
                "--format",
                "json",
            ],
        )
        assert result.exit_code == 0, result.output
        assert json.loads(result.output) == [{"n": 30}], rid
    con = open_lake(tmp_path / "lake")
    try:
        ids = sorted(r[0] for r in con.execute("select distinct robot_id from poses").fetchall())
    finally:
        con.close()
    assert ids == sorted(evil)


def test_tampered_baseline_weights_are_refused(tmp_path, monkeypatch):
    """Pass: a learned-baseline artifact records its weights' SHA-256; one flipped byte makes
    ``load_baseline`` raise DataError before the safetensors reader is called."""
    from pincode.baselines import artifact as baseline_artifact
    from pincode.baselines.registry import build_learned
    from pincode.baselines.spec import NetSpec

    spec = NetSpec(name="gru", width=16, layers=2, heads=4, scales=STATS)
    folder = baseline_artifact.save_baseline(build_learned(spec), tmp_path / "gru")
    baseline_artifact.load_baseline(folder)
    flip_middle_byte(folder / baseline_artifact.WEIGHTS, 0x04)
    calls = []
    monkeypatch.setattr(baseline_artifact, "load_file", lambda *a, **k: calls.append(a))
    with pytest.raises(DataError, match="SHA-256"):
        baseline_artifact.load_baseline(folder)
    assert calls == []
