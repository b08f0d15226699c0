"""Paired block-bootstrap intervals for forecast errors (pure numpy, vectorised).

Evaluation windows overlap heavily (240 s windows sliding 10 s) and a day's errors are correlated, so
a window-level bootstrap would claim far too much precision. The intervals here resample whole
*blocks* of windows instead:

- :func:`block_labels` groups windows by the UTC day of their start time when there are at least
  ``min_days`` distinct days, else into non-overlapping ``block_s`` slices (default 1 h) of start time
  within each day;
- :func:`bootstrap` draws ``n_blocks`` blocks with replacement, ``draws`` times. With block error sums
  ``S[b]`` and window counts ``n[b]``, one draw that picks block ``b`` ``c[b]`` times has mean
  ``sum_b c[b] S[b] / sum_b c[b] n[b]`` (a ratio of sums, so unequal block sizes are weighted by their
  windows, and the point estimate is the plain mean over windows). The counts ``c`` form one
  ``(draws, n_blocks)`` matrix that is applied to every model and horizon by a single matrix product:
  the resampling is PAIRED, which is what makes model-vs-reference differences and ratios sharp
  (a constant 0.1 m gap has the interval ``[0.1, 0.1]`` however much the blocks vary);
- intervals are percentile intervals of the draws at ``level`` (``(1 - level) / 2`` each side);
- :func:`compare` is the two-model case ("model vs strongest baseline").

Errors are per-window ADE [m] (mean over the window's robots), ``(windows, horizons)`` per model;
the point estimate equals the ADE when every window has the same number of robots.
Input errors raise :class:`UncertaintyError`, a :class:`ValueError` (and a
:class:`~pincode.core.errors.DataError`, so the CLI prints its message).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pincode.core.errors import DataError

DAY_S = 86400


class UncertaintyError(DataError, ValueError):
    """Inputs the bootstrap cannot use: mismatched shapes, NaNs, fewer than two blocks."""


@dataclass(frozen=True)
class Interval:
    """A closed interval ``[low, high]`` (same unit as the quantity it bounds)."""

    low: float
    """Lower end."""
    high: float
    """Upper end."""

    def contains(self, x: float) -> bool:
        """Whether ``low <= x <= high``."""
        return bool(self.low <= x <= self.high)

    @property
    def excludes_zero(self) -> bool:
        """Whether 0 lies outside the interval (a difference interval that does is *significant*)."""
        return bool(self.low > 0 or self.high < 0)

    def to_list(self) -> list[float]:
        """``[low, high]`` as plain floats (JSON-ready)."""
        return [float(self.low), float(self.high)]


@dataclass(frozen=True)
class ModelBootstrap:
    """One model's bootstrap summary over ``H`` horizon columns.

    The ``ratio*``, ``diff*`` and ``significant`` fields are None for the reference itself and when
    there is no reference.
    """

    mean: np.ndarray
    """``(H,)`` point estimate [m]: the plain mean of the per-window errors."""
    ci: np.ndarray
    """``(H, 2)`` percentile interval of the mean [m], columns ``low, high``."""
    ratio: np.ndarray | None
    """``(H,)`` ``mean / reference mean`` (nan where the reference mean is 0)."""
    ratio_ci: np.ndarray | None
    """``(H, 2)`` percentile interval of the paired ratio."""
    diff: np.ndarray | None
    """``(H,)`` ``mean - reference mean`` [m]; negative is better than the reference."""
    diff_ci: np.ndarray | None
    """``(H, 2)`` percentile interval of the paired difference [m]."""
    significant: np.ndarray | None
    """``(H,)`` bool: the difference interval excludes 0."""

    def ade_interval(self, column: int) -> Interval:
        """The interval of the mean at horizon column ``column``."""
        return Interval(float(self.ci[column, 0]), float(self.ci[column, 1]))

    def ratio_interval(self, column: int) -> Interval:
        """The ratio interval at ``column``; :class:`UncertaintyError` without a reference."""
        return Interval(*map(float, _need(self.ratio_ci, "ratio")[column]))

    def diff_interval(self, column: int) -> Interval:
        """The difference interval [m] at ``column``; :class:`UncertaintyError` without a reference."""
        return Interval(*map(float, _need(self.diff_ci, "difference")[column]))


@dataclass(frozen=True)
class BootstrapResult:
    """Paired block-bootstrap summaries of several models scored on the same windows."""

    kind: str
    """What a block is: ``"day"``, ``"hour"``, ``"<block_s>s"``, or what the caller named it."""
    n_blocks: int
    """Number of blocks resampled (each draw picks this many, with replacement)."""
    draws: int
    """Number of bootstrap draws."""
    level: float
    """Coverage of the intervals, e.g. 0.95."""
    reference: str | None
    """The model ratios and differences are taken against; None when absent or not asked for."""
    models: dict[str, ModelBootstrap]
    """Per model name, in input order."""

    def __getitem__(self, name: str) -> ModelBootstrap:
        return self.models[name]

    def to_json(self, horizons: list[int]) -> dict:
        """A JSON-ready dict; ``horizons`` [s] name the ``H`` columns (keys are their strings).

        ``{"method", "blocks", "n_blocks", "draws", "level", "reference", "models": {name: {"ade_m",
        "ade_ci_m", "ratio_to_reference", "ratio_to_reference_ci", "diff_to_reference_m",
        "diff_to_reference_ci_m", "significant_vs_reference"}}}``, each a ``{"<h>": value}`` map;
        the reference fields are left out for the reference itself and when there is none.
        """
        keys = [str(int(h)) if float(h).is_integer() else str(h) for h in horizons]
        models = {}
        for name, m in self.models.items():
            if len(keys) != m.mean.shape[0]:
                raise UncertaintyError(
                    f"to_json got {len(keys)} horizons {list(horizons)} for {m.mean.shape[0]} error columns"
                )
            entry = {"ade_m": _by_key(keys, m.mean), "ade_ci_m": _by_key(keys, m.ci)}
            if m.ratio is not None:
                # bootstrap() sets the ratio, diff and significant fields together or leaves all None
                assert m.ratio_ci is not None and m.diff is not None and m.diff_ci is not None
                assert m.significant is not None
                entry["ratio_to_reference"] = _by_key(keys, m.ratio)
                entry["ratio_to_reference_ci"] = _by_key(keys, m.ratio_ci)
                entry["diff_to_reference_m"] = _by_key(keys, m.diff)
                entry["diff_to_reference_ci_m"] = _by_key(keys, m.diff_ci)
                entry["significant_vs_reference"] = {k: bool(s) for k, s in zip(keys, m.significant)}
            models[name] = entry
        return {
            "method": "paired block bootstrap",
            "blocks": self.kind,
            "n_blocks": self.n_blocks,
            "draws": self.draws,
            "level": self.level,
            "reference": self.reference,
            "models": models,
        }


def block_labels(start_s: np.ndarray, min_days: int = 5, block_s: float = 3600) -> tuple[np.ndarray, str, int]:
    """Block label of each window from its start time.

    Args:
        start_s: ``(W,)`` window start times [s since the epoch, UTC], int or float.
        min_days: resample whole UTC days when there are at least this many distinct days.
        block_s: otherwise, the length of the time blocks [s]; blocks are cut within each UTC day
            (a block never straddles midnight, even when ``block_s`` does not divide a day).

    Returns:
        ``(labels, kind, n_blocks)``: ``labels`` ``(W,)`` int64 in ``0 .. n_blocks - 1``, numbered in
        time order; ``kind`` is ``"day"``, ``"hour"`` (``block_s == 3600``) or ``f"{block_s}s"``.

    Raises:
        UncertaintyError: ``start_s`` not 1-D, empty or not finite; ``min_days < 1``; ``block_s <= 0``.
    """
    start = np.asarray(start_s)
    if start.ndim != 1 or start.size == 0:
        raise UncertaintyError(
            f"start_s must be a non-empty 1-D array of window start times [s], got shape {start.shape}"
        )
    if not np.issubdtype(start.dtype, np.number) or not np.all(np.isfinite(start)):
        raise UncertaintyError("start_s must hold finite numbers (seconds since the epoch, UTC)")
    if min_days < 1:
        raise UncertaintyError(f"min_days must be at least 1, got {min_days}")
    if not block_s > 0:
        raise UncertaintyError(f"block_s must be positive [s], got {block_s}")
    day = np.floor_divide(start, DAY_S).astype(np.int64)
    days, day_labels = np.unique(day, return_inverse=True)
    if days.size >= min_days:
        return day_labels.astype(np.int64), "day", int(days.size)
    # Within-day slice index; (day, slice) pairs sorted lexicographically keep time order.
    piece = np.floor_divide(start - day * DAY_S, block_s).astype(np.int64)
    pairs, labels = np.unique(np.stack([day, piece], axis=1), axis=0, return_inverse=True)
    kind = "hour" if block_s == 3600 else f"{int(block_s) if float(block_s).is_integer() else block_s}s"
    return labels.reshape(-1).astype(np.int64), kind, int(pairs.shape[0])


def bootstrap(
    errors: dict[str, np.ndarray],
    labels: np.ndarray,
    reference: str | None = "unicycle",
    draws: int = 1000,
    level: float = 0.95,
    seed: int = 0,
    *,
    kind: str = "block",
) -> BootstrapResult:
    """Paired block-bootstrap intervals of each model's mean error, and against a reference.

    Args:
        errors: per model name, ``(W, H)`` per-window errors [m] (window ``w``, horizon column ``h``);
            every model on the same ``W`` windows in the same order.
        labels: ``(W,)`` block of each window (any values; e.g. from :func:`block_labels`).
        reference: model the ratios and differences are taken against; ignored (no ratios) when
            None or not among ``errors``.
        draws: number of bootstrap draws.
        level: interval coverage in ``(0, 1)``.
        seed: seed of ``np.random.default_rng``; the draw matrix depends only on ``seed``, ``draws``
            and the number of blocks, so the same seed gives the same draws to every call.
        kind: what a block is, recorded in the result (pass the ``kind`` from :func:`block_labels`).

    Returns:
        :class:`BootstrapResult`, one :class:`ModelBootstrap` per model.

    Raises:
        UncertaintyError: no models; an array not 2-D or not ``(W, H)`` like the others; ``labels``
            not ``(W,)``; NaN or infinite errors; fewer than 2 blocks; bad ``draws`` or ``level``.
    """
    names, stacked, inverse, n_blocks = _check(errors, labels, draws, level)
    ref = reference if reference in errors else None
    w, m, h = stacked.shape
    # Block sums S (B, M*H) and window counts n (B,): sort windows by block, reduce each run.
    order = np.argsort(inverse, kind="stable")
    counts = np.bincount(inverse, minlength=n_blocks).astype(np.float64)
    starts = np.concatenate([[0], np.cumsum(counts[:-1])]).astype(np.int64)
    sums = np.add.reduceat(stacked.reshape(w, m * h)[order], starts, axis=0)
    # Draw matrix C (draws, B): how often each block is picked when drawing B blocks with replacement.
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, n_blocks, size=(draws, n_blocks))
    rows = np.arange(draws)[:, None] * n_blocks
    times = np.bincount((picks + rows).ravel(), minlength=draws * n_blocks).reshape(draws, n_blocks)
    times = times.astype(np.float64)
    means = ((times @ sums) / (times @ counts)[:, None]).reshape(draws, m, h)  # (D, M, H)
    point = (sums.sum(axis=0) / w).reshape(m, h)
    q = np.array([(1 - level) / 2, 1 - (1 - level) / 2])
    ci = np.moveaxis(np.quantile(means, q, axis=0), 0, -1)  # (M, H, 2)
    ratio: np.ndarray | None = None
    ratio_ci: np.ndarray | None = None
    diff: np.ndarray | None = None
    diff_ci: np.ndarray | None = None
    if ref is not None:
        r = names.index(ref)
        with np.errstate(divide="ignore", invalid="ignore"):  # a reference mean of 0 gives nan/inf
            ratio = point / point[r]
            ratio_ci = np.moveaxis(np.quantile(means / means[:, r : r + 1], q, axis=0), 0, -1)
        diff = point - point[r]
        diff_ci = np.moveaxis(np.quantile(means - means[:, r : r + 1], q, axis=0), 0, -1)
    models = {}
    for i, name in enumerate(names):
        if ratio is None or name == ref:
            models[name] = ModelBootstrap(point[i], ci[i], None, None, None, None, None)
        else:
            assert ratio_ci is not None and diff is not None and diff_ci is not None  # set with ratio above
            sig = (diff_ci[i, :, 0] > 0) | (diff_ci[i, :, 1] < 0)
            models[name] = ModelBootstrap(point[i], ci[i], ratio[i], ratio_ci[i], diff[i], diff_ci[i], sig)
    return BootstrapResult(kind=kind, n_blocks=n_blocks, draws=draws, level=level, reference=ref, models=models)


def compare(
    errors_a: np.ndarray,
    errors_b: np.ndarray,
    labels: np.ndarray,
    draws: int = 1000,
    level: float = 0.95,
    seed: int = 0,
) -> ModelBootstrap:
    """Model ``a`` against model ``b`` on the same windows (e.g. a model vs the strongest baseline).

    Args:
        errors_a, errors_b: ``(W, H)`` per-window errors [m] of the two models.
        labels, draws, level, seed: as in :func:`bootstrap`; the same seed gives the same draws.

    Returns:
        ``a``'s :class:`ModelBootstrap` with ``b`` as the reference: ``diff`` / ``diff_ci`` of
        ``a - b`` [m], ``ratio`` / ``ratio_ci`` of ``a / b``, ``significant`` where the difference
        interval excludes 0.
    """
    result = bootstrap({"a": errors_a, "b": errors_b}, labels, reference="b", draws=draws, level=level, seed=seed)
    return result.models["a"]


def _check(
    errors: dict[str, np.ndarray], labels: np.ndarray, draws: int, level: float
) -> tuple[list[str], np.ndarray, np.ndarray, int]:
    """Validated ``(names, errors (W, M, H) float64, block index (W,), n_blocks)``."""
    if not errors:
        raise UncertaintyError("no models given: errors must map at least one model name to a (W, H) array")
    if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
        raise UncertaintyError(f"draws must be a positive integer, got {draws!r}")
    if not 0 < level < 1:
        raise UncertaintyError(f"level must lie strictly between 0 and 1, got {level}")
    names = list(errors)
    arrays = [np.asarray(errors[n], dtype=np.float64) for n in names]
    shape = arrays[0].shape
    for name, a in zip(names, arrays):
        if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
            raise UncertaintyError(
                f"errors of model {name!r} must be a non-empty (windows, horizons) array, got shape {a.shape}"
            )
        if a.shape != shape:
            raise UncertaintyError(
                f"errors of model {name!r} have shape {a.shape}, expected {shape} like "
                f"{names[0]!r}: every model must be scored on the same windows and horizons"
            )
        bad = ~np.isfinite(a)
        if bad.any():
            raise UncertaintyError(
                f"errors of model {name!r} hold {int(bad.sum())} NaN or infinite values "
                f"(first at window {int(np.argwhere(bad)[0, 0])}); drop or fix those windows"
            )
    lab = np.asarray(labels)
    if lab.shape != (shape[0],):
        raise UncertaintyError(f"labels must have shape ({shape[0]},), one block per window, got {lab.shape}")
    if lab.dtype.kind == "f" and np.isnan(lab).any():
        raise UncertaintyError("labels hold NaN: every window needs a block")
    _, inverse = np.unique(lab, return_inverse=True)
    n_blocks = int(inverse.max()) + 1
    if n_blocks < 2:
        raise UncertaintyError(
            f"the windows fall in {n_blocks} block: a block-bootstrap interval cannot be "
            "computed from one block; use more days or shorter blocks (block_s)"
        )
    return names, np.stack(arrays, axis=1), inverse.reshape(-1), n_blocks


def _by_key(keys: list[str], values: np.ndarray) -> dict:
    """``{key: float}`` for ``(H,)`` values, ``{key: [low, high]}`` for ``(H, 2)``."""
    if values.ndim == 1:
        return {k: float(v) for k, v in zip(keys, values)}
    return {k: [float(lo), float(hi)] for k, (lo, hi) in zip(keys, values)}


def _need(values: np.ndarray | None, what: str) -> np.ndarray:
    if values is None:
        raise UncertaintyError(f"no {what} interval: this model is the reference, or there is no reference")
    return values
