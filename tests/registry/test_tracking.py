"""pincode.registry.tracking against a real MLflow store (SQLite backend, local artifacts; no mocks)."""

import json
import threading
import time

import pytest

from pincode.core.errors import ConfigError, PincodeError
from pincode.forecast.pyfunc import log_forecaster
from pincode.registry.config import TrackingConfig
from pincode.registry.tracking import CHALLENGER, CHAMPION, PREVIOUS, Tracker, flatten


def new_version(tracker, model_folder, ade, dataset="ds1"):
    run_id = tracker.start_run("retrain-test", {"model": {"hidden": 8}, "train": {"epochs": 1}})
    uri = log_forecaster(tracker, run_id, model_folder)
    version = tracker.register(uri, run_id, {"ade_m.60s": ade, "dataset_id": dataset})
    tracker.end_run(run_id)
    return run_id, version


def test_run_logs_config_metrics_dataset_and_evaluation(tracker, tmp_path):
    run_id = tracker.start_run("r1", {"model": {"hidden": 8, "layout": "per_robot"}, "seed": 3})
    tracker.logger(run_id, "ae/").log_metrics({"loss": 1.0}, step=0)
    tracker.logger(run_id, "ae/").log_metrics({"loss": 0.5}, step=1)
    tracker.log_dataset(run_id, "abc123", tmp_path, {"counts": {"train": 4, "val": 2}})
    plot = tmp_path / "ade.png"
    plot.write_bytes(b"png")
    report = {
        "dataset": "abc123",
        "split": "val",
        "windows": 2,
        "horizons_s": [60],
        "models": {
            "pincode": {"ade_m": {"60": 0.4}, "fde_m": {"60": 0.9}},
            "unicycle": {"ade_m": {"60": float("nan")}},
        },
    }
    tracker.log_evaluation(run_id, report, [plot])
    tracker.end_run(run_id)

    run = tracker.client.get_run(run_id)
    assert run.data.params["model.hidden"] == "8" and run.data.params["seed"] == "3"
    assert run.data.tags["dataset_id"] == "abc123" and run.data.tags["git_commit"]
    assert run.data.metrics["pincode.ade_m.60s"] == pytest.approx(0.4)
    assert "unicycle.ade_m.60s" not in run.data.metrics  # NaN is not logged as a metric
    history = tracker.client.get_metric_history(run_id, "ae/loss")
    assert [(m.step, m.value) for m in history] == [(0, 1.0), (1, 0.5)]
    assert run.inputs.dataset_inputs[0].dataset.name == "abc123"
    names = {a.path for a in tracker.client.list_artifacts(run_id, "evaluation")}
    assert names == {"evaluation/evaluation.json", "evaluation/ade.png"}
    assert (
        json.loads(
            tracker.client.download_artifacts(run_id, "config.json", str(tmp_path))
            and (tmp_path / "config.json").read_text()
        )["seed"]
        == 3
    )
    assert run.info.status == "FINISHED"


def test_register_promote_previous_champion_and_rollback(tracker, model_folder, tmp_path):
    tracker = fresh(tracker, "pincode-forecaster-promote")  # a model of its own: no earlier versions
    assert tracker.champion() is None and tracker.aliases() == {}
    _, v1 = new_version(tracker, model_folder, 0.5)
    assert tracker.aliases() == {CHALLENGER: v1} and tracker.champion() is None  # registered, not promoted
    assert tracker.promote(v1, "first champion") is None  # the first champion replaces nothing
    assert tracker.aliases() == {CHALLENGER: v1, CHAMPION: v1} and tracker.champion().version == v1
    _, v2 = new_version(tracker, model_folder, 0.4)
    al = tracker.aliases()
    assert al[CHALLENGER] == v2 and al[CHAMPION] == v1
    assert tracker.promote(v2, "better", by="gate") == v1
    al = tracker.aliases()
    assert (al[CHAMPION], al[PREVIOUS]) == (v2, v1)
    info = tracker.version(v2)
    assert info.tags["alias.reason"] == "better" and info.ade(60) == pytest.approx(0.4)
    assert set(info.aliases) == {CHAMPION, CHALLENGER}

    assert tracker.rollback("v2 misbehaves", by="alice") == (v1, v2)
    al = tracker.aliases()
    assert (al[CHAMPION], al[PREVIOUS]) == (v1, v2)
    assert tracker.version(v1).tags["alias.reason"] == "rollback: v2 misbehaves"
    assert [v.version for v in tracker.versions()] == [v2, v1]  # newest first

    folder = tracker.download_forecaster(v1, tmp_path / "dl")
    assert (folder / "config.json").read_text() == '{"layout": "per_robot"}'
    assert (folder / "weights.safetensors").stat().st_size == 16


