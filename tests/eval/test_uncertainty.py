"""Paired block bootstrap: coverage on data with a known mean, exact paired differences, block labels,
unequal block sizes, error messages, reproducibility, the JSON layout."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pincode.eval.uncertainty import (
    BootstrapResult,
    Interval,
    UncertaintyError,
    block_labels,
    bootstrap,
    compare,
)

DAY = 86400
T0 = 19_700 * DAY  # a UTC midnight (2023-12-09)


def _blocked(rng, n_blocks=30, per_block=20, true_mean=2.0, block_sd=1.0, window_sd=1.0, horizons=1):
    """``(errors (W, H), labels (W,))``: block random effect ~ N(0, block_sd) plus window noise."""
    effect = rng.normal(0.0, block_sd, size=(n_blocks, 1))
    labels = np.repeat(np.arange(n_blocks), per_block)
    errors = true_mean + effect[labels] + rng.normal(0.0, window_sd, size=(labels.size, horizons))
    return errors, labels


# --- coverage ---------------------------------------------------------------------------------------


def test_block_interval_covers_the_true_mean_about_95_percent_and_window_resampling_does_not():
    rng = np.random.default_rng(12345)
    reps, true_mean = 200, 2.0
    covered_block = covered_window = 0
    for rep in range(reps):
        errors, labels = _blocked(rng, true_mean=true_mean)
        block = bootstrap({"m": errors}, labels, reference=None, draws=400, seed=rep)
        covered_block += block["m"].ade_interval(0).contains(true_mean)
        # Treating each window as its own block ignores the within-block correlation.
        window = bootstrap({"m": errors}, np.arange(labels.size), reference=None, draws=400, seed=rep)
        covered_window += window["m"].ade_interval(0).contains(true_mean)
    assert 0.88 <= covered_block / reps <= 0.99
    # Window-level SE ~ 0.058 m vs the true 0.187 m: nominal 95 % becomes ~45 %.
    assert covered_window / reps < 0.7


# --- pairing ------------------------------------------------------------------------------------------


def test_constant_gap_has_an_exact_difference_interval_despite_huge_block_variance():
    rng = np.random.default_rng(1)
    a, labels = _blocked(rng, n_blocks=12, per_block=30, true_mean=50.0, block_sd=20.0, horizons=3)
    b = a + 0.1
    res = bootstrap({"a": a, "b": b}, labels, reference="a", draws=1000)
    mb = res["b"]
    np.testing.assert_allclose(mb.diff_ci, 0.1, atol=1e-9)
    np.testing.assert_allclose(mb.diff, 0.1, atol=1e-9)
    assert mb.significant.tolist() == [True, True, True]
    assert mb.diff_interval(0).excludes_zero
    # Each model's own interval is metres wide and they overlap: unpaired intervals cannot tell them apart.
    assert np.all(mb.ci[:, 1] - mb.ci[:, 0] > 5.0)
    assert np.all(res["a"].ci[:, 1] > mb.ci[:, 0])
    # Independent resampling of the two models (different draws) gives a difference interval metres wide.
    sums_a = np.stack([a[labels == k].sum(axis=0) for k in range(12)])
    sums_b = np.stack([b[labels == k].sum(axis=0) for k in range(12)])
    n = np.bincount(labels).astype(float)
    ga, gb = np.random.default_rng(2), np.random.default_rng(3)
    ca = np.stack([np.bincount(ga.integers(0, 12, 12), minlength=12) for _ in range(1000)])
    cb = np.stack([np.bincount(gb.integers(0, 12, 12), minlength=12) for _ in range(1000)])
    indep = (cb @ sums_b) / (cb @ n)[:, None] - (ca @ sums_a) / (ca @ n)[:, None]
    low, high = np.quantile(indep, [0.025, 0.975], axis=0)
    assert np.all(high - low > 5.0)
    assert np.all(low < 0)  # not significant without pairing


def test_model_identical_to_reference_has_ratio_one_and_is_not_significant():
    rng = np.random.default_rng(2)
    a, labels = _blocked(rng, n_blocks=8, horizons=2)
    a = np.abs(a)
    res = bootstrap({"unicycle": a, "copy": a.copy()}, labels)
    m = res["copy"]
    np.testing.assert_allclose(m.ratio, 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.ratio_ci, 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.diff_ci, 0.0, atol=1e-12)
    assert m.significant.tolist() == [False, False]
    assert m.ratio_interval(1).to_list() == pytest.approx([1.0, 1.0])
    assert res.reference == "unicycle"
    ref = res["unicycle"]
    assert ref.ratio is None and ref.ratio_ci is None and ref.diff_ci is None and ref.significant is None


def test_ratio_is_the_ratio_of_means_and_its_interval_brackets_it():
    rng = np.random.default_rng(4)
    ref, labels = _blocked(rng, n_blocks=20, true_mean=4.0, block_sd=0.5, horizons=2)
    better = 0.5 * ref + rng.normal(0.0, 0.05, ref.shape)
    res = bootstrap({"unicycle": ref, "better": better}, labels)
    m = res["better"]
    np.testing.assert_allclose(m.ratio, better.mean(axis=0) / ref.mean(axis=0))
    assert np.all((m.ratio_ci[:, 0] < m.ratio) & (m.ratio < m.ratio_ci[:, 1]))
    assert np.all(np.abs(m.ratio_ci - 0.5) < 0.05)
    assert m.significant.all() and np.all(m.diff_ci[:, 1] < 0)


def test_compare_matches_the_bootstrap_entry_with_the_same_seed():
    rng = np.random.default_rng(5)
    a, labels = _blocked(rng, n_blocks=10, horizons=2)
    b = a + rng.normal(0.3, 0.2, a.shape)
    c = compare(b, a, labels, draws=300, seed=7)
    r = bootstrap({"a": a, "b": b}, labels, reference="a", draws=300, seed=7)["b"]
    for field in ("mean", "ci", "ratio", "ratio_ci", "diff", "diff_ci", "significant"):
        np.testing.assert_array_equal(getattr(c, field), getattr(r, field))


# --- block labels ---------------------------------------------------------------------------------------


def test_block_labels_uses_days_when_there_are_enough():
    rng = np.random.default_rng(6)
    start = T0 + rng.integers(0, 6 * DAY, size=500)
    labels, kind, n = block_labels(start)
    assert (kind, n) == ("day", 6)
    day = (start - T0) // DAY
    assert np.array_equal(labels, day)  # days numbered in time order from 0
    # Exactly min_days days is enough; one fewer is not.
    five = T0 + np.arange(5) * DAY + 100
    assert block_labels(five)[1:] == ("day", 5)
    assert block_labels(five[:4])[1] == "hour"


def test_block_labels_uses_hours_within_days_otherwise():
    # Two days, windows every 10 s from 08:00 to 11:00 (exclusive): 3 hours a day.
    per_day = T0 + 8 * 3600 + np.arange(0, 3 * 3600, 10)
    start = np.concatenate([per_day, per_day + DAY]).astype(float)
    labels, kind, n = block_labels(start)
    assert (kind, n) == ("hour", 6)
    at = {int(t): lab for t, lab in zip(start, labels)}
    assert at[T0 + 8 * 3600] == at[T0 + 8 * 3600 + 3590]  # same hour
    assert at[T0 + 8 * 3600 + 3590] != at[T0 + 9 * 3600]  # next hour
    assert at[T0 + 8 * 3600] != at[T0 + DAY + 8 * 3600]  # same hour, other day
    assert np.all(np.diff(labels) >= 0) and set(labels.tolist()) == set(range(6))
    # Order of the input does not matter: shuffled starts get the same blocks.
    perm = np.random.default_rng(0).permutation(start.size)
    shuffled, _, _ = block_labels(start[perm])
    assert np.array_equal(shuffled, labels[perm])


def test_blocks_never_straddle_midnight():
    block = 7 * 3600  # does not divide a day
    start = np.array([T0 + DAY - 60, T0 + DAY + 60])
    assert start[0] // block == start[1] // block  # a naive epoch-based cut would merge them
    labels, kind, n = block_labels(start, block_s=block)
    assert kind == "25200s" and n == 2 and labels[0] != labels[1]


# --- unequal block sizes ----------------------------------------------------------------------------------


def test_unequal_blocks_point_estimate_is_the_plain_mean_and_draws_weight_by_windows():
    # Five 1-window blocks at 0 m, five 100-window blocks at 1 m: plain mean 500/505 = 0.990.
    labels = np.concatenate([np.arange(5), np.repeat(np.arange(5, 10), 100)])
    errors = np.where(labels < 5, 0.0, 1.0)[:, None]
    res = bootstrap({"m": errors}, labels, reference=None, draws=2000)
    assert res["m"].mean[0] == pytest.approx(errors.mean())
    assert res["m"].mean[0] != pytest.approx(0.5)  # not the mean of block means
    # A ratio-of-sums draw with at least one big block is >= 100/109; a mean of block means would
    # centre on 0.5.
    assert res["m"].ci[0, 0] > 0.9 and res["m"].ci[0, 1] <= 1.0
    # A constant error gives a zero-width interval whatever the block sizes.
    const = bootstrap({"m": np.full((labels.size, 2), 0.7)}, labels, reference=None)
    np.testing.assert_allclose(const["m"].ci, 0.7, atol=1e-12)


# --- errors --------------------------------------------------------------------------------------------


def test_one_block_is_refused_with_the_count():
    errors = np.ones((50, 2))
    with pytest.raises(ValueError, match=r"1 block.*cannot be computed from one block"):
        bootstrap({"m": errors}, np.zeros(50, dtype=int))


def test_mismatched_shapes_and_nans_are_refused():
    labels = np.repeat(np.arange(5), 20)
    with pytest.raises(ValueError, match=r"'b' have shape \(100, 5\), expected \(100, 6\)"):
        bootstrap({"a": np.ones((100, 6)), "b": np.ones((100, 5))}, labels)
    with pytest.raises(ValueError, match=r"labels must have shape \(100,\).*got \(99,\)"):
        bootstrap({"a": np.ones((100, 6))}, labels[:99])
    with pytest.raises(ValueError, match=r"\(windows, horizons\).*\(100,\)"):
        bootstrap({"a": np.ones(100)}, labels)
    bad = np.ones((100, 6))
    bad[17, 2] = np.nan
    with pytest.raises(UncertaintyError, match=r"'lstm' hold 1 NaN.*window 17"):
        bootstrap({"unicycle": np.ones((100, 6)), "lstm": bad}, labels)
    with pytest.raises(ValueError, match="level"):
        bootstrap({"a": np.ones((100, 6))}, labels, level=95)
    with pytest.raises(ValueError, match="horizons"):
        bootstrap({"a": np.ones((100, 6))}, labels).to_json([5, 10])


# --- reproducibility and JSON ---------------------------------------------------------------------------


def test_same_seed_same_intervals_other_seed_other_intervals():
    rng = np.random.default_rng(8)
    a, labels = _blocked(rng, n_blocks=15, horizons=2)
    errors = {"unicycle": np.abs(a), "m": np.abs(a) * 0.8 + 0.1}
    r1, r2 = bootstrap(errors, labels, seed=3), bootstrap(errors, labels, seed=3)
    r3 = bootstrap(errors, labels, seed=4)
    assert r1.to_json([5, 10]) == r2.to_json([5, 10])
    assert not np.array_equal(r1["m"].ci, r3["m"].ci)


def test_to_json_layout():
    rng = np.random.default_rng(9)
    a, labels = _blocked(rng, n_blocks=6, horizons=2)
    res = bootstrap({"unicycle": np.abs(a), "gru": np.abs(a) + 0.05}, labels, draws=200, kind="day")
    assert isinstance(res, BootstrapResult)
    out = json.loads(json.dumps(res.to_json([5, 30])))
    assert {k: out[k] for k in ("method", "blocks", "n_blocks", "draws", "level", "reference")} == {
        "method": "paired block bootstrap",
        "blocks": "day",
        "n_blocks": 6,
        "draws": 200,
        "level": 0.95,
        "reference": "unicycle",
    }
    gru, ref = out["models"]["gru"], out["models"]["unicycle"]
    assert set(gru["ade_ci_m"]) == {"5", "30"} and len(gru["ade_ci_m"]["5"]) == 2
    assert gru["significant_vs_reference"] == {"5": True, "30": True}
    assert gru["diff_to_reference_ci_m"]["30"] == pytest.approx([0.05, 0.05])
    assert gru["ratio_to_reference"]["5"] == pytest.approx(res["gru"].ratio[0])
    assert set(ref) == {"ade_m", "ade_ci_m"}
    # No reference among the models: no ratio fields anywhere.
    alone = bootstrap({"gru": np.abs(a)}, labels, draws=50).to_json([5, 30])
    assert alone["reference"] is None and set(alone["models"]["gru"]) == {"ade_m", "ade_ci_m"}


def test_interval():
    iv = Interval(-0.2, 0.3)
    assert iv.contains(0.0) and not iv.contains(0.31) and not iv.excludes_zero
    assert Interval(0.1, 0.2).excludes_zero and Interval(-0.2, -0.1).excludes_zero
    assert iv.to_list() == [-0.2, 0.3]
