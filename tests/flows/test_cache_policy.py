"""``flows.caching.OutputChecked``: the cached tasks' key through Prefect's public ``CachePolicy`` API.

Fast, no server: the policy's ``compute_key`` on a task context holding a real ``ResultStore`` over a
``LocalFileSystem`` folder, records written by Prefect's own ``ResultStore.write``. The end-to-end
attack on a running flow is ``test_result_store_trust.py``.
"""

from __future__ import annotations

import ast
import importlib
import logging
from pathlib import Path
from types import SimpleNamespace

import pytest
from prefect import task
from prefect.cache_policies import CachePolicy
from prefect.filesystems import LocalFileSystem
from prefect.results import ResultStore
from prefect.serializers import JSONSerializer, PickleSerializer

from flows.caching import OutputChecked, code_version, digest, untrusted_records

ROOT = Path(__file__).resolve().parents[2]
FLOW_MODULES = ("flows.ingest_month", "flows.build_dataset", "flows.train_forecaster", "flows.evaluate_register")


def _parts(p):
    return p["value"], str(Path(p["out"]).resolve())


POLICY = OutputChecked(parts=_parts, code=("pincode/registry/gates.py",))


def _ctx(folder: Path, name: str = "policy-probe"):
    store = ResultStore(result_storage=LocalFileSystem(basepath=str(folder)), serializer=JSONSerializer())
    return SimpleNamespace(task=SimpleNamespace(name=name), result_store=store)


class _Payload:
    """Unpickling this creates ``path`` (an attacker's code stand-in)."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def test_the_policy_is_a_public_cache_policy_used_by_every_persisting_task():
    from prefect.tasks import Task

    assert isinstance(POLICY, CachePolicy)
    seen = []
    for name in FLOW_MODULES:
        for obj in vars(importlib.import_module(name)).values():
            if isinstance(obj, Task) and obj.persist_result:
                seen.append(obj.name)
                assert isinstance(obj.cache_policy, OutputChecked), obj.name
                assert obj.cache_key_fn is None, obj.name
                # with_options (task_run_name, timeouts) keeps the policy
                assert obj.with_options(timeout_seconds=5).cache_policy is obj.cache_policy, obj.name
    assert len(seen) == 9, seen  # the stage tasks include train-known


def test_caching_uses_no_private_prefect_name():
    tree = ast.parse((ROOT / "flows" / "caching.py").read_text())
    private = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("prefect"):
            private += [f"{node.module}.{a.name}" for a in node.names if "._" in node.module or a.name.startswith("_")]
            private += [node.module] if any(part.startswith("_") for part in node.module.split(".")) else []
        elif isinstance(node, ast.Import):
            private += [a.name for a in node.names if a.name.startswith("prefect") and "._" in a.name]
        elif isinstance(node, ast.Attribute) and node.attr in ("_resolved_key_path", "_resolve_path", "cache"):
            private.append(node.attr)
    assert not private, private


def test_key_is_the_digest_of_name_parts_and_code(tmp_path):
    ctx = _ctx(tmp_path / "results")
    inputs = {"value": 3, "out": str(tmp_path / "o")}
    key = POLICY.compute_key(ctx, inputs, {})
    assert key == digest("policy-probe", _parts(inputs), code_version("pincode/registry/gates.py"))
    assert key == POLICY.compute_key(ctx, dict(inputs), {"any": "flow parameter"})  # flow parameters play no part
    assert POLICY.compute_key(ctx, {**inputs, "value": 4}, {}) != key
    assert POLICY.compute_key(_ctx(tmp_path / "results", name="other"), inputs, {}) != key
    assert OutputChecked(parts=_parts).compute_key(ctx, inputs, {}) != key  # code is part of the key
    assert POLICY.compute_key(SimpleNamespace(task=ctx.task), inputs, {}) == key  # no store: the plain key


def test_a_trusted_record_keeps_its_key_while_its_outputs_exist(tmp_path):
    ctx, out = _ctx(tmp_path / "results"), tmp_path / "out.txt"
    out.write_text("6")
    inputs = {"value": 3, "out": str(out)}
    key = POLICY.compute_key(ctx, inputs, {})
    ctx.result_store.write({"doubled": 6, "outputs": [str(out)]}, key=key)
    assert untrusted_records(tmp_path / "results") == {}
    assert POLICY.compute_key(ctx, inputs, {}) == key  # a cache hit for Prefect
    out.unlink()
    fresh = {POLICY.compute_key(ctx, inputs, {}) for _ in range(2)}
    assert key not in fresh and len(fresh) == 2  # a nonce each time: the task recomputes


def test_a_planted_pickle_is_never_decoded_and_gets_a_fresh_key(tmp_path, caplog):
    ctx, probe = _ctx(tmp_path / "results"), tmp_path / "pwned"
    inputs = {"value": 3, "out": str(tmp_path / "o")}
    key = POLICY.compute_key(ctx, inputs, {})
    ResultStore(result_storage=ctx.result_store.result_storage, serializer=PickleSerializer()).write(
        _Payload(str(probe)), key=key
    )
    assert not probe.exists()
    with caplog.at_level(logging.WARNING, logger="pincode.flows.caching"):
        fresh = POLICY.compute_key(ctx, inputs, {})
    assert fresh != key and not probe.exists()
    assert "ignored" in caplog.text and "serializer is 'pickle'" in caplog.text
    (path,) = untrusted_records(tmp_path / "results")
    assert path.name == key


@pytest.mark.parametrize("content", [b"", b"{not json", b'{"metadata": {}, "result": 5}'])
def test_an_unreadable_or_odd_record_is_a_miss(tmp_path, content):
    ctx = _ctx(tmp_path / "results")
    inputs = {"value": 1, "out": str(tmp_path / "o")}
    key = POLICY.compute_key(ctx, inputs, {})
    (tmp_path / "results").mkdir(exist_ok=True)
    (tmp_path / "results" / key).write_bytes(content)
    got = POLICY.compute_key(ctx, inputs, {})
    assert (got == key) is (content == b"")  # an empty file is no record; anything else unparsable is a miss


def test_a_task_takes_the_policy_and_persists_json():
    probe = task(name="policy-task", cache_policy=POLICY, persist_result=True, result_serializer="json")(
        lambda value, out: {"outputs": []}
    )
    assert probe.cache_policy is POLICY and probe.result_serializer == "json"