def fresh(tracker, name):
    """Another Tracker (its own client) on the same store, for a model of its own."""
    return Tracker(
        TrackingConfig(tracking_uri=tracker.uri, artifact_location=tracker.config.artifact_location, model_name=name)
    )


def versions_of(tracker, model_folder, n):
    run_id = tracker.start_run("history-test", {"n": n})
    uri = log_forecaster(tracker, run_id, model_folder)
    out = [tracker.register(uri, run_id, {}) for _ in range(n)]
    tracker.end_run(run_id)
    return out


def record_alias_writes(tracker, states):
    """After every alias write or delete made through ``tracker.client``, append the aliases to ``states``."""
    for method in ("set_registered_model_alias", "delete_registered_model_alias"):
        original = getattr(tracker.client, method)

        def recorded(*args, _original=original, **kwargs):
            out = _original(*args, **kwargs)
            states.append(tracker.aliases())
            return out

        setattr(tracker.client, method, recorded)  # the instance attribute shadows the method


def test_no_state_between_alias_writes_puts_champion_and_previous_on_one_version(tracker, model_folder):
    """Pass: through promotions, two rollbacks and a hand promotion of the previous champion (a
    swap), the aliases read after every single alias write never name one version as both champion
    and previous-champion, and champion never disappears once set."""
    t = fresh(tracker, "pincode-forecaster-write-order")
    v1, v2, v3 = versions_of(t, model_folder, 3)
    states = []
    record_alias_writes(t, states)
    for v in (v1, v2, v3):
        t.promote(v, f"promote v{v}")
    t.rollback("first")
    t.rollback("second")
    t.promote(t.aliases()[PREVIOUS], "by hand: back to the previous champion")
    assert len(states) >= 10
    seen = False
    for state in states:
        seen = seen or CHAMPION in state
        assert CHAMPION in state or not seen, f"champion disappeared: {state}"
        assert state.get(PREVIOUS) is None or state.get(PREVIOUS) != state.get(CHAMPION), f"between two writes: {state}"
    assert (t.aliases()[CHAMPION], t.aliases()[PREVIOUS]) == (v2, v3)


def test_a_promotion_overlapping_another_loses_no_version(tracker, model_folder):
    """Pass: alice promotes va, and bob's whole promotion of vb runs between alice's reads and her
    first alias write (the interleaving two gates at once can produce); afterwards one of va, vb is
    champion and the other is previous-champion, so a rollback reaches it; both are in the history."""
    alice = fresh(tracker, "pincode-forecaster-overlap")
    bob = fresh(tracker, "pincode-forecaster-overlap")
    base, va, vb = versions_of(alice, model_folder, 3)
    alice.promote(base, "base")
    fired = []
    for method in ("set_registered_model_alias", "delete_registered_model_alias"):
        original = getattr(alice.client, method)

        def bob_first(*args, _original=original, **kwargs):
            if not fired:
                fired.append(True)
                bob.promote(vb, "bob's gate", by="bob")
            return _original(*args, **kwargs)

        setattr(alice.client, method, bob_first)
    alice.promote(va, "alice's gate", by="alice")
    assert fired
    al = alice.aliases()
    assert {al[CHAMPION], al[PREVIOUS]} == {va, vb}, f"a promoted version fell out of the rollback history: {al}"
    new, old = alice.rollback("undo")
    assert {new, old} == {va, vb} and alice.aliases()[CHAMPION] == new
    assert set(alice.history()) == {base, va, vb}


def at_once(*calls):
    """Run the calls in threads released together; the exceptions they raised."""
    barrier, errors = threading.Barrier(len(calls)), []

    def run(call):
        barrier.wait()
        try:
            call()
        except Exception as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(call,)) for call in calls]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    return errors


def test_two_first_promotions_at_once_both_succeed_and_keep_both(tracker, model_folder):
    """Pass: in each of 8 fresh models, two clients promote a version each at the same
    instant while no champion exists yet: neither fails (MLflow's first write of an alias is
    SELECT-then-INSERT, so one of two at once gets a UNIQUE violation), and one is champion, the
    other previous-champion."""
    rounds = 8
    for k in range(rounds):
        a, b = fresh(tracker, f"pincode-forecaster-first-{k}"), fresh(tracker, f"pincode-forecaster-first-{k}")
        va, vb = versions_of(a, model_folder, 2)
        errors = at_once(lambda: a.promote(va, "a", by="a"), lambda: b.promote(vb, "b", by="b"))
        assert not errors, f"round {k}: {errors[0]!r}"
        al = a.aliases()
        assert {al[CHAMPION], al.get(PREVIOUS)} == {va, vb}, f"round {k}: a promoted version was lost: {al}"


