"""Unit sanity checks of one source file: evidence summed chunk by chunk, one verdict at the file's end.

Row rules judge a row alone; a file in the wrong units breaks them on most of its rows (or, worse,
on none), and its quarantined rows would count against the whole run's thresholds. These checks
look at the whole file (memory: counters only) and reject it under a named file rule, with the
evidence in the reason, so the other files of the run are ingested as usual:

``file_ts_not_seconds``
    more than half of the ``ts`` values given as numbers are at least :data:`EPOCH_MS_FROM` (1e11 s
    after 1970 is the year 5138): epoch milliseconds (1e11..1e14), microseconds (1e14..1e17) or
    nanoseconds, not seconds.
``file_xy_not_metres``
    of the *moving steps* (consecutive records of one robot :data:`STEP_MIN_S`..:data:`STEP_MAX_S`
    apart whose position changed), at least :data:`SPEED_SHARE` are faster than
    :data:`SPEED_FACTOR` x ``max_abs_v_mps`` (30 m/s by default): positions in millimetres or
    centimetres. The two steps around a *spike* (a record far from both neighbours while they
    agree: one corrupt row, a sentinel ``x = 1e6``, a localisation jump) are not counted; the row
    rules deal with it. When only the site's ``max_abs_v_mps`` itself is crossed that often, the
    file is kept with a warning.
``file_theta_not_radians``
    at least :data:`THETA_OUTSIDE_SHARE` of the headings have ``|theta| > 2 pi + 0.1`` rad (no
    wrapped radian can) **and** at least :data:`TURN_SHARE` of the heading changes between
    consecutive records (steps as above, ``|dtheta| > 0.01``) turn faster than
    ``max_abs_omega_radps`` without being a 2 pi wrap (``|dtheta|`` within 0.5 rad of 2 pi k) or a
    spike (a heading that comes at least halfway back at the next record): degrees. Unwrapped
    radians (a heading that keeps counting turns, ``theta = 40``) are continuous and pass the
    second test: they are kept, wrapped, with a warning.

The ``ts`` check comes first (a wrong time unit makes every speed wrong), then positions, then
headings; the first that fails rejects the file. Steps are taken within a chunk
(``IngestConfig.chunk_rows`` rows, sorted by robot and time there), so a step across two chunks is
not counted. ``IngestConfig.unit_checks = false`` turns the checks off.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

EPOCH_MS_FROM = 1e11
"""Epoch values [s] from here up cannot be seconds of a real log: milliseconds (or finer)."""
STEP_MIN_S = 0.2
"""Shortest time between two records of a robot that counts as a step [s] (closer: near-duplicates)."""
STEP_MAX_S = 10.0
"""Longest time between two records of a robot that counts as a step [s] (longer: a gap)."""
SPEED_FACTOR = 10.0
"""A step faster than this many times ``max_abs_v_mps`` is impossible for any unit slip short of mm or cm."""
SPEED_SHARE = 0.10
"""Share of moving steps that must be impossible for the file to be rejected (or, at 1x, warned)."""
THETA_SLACK_RAD = 0.1
"""Headings beyond ``2 pi`` plus this [rad] cannot be wrapped radians."""
THETA_OUTSIDE_SHARE = 0.10
"""Share of headings beyond ``2 pi + THETA_SLACK_RAD`` that makes the file suspect."""
TURN_MIN_RAD = 0.01
"""A step whose heading changes by more than this [rad, as read] is a heading change."""
TURN_SHARE = 0.01
"""Share of heading changes faster than ``max_abs_omega_radps`` (not a 2 pi wrap) that rejects a suspect file."""
WRAP_TOLERANCE_RAD = 0.5
"""A heading change within this of a nonzero multiple of 2 pi [rad] is taken as the source wrapping."""
MIN_STEPS = 10
"""Fewer moving steps (or heading changes) than this are no evidence either way."""


@dataclasses.dataclass
class UnitEvidence:
    """Counters over one file's chunks (:meth:`add`); :func:`verdict` judges them."""

    ts_numbers: int = 0
    """Finite ``ts`` values given as epoch numbers."""
    ts_big: dict[str, int] = dataclasses.field(
        default_factory=lambda: {"milliseconds": 0, "microseconds": 0, "nanoseconds": 0}
    )
    """Of ``ts_numbers``: values >= 1e11, 1e14, 1e17 (each in its own band)."""
    ts_example: float | None = None
    """The first epoch value >= :data:`EPOCH_MS_FROM` seen."""
    headings: int = 0
    """Finite headings."""
    headings_outside: int = 0
    """Of ``headings``: ``|theta| > 2 pi + THETA_SLACK_RAD``."""
    heading_max_abs: float = 0.0
    """Largest finite ``|theta|`` as read."""
    moving_steps: int = 0
    steps_over_limit: int = 0
    """Moving steps faster than ``max_abs_v_mps``."""
    steps_impossible: int = 0
    """Moving steps faster than ``SPEED_FACTOR * max_abs_v_mps``."""
    fastest_step_mps: float = 0.0
    turns: int = 0
    """Steps whose heading changed by more than :data:`TURN_MIN_RAD`."""
    turns_impossible: int = 0
    """Of ``turns``: faster than ``max_abs_omega_radps`` and not a 2 pi wrap."""

    def add(
        self,
        frame: pd.DataFrame,
        theta_raw: np.ndarray,
        ts_number: np.ndarray,
        max_abs_v_mps: float,
        max_abs_omega_radps: float,
    ) -> None:
        """Count one parsed chunk (``frame``, ``theta_raw``, ``ts_number`` of a ``ParsedChunk``)."""
        numbers = np.abs(ts_number[np.isfinite(ts_number)])
        self.ts_numbers += int(numbers.size)
        bands = (("milliseconds", EPOCH_MS_FROM, 1e14), ("microseconds", 1e14, 1e17), ("nanoseconds", 1e17, math.inf))
        for name, lo, hi in bands:
            self.ts_big[name] += int(((numbers >= lo) & (numbers < hi)).sum())
        if self.ts_example is None and (numbers >= EPOCH_MS_FROM).any():
            self.ts_example = float(numbers[numbers >= EPOCH_MS_FROM][0])
        finite = np.abs(theta_raw[np.isfinite(theta_raw)])
        self.headings += int(finite.size)
        self.headings_outside += int((finite > 2 * math.pi + THETA_SLACK_RAD).sum())
        if finite.size:
            self.heading_max_abs = max(self.heading_max_abs, float(finite.max()))
        self._add_steps(frame, theta_raw, max_abs_v_mps, max_abs_omega_radps)

    def _add_steps(self, frame: pd.DataFrame, theta_raw: np.ndarray, max_v: float, max_omega: float) -> None:
        ts_us = frame["ts"].to_numpy(dtype="datetime64[us]", na_value=np.datetime64("NaT")).astype(np.int64)
        x, y = frame["x"].to_numpy(dtype=np.float64), frame["y"].to_numpy(dtype=np.float64)
        ok = ~frame["ts"].isna().to_numpy() & np.isfinite(x) & np.isfinite(y) & frame["robot_id"].notna().to_numpy()
        if ok.sum() < 2:
            return
        codes = pd.factorize(frame["robot_id"].to_numpy()[ok])[0]
        t, x, y, theta = ts_us[ok], x[ok], y[ok], theta_raw[ok]
        dc = np.diff(codes)
        if not ((dc > 0) | ((dc == 0) & (np.diff(t) >= 0))).all():  # files usually come sorted: no sort then
            order = np.lexsort((t, codes))
            codes, t, x, y, theta = codes[order], t[order], x[order], y[order], theta[order]
        dt_s = np.diff(t) / 1e6
        step = (codes[1:] == codes[:-1]) & (dt_s >= STEP_MIN_S) & (dt_s <= STEP_MAX_S)
        per_s = np.where(step, dt_s, 1.0)
        dist = np.hypot(np.diff(x), np.diff(y))
        moving = step & (dist > 0)
        speed = np.where(moving, dist / per_s, 0.0)
        skip = np.hypot(x[2:] - x[:-2], y[2:] - y[:-2]) / np.maximum((t[2:] - t[:-2]) / 1e6, STEP_MIN_S)
        self.moving_steps += int(moving.sum())
        self.steps_over_limit += int(_persistent(speed > max_v, skip <= max_v).sum())
        impossible = _persistent(speed > SPEED_FACTOR * max_v, skip <= SPEED_FACTOR * max_v)
        self.steps_impossible += int(impossible.sum())
        if impossible.any():
            self.fastest_step_mps = max(self.fastest_step_mps, float(speed[impossible].max()))
        with np.errstate(invalid="ignore"):
            turn = np.abs(np.diff(theta))
            turning = step & np.isfinite(turn) & (turn > TURN_MIN_RAD)
            k = np.round(turn / (2 * math.pi))
            wrap = (k >= 1) & (np.abs(turn - k * 2 * math.pi) < WRAP_TOLERANCE_RAD)
            fast = turning & ~wrap & (turn > max_omega * per_s)
            back = np.abs(theta[2:] - theta[:-2]) < np.minimum(turn[:-1], turn[1:]) / 2  # came halfway back
        self.turns += int(turning.sum())
        self.turns_impossible += int(_persistent(fast, back).sum())


