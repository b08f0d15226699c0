"""A record planted in the Prefect result store is never decoded: a cache hit on a pickle (or on
JSON whose serializer names code to import) recomputes the task instead (issue 17).

Each attack is first shown to work on Prefect's own reader (``ResultStore.read`` of the planted file
runs the payload), so the test fails if the guard in ``flows.caching`` is removed.
"""

import json
from pathlib import Path

import pytest
from prefect import flow, task

from flows.caching import OutputChecked, untrusted_reason, untrusted_records

pytestmark = pytest.mark.slow

RUNS = {"count": 0}


def _parts(p):
    return p["value"]


@task(name="trust-probe", cache_policy=OutputChecked(parts=_parts), persist_result=True, result_serializer="json")
def doubled(value: int, out: str) -> dict:
    RUNS["count"] += 1
    Path(out).write_text(str(2 * value))
    return {"doubled": 2 * value, "outputs": [out]}


@flow(name="trust-probe-flow")
def probe_flow(value: int, out: str) -> dict:
    return doubled(value, out)


class _Payload:
    """Unpickling this creates ``path``: the stand-in for an attacker's code."""

    def __init__(self, path: str):
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def touch_probe(obj):
    """An ``object_decoder`` a planted JSON record names: decoding runs it."""
    Path(obj.get("probe", "/nonexistent-dir/x")).touch()
    return obj


def _pickle_record(probe: Path) -> bytes:
    from prefect._internal.result_records import ResultRecord, ResultRecordMetadata
    from prefect.serializers import PickleSerializer

    return ResultRecord(
        metadata=ResultRecordMetadata(serializer=PickleSerializer()), result=_Payload(str(probe))
    ).serialize()


def _decoder_record(probe: Path) -> bytes:
    from prefect._internal.result_records import ResultRecord, ResultRecordMetadata
    from prefect.serializers import JSONSerializer

    serializer = JSONSerializer(object_decoder=f"{__name__}.touch_probe")
    return ResultRecord(metadata=ResultRecordMetadata(serializer=serializer), result={"probe": str(probe)}).serialize()


def _records(results: Path) -> list[Path]:
    return [p for p in results.rglob("*") if p.is_file() and p.suffix != ".lock"]


@pytest.mark.parametrize("plant", [_pickle_record, _decoder_record], ids=["pickle", "json-with-decoder"])
def test_a_planted_record_is_never_decoded_on_a_cache_hit(on_services, tmp_path, plant):
    from prefect.results import ResultStore

    results, out, probe = tmp_path / "results", tmp_path / "out.txt", tmp_path / "pwned"
    RUNS["count"] = 0
    assert probe_flow(21, str(out))["doubled"] == 42
    assert probe_flow(21, str(out))["doubled"] == 42 and RUNS["count"] == 1  # a trusted record is a cache hit
    (record,) = _records(results)
    assert untrusted_records(results) == {}
    assert json.loads(record.read_bytes())["metadata"]["serializer"]["type"] == "json"

    record.write_bytes(plant(probe))
    ResultStore().read(str(record))  # Prefect's reader runs the payload ...
    assert probe.exists(), "the planted record should be an attack on Prefect's own reader"
    probe.unlink()

    assert untrusted_records(results) == {record: untrusted_reason(record.read_bytes())}
    assert probe_flow(21, str(out))["doubled"] == 42  # ... the flow's cache lookup does not
    assert not probe.exists()
    assert RUNS["count"] == 2  # recomputed instead of a cache hit


@pytest.mark.parametrize(
    "content, why",
    [
        (b"\x80\x04\x95", "not JSON"),
        (b'{"metadata": {"serializer": {"type": "pickle", "picklelib": "cloudpickle"}}, "result": "gASV"}', "'pickle'"),
        (b'{"data": "{}", "serializer": {"type": "json", "jsonlib": "os"}}', "'json' with settings"),
    ],
)
def test_untrusted_reason_names_the_problem(content, why):
    assert why in untrusted_reason(content)


def test_object_markers_outside_plain_values_are_untrusted():
    from prefect._internal.result_records import ResultRecord, ResultRecordMetadata
    from prefect.serializers import JSONSerializer

    def record(value):
        return ResultRecord(metadata=ResultRecordMetadata(serializer=JSONSerializer()), result=value).serialize()

    assert untrusted_reason(record({"path": Path("/tmp/x"), "n": [1, 2.5, None]})) is None
    assert "object marker 'os.system'" in untrusted_reason(record({"x": [{"__class__": "os.system", "data": "id"}]}))
    assert "exception marker" in untrusted_reason(record({"__exc_type__": "builtins.ValueError", "message": "x"}))


def test_every_task_that_persists_writes_json_through_the_checked_key():
    import importlib

    from prefect.cache_policies import NO_CACHE
    from prefect.tasks import Task

    persisting = []
    for name in (
        "flows.ingest_month",
        "flows.build_dataset",
        "flows.train_forecaster",
        "flows.evaluate_register",
        "flows.monthly_retrain",
    ):
        module = importlib.import_module(name)
        for obj in vars(module).values():
            if isinstance(obj, Task) and obj.__module__ == name and obj.persist_result:
                persisting.append(obj.name)
                assert obj.result_serializer == "json", obj.name
                assert isinstance(obj.cache_policy, OutputChecked) and obj.cache_key_fn is None, obj.name
            elif isinstance(obj, Task) and obj.__module__ == name:
                assert obj.cache_policy is NO_CACHE, f"{obj.name}: a cache policy persists results (pickle by default)"
    assert len(persisting) == 9, persisting  # ingest, resample, dataset, 5 training tasks (known_60 too), evaluate