def test_two_writes_of_one_new_tag_at_once_both_succeed(tracker, model_folder):
    """Pass: two clients set the same new tag on one version at the same instant, 30 times; neither
    write fails and the tag holds one of the two values."""
    a, b = fresh(tracker, "pincode-forecaster-tags"), fresh(tracker, "pincode-forecaster-tags")
    (v,) = versions_of(a, model_folder, 1)
    for k in range(30):
        errors = at_once(lambda: a.tag_version(v, {f"k{k}": "a"}), lambda: b.tag_version(v, {f"k{k}": "b"}))
        assert not errors, f"write {k}: {errors[0]!r}"
        assert a.version(v).tags[f"k{k}"] in ("a", "b")


def test_history_orders_promotions_even_when_the_clock_goes_back(tracker, model_folder, monkeypatch):
    """Pass: each promotion (and rollback) puts its version on top of ``history()``, also when this
    machine's clock reads earlier than the last stamp; champion/previous-champion are its first two."""
    from pincode.registry.tracking import SINCE_TAG

    t = fresh(tracker, "pincode-forecaster-history")
    v1, v2, v3 = versions_of(t, model_folder, 3)
    assert t.history() == []
    assert t.promote(v1, "first") is None
    assert t.promote(v2, "second") == v1
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() - 86400)  # a clock a day behind
    assert t.promote(v3, "third") == v2
    monkeypatch.undo()
    assert t.history() == [v3, v2, v1]
    stamps = [int(t.version(v).tags[SINCE_TAG]) for v in (v3, v2, v1)]
    assert stamps == sorted(stamps, reverse=True) and len(set(stamps)) == 3
    assert t.promote(v3, "again") == v3  # already champion: a no-op
    assert t.rollback("v3 drifts") == (v2, v3)
    assert t.history() == [v2, v3, v1] and (t.aliases()[CHAMPION], t.aliases()[PREVIOUS]) == (v2, v3)


def test_aliases_set_before_the_history_existed_are_adopted(tracker, model_folder):
    """Pass: a registry whose champion/previous-champion were set without stamps (older pincode, or
    by hand) keeps both in the history on the next promotion, and a rollback goes back to the old champion."""
    t = fresh(tracker, "pincode-forecaster-legacy")
    v1, v2, v3 = versions_of(t, model_folder, 3)
    t.client.set_registered_model_alias(t.config.model_name, PREVIOUS, v1)
    t.client.set_registered_model_alias(t.config.model_name, CHAMPION, v2)
    assert t.promote(v3, "new") == v2
    assert t.history() == [v3, v2, v1]
    assert t.rollback("back") == (v2, v3)


def test_errors_are_clear(tracker, tmp_path):
    with pytest.raises(PincodeError, match="no version '999'"):
        tracker.promote("999", "nope")
    with pytest.raises(PincodeError, match="not a model folder"):
        log_forecaster(tracker, "x", tmp_path)
    fresh = Tracker(TrackingConfig(tracking_uri=tracker.uri, model_name="nothing-here"))
    assert fresh.aliases() == {} and fresh.champion() is None
    with pytest.raises(PincodeError, match="rollback needs"):
        fresh.rollback("why")


def test_missing_tracking_uri_is_a_config_error(monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    with pytest.raises(ConfigError, match="MLFLOW_TRACKING_URI"):
        Tracker(TrackingConfig())


def test_flatten_nests_with_dots():
    assert flatten({"a": {"b": 1, "c": {"d": 2}}, "e": 3}) == {"a.b": 1, "a.c.d": 2, "e": 3}


def test_run_tags_and_artifacts_go_through_the_tracker(tracker, tmp_path):
    run_id = tracker.start_run("tags", {"seed": 1})
    tracker.set_run_tags(run_id, {"gate.verdict": "promote"})
    tracker.logger(run_id).set_tags({"selected_stage": "cde_60"})
    (tmp_path / "report.md").write_text("# report\n")
    tracker.log_artifact(run_id, tmp_path / "report.md", "evaluation")
    tracker.end_run(run_id)
    tags = tracker.client.get_run(run_id).data.tags
    assert tags["gate.verdict"] == "promote" and tags["selected_stage"] == "cde_60"
    assert "evaluation/report.md" in {a.path for a in tracker.client.list_artifacts(run_id, "evaluation")}