def _persistent(fast: np.ndarray, returns: np.ndarray) -> np.ndarray:
    """``fast`` (per step) without the two steps around a *spike*: a record that is reached by a fast
    step and left by one while its neighbours agree (``returns``, per interior record), as one
    corrupt row or localisation jump makes. A unit slip moves every record, so its steps stay."""
    spike = fast[:-1] & fast[1:] & returns
    out = fast.copy()
    out[:-1] &= ~spike
    out[1:] &= ~spike
    return out


@dataclasses.dataclass(frozen=True)
class Verdict:
    """What the checks decided for one file."""

    rejected: tuple[str, str] | None
    """``(rule, detail)`` when the file is rejected whole, else None."""
    warnings: tuple[str, ...]
    """Evidence that did not reject the file but that its owner should see."""


def _share(part: int, whole: int) -> str:
    return f"{part} of {whole} ({part / whole:.1%})"


def verdict(evidence: UnitEvidence, max_abs_v_mps: float, max_abs_omega_radps: float) -> Verdict:
    """Judge a file's evidence (see the module docstring for the rules and their order)."""
    e = evidence
    warnings: list[str] = []
    big = sum(e.ts_big.values())
    if e.ts_numbers and big * 2 > e.ts_numbers:
        unit = max(e.ts_big, key=lambda name: e.ts_big[name])
        return Verdict(
            (
                "file_ts_not_seconds",
                f"ts: {_share(big, e.ts_numbers)} epoch values are >= {EPOCH_MS_FROM:.0e} (e.g. {e.ts_example:.0f}, "
                f"which as seconds is after the year 5000): they look like epoch {unit}; ts given as a number "
                "must be epoch seconds (docs/input-format.md)",
            ),
            (),
        )
    if e.moving_steps >= MIN_STEPS:
        limit = SPEED_FACTOR * max_abs_v_mps
        if e.steps_impossible >= SPEED_SHARE * e.moving_steps:
            return Verdict(
                (
                    "file_xy_not_metres",
                    f"x, y: {_share(e.steps_impossible, e.moving_steps)} moving steps between consecutive records "
                    f"of a robot are faster than {SPEED_FACTOR:g} x max_abs_v_mps = {limit:g} m/s (fastest "
                    f"{e.fastest_step_mps:.4g} m/s): positions look like millimetres or centimetres; x and y must "
                    "be metres (docs/input-format.md)",
                ),
                (),
            )
        if e.steps_over_limit >= SPEED_SHARE * e.moving_steps:
            warnings.append(
                f"x, y: {_share(e.steps_over_limit, e.moving_steps)} moving steps are faster than max_abs_v_mps "
                f"{max_abs_v_mps:g} m/s (fastest {e.fastest_step_mps:.4g} m/s): are positions in metres?"
            )
    if e.headings and e.headings_outside >= THETA_OUTSIDE_SHARE * e.headings:
        outside = (
            f"theta: {_share(e.headings_outside, e.headings)} headings have |theta| > 2 pi + {THETA_SLACK_RAD:g} rad "
            f"(largest {e.heading_max_abs:.4g})"
        )
        if e.turns >= MIN_STEPS and e.turns_impossible >= TURN_SHARE * e.turns:
            return Verdict(
                (
                    "file_theta_not_radians",
                    f"{outside}, and {_share(e.turns_impossible, e.turns)} heading changes between consecutive "
                    f"records turn faster than max_abs_omega_radps {max_abs_omega_radps:g} rad/s: headings look "
                    "like degrees; theta must be radians (docs/input-format.md)",
                ),
                tuple(warnings),
            )
        why = (
            f"but only {e.turns} heading changes, too few to tell degrees from unwrapped radians"
            if e.turns < MIN_STEPS
            else f"but the heading turns no faster than max_abs_omega_radps {max_abs_omega_radps:g} rad/s"
        )
        warnings.append(
            f"{outside}, {why}: read as unwrapped radians and wrapped to (-pi, pi]; if these are degrees, "
            "convert them to radians"
        )
    return Verdict(None, tuple(warnings))
