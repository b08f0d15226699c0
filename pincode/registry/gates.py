"""The ADE gate: should a freshly trained challenger replace the champion? (issue 7; docs/operations.md)

A pure decision. Every input is a plain number taken from an evaluation on the *new month's
validation windows*; nothing here talks to MLflow. The challenger is promoted only if all hold:

1. its ADE at ``horizon_s`` is below ``max_ade_m`` (an absolute limit, metres);
2. it beats the unicycle baseline on the same windows by ``unicycle_margin`` (a fraction):
   ``ade < unicycle_ade * (1 - unicycle_margin)``;
3. if a champion exists, it beats the champion *re-evaluated on the same windows* (same dataset
   id) by ``champion_margin``: ``ade < champion_ade * (1 - champion_margin)``.

Inequalities are strict, so a tie fails. Any NaN, infinity, negative or missing number, or a
champion whose ADE comes from other windows, fails closed: the verdict is ``reject`` with a
reason that says which check failed. :func:`decide` never raises on bad evidence.

:func:`judge` builds the evidence from the evaluation JSONs of a retrain (challenger and re-evaluated
champion), decides, and returns the ``gate.*`` tags the flow writes to the registry and the run.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

from pincode.core.config import require

Verdict = Literal["promote", "reject"]
REFERENCES = ("unicycle", "calibrated_unicycle", "strongest_unicycle")
CALIBRATED = ("calibrated_unicycle", "calibrated_unicycle_per_robot")


@dataclass(frozen=True)
class GateConfig:
    """Thresholds of the ADE gate (profile table ``[gates]``)."""

    horizon_s: int = 60
    """Horizon whose ADE is gated [s]; must be one of the evaluated horizons."""

    max_ade_m: float = 5.0
    """Absolute limit: the challenger's ADE at ``horizon_s`` must be below this [m]."""

    unicycle_margin: float = 0.0
    """Fraction in [0, 1) by which the challenger must beat the reference baseline (0 = just below it).
    Never negative: a gate that accepts a model worse than the unicycle is not a gate."""

    champion_margin: float = 0.0
    """Fraction by which the challenger must beat the re-evaluated champion (0 = just below it)."""

    reference: str = "unicycle"
    """The baseline of check 2: ``unicycle`` (raw odometry) or ``calibrated_unicycle`` (the stronger of
    ``calibrated_unicycle`` and ``calibrated_unicycle_per_robot`` on the same windows: the bar a
    fleet engineer gets in seconds, :func:`reference_ade`) or ``strongest_unicycle`` (the strongest of
    all three: on known-at-t0 references the odometry calibration makes the unicycle worse, so the
    calibrated rows alone would be a lower bar than the plain one)."""

    def __post_init__(self) -> None:
        require(
            isinstance(self.horizon_s, int) and self.horizon_s > 0,
            f"gates.horizon_s must be a positive integer of seconds, got {self.horizon_s!r}",
        )
        require(
            _finite(self.max_ade_m) and self.max_ade_m > 0,
            f"gates.max_ade_m must be a positive number of metres, got {self.max_ade_m!r}",
        )
        require(
            _finite(self.unicycle_margin) and 0.0 <= self.unicycle_margin < 1.0,
            f"gates.unicycle_margin must be a fraction in [0, 1), got {self.unicycle_margin!r}",
        )
        require(
            self.reference in REFERENCES,
            f"gates.reference must be one of {', '.join(REFERENCES)}, got {self.reference!r}",
        )
        require(
            _finite(self.champion_margin) and 0.0 <= self.champion_margin < 1.0,
            f"gates.champion_margin must be a fraction in [0, 1), got {self.champion_margin!r}",
        )


@dataclass(frozen=True)
class GateEvidence:
    """What the gate looks at, all measured on one dataset's validation windows."""

    dataset_id: str
    """Dataset whose validation windows the challenger and unicycle were evaluated on."""

    challenger_ade_m: float | None
    """Challenger's ADE at the gated horizon [m]; None if the metric is missing."""

    unicycle_ade_m: float | None
    """Unicycle baseline's ADE at the gated horizon on the same windows [m]."""

    champion_version: str | None = None
    """Registry version of the current champion; None on the very first run."""

    champion_ade_m: float | None = None
    """Champion's ADE re-evaluated at the gated horizon [m]; None if missing or not re-evaluated."""

    champion_dataset_id: str | None = None
    """Dataset the champion was re-evaluated on; must equal ``dataset_id``."""

    reference: str = "unicycle"
    """Name of the baseline whose ADE is ``unicycle_ade_m`` (for the reason line)."""


@dataclass(frozen=True)
class GateDecision:
    """The verdict, a one-line human reason, and the numbers behind it (for registry tags)."""

    verdict: Verdict
    reason: str
    checks: dict[str, bool] = field(default_factory=dict)
    """Each check's outcome: ``absolute``, ``unicycle``, ``champion`` (only the ones that ran)."""

    @property
    def promote(self) -> bool:
        return self.verdict == "promote"

    def tags(self) -> dict[str, str]:
        """Registry tags ``gate.verdict``, ``gate.reason`` and one ``gate.check.<name>`` per check."""
        out = {"gate.verdict": self.verdict, "gate.reason": self.reason}
        out.update({f"gate.check.{k}": str(v).lower() for k, v in self.checks.items()})
        return out


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _bad_number(name: str, value: Any) -> str | None:
    """Why ``value`` cannot be used as an ADE, or None if it can."""
    if value is None:
        return f"{name} is missing"
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return f"{name} is not a number ({value!r})"
    if math.isnan(value):
        return f"{name} is NaN"
    if math.isinf(value):
        return f"{name} is infinite"
    if value < 0:
        return f"{name} is negative ({value})"
    return None


def decide(evidence: GateEvidence, config: GateConfig) -> GateDecision:
    """Gate a challenger: ``promote`` only if every check passes; otherwise ``reject`` (fail closed).

    Returns a :class:`GateDecision` whose ``reason`` names the first failing check with the
    numbers, or summarises all passed checks. Never raises for bad evidence.
    """
    h = config.horizon_s
    checks: dict[str, bool] = {}
    ade = evidence.challenger_ade_m
    ref = evidence.reference
    for name, value in (("challenger ADE", ade), (f"{ref} ADE", evidence.unicycle_ade_m)):
        problem = _bad_number(f"{name}@{h}s", value)
        if problem:
            return GateDecision("reject", f"fail closed: {problem}", checks)
    assert ade is not None and evidence.unicycle_ade_m is not None

    checks["absolute"] = ade < config.max_ade_m
    if not checks["absolute"]:
        return GateDecision("reject", f"ADE@{h}s {ade:.4f} m is not below the limit {config.max_ade_m:.4f} m", checks)

    uni_bar = evidence.unicycle_ade_m * (1.0 - config.unicycle_margin)
    checks["unicycle"] = ade < uni_bar
    if not checks["unicycle"]:
        return GateDecision(
            "reject",
            f"ADE@{h}s {ade:.4f} m is not below {ref} {evidence.unicycle_ade_m:.4f} m "
            f"by margin {config.unicycle_margin:.0%} (bar {uni_bar:.4f} m)",
            checks,
        )

    passed = f"ADE@{h}s {ade:.4f} m < limit {config.max_ade_m:.4f} m and < {ref} bar {uni_bar:.4f} m"
    if evidence.champion_version is None:
        return GateDecision("promote", f"first champion: {passed}", checks)

    v = evidence.champion_version
    problem = _bad_number(f"champion v{v} ADE@{h}s", evidence.champion_ade_m)
    if problem:
        return GateDecision("reject", f"fail closed: {problem}", checks)
    if evidence.champion_dataset_id != evidence.dataset_id:
        return GateDecision(
            "reject",
            f"fail closed: champion v{v} was evaluated on dataset {evidence.champion_dataset_id!r}, "
            f"not on the challenger's {evidence.dataset_id!r}",
            checks,
        )
    assert evidence.champion_ade_m is not None
    champ_bar = evidence.champion_ade_m * (1.0 - config.champion_margin)
    checks["champion"] = ade < champ_bar
    if not checks["champion"]:
        return GateDecision(
            "reject",
            f"ADE@{h}s {ade:.4f} m is not below champion v{v} {evidence.champion_ade_m:.4f} m "
            f"by margin {config.champion_margin:.0%} (bar {champ_bar:.4f} m)",
            checks,
        )
    return GateDecision("promote", f"beats champion v{v} ({evidence.champion_ade_m:.4f} m): {passed}", checks)


def ade_at(report: Mapping[str, Any], model: str, horizon_s: int) -> float | None:
    """ADE [m] of ``model`` at ``horizon_s`` from an evaluation JSON (docs/evaluation.md), or None if absent.

    Tolerates a missing model, a missing horizon or a null value (the gate then fails closed);
    a non-numeric value is returned as NaN so that :func:`decide` rejects it.
    """
    try:
        value = report["models"][model]["ade_m"][str(horizon_s)]
    except (KeyError, TypeError):
        return None
    if value is None:
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def reference_ade(report: Mapping[str, Any], config: GateConfig) -> tuple[str, float | None]:
    """``(name, ADE [m])`` of the gate's reference baseline at ``config.horizon_s`` in an evaluation JSON.

    ``reference = "calibrated_unicycle"``: the lower of the two calibrated rows present;
    ``"strongest_unicycle"``: the lowest of the plain and the calibrated rows; when none was evaluated,
    ``(reference, None)`` so the gate fails closed rather than fall back.
    """
    if config.reference == "unicycle":
        return "unicycle", ade_at(report, "unicycle", config.horizon_s)
    names = ("unicycle", *CALIBRATED) if config.reference == "strongest_unicycle" else CALIBRATED
    found = [(v, n) for n in names if (v := ade_at(report, n, config.horizon_s)) is not None]
    if not found:
        return config.reference, None
    value, name = min(found)
    return name, value


def champion_report(champion: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The evaluation JSON of the re-evaluated champion (``champion["json"]``, a path), or None before the
    first champion or when its re-evaluation failed (``champion["error"]``, no JSON)."""
    if champion is None or not champion.get("json"):
        return None
    return json.loads(Path(champion["json"]).read_text(encoding="utf-8"))


def judge(
    report: Mapping[str, Any], config: GateConfig, champion: Mapping[str, Any] | None = None
) -> tuple[GateEvidence, GateDecision, dict[str, str]]:
    """Gate a challenger from its evaluation JSON and the champion's re-evaluation (pure: no registry call).

    Args:
        report: the challenger's evaluation JSON (docs/evaluation.md), model ``pincode`` beside the baselines.
        config: the ``[gates]`` thresholds.
        champion: ``{"version", "json", "dataset_id"[, "error"]}`` of the champion re-evaluated on the
            same windows (``json`` a path to its evaluation JSON), or None before the first champion.

    Returns:
        ``(evidence, decision, tags)``: what was compared, the verdict (a failed re-evaluation is named
        in a reject's reason), and the registry/run tags ``gate.*`` that record both.
    """
    h = config.horizon_s
    champ_ade = champ_ds = None
    doc = champion_report(champion)
    if champion is not None and doc is not None:
        champ_ade, champ_ds = ade_at(doc, "champion", h), champion["dataset_id"]
    ref_name, ref_ade = reference_ade(report, config)
    evidence = GateEvidence(
        dataset_id=str(report.get("dataset")),
        challenger_ade_m=ade_at(report, "pincode", h),
        unicycle_ade_m=ref_ade,
        reference=ref_name,
        champion_version=champion["version"] if champion else None,
        champion_ade_m=champ_ade,
        champion_dataset_id=champ_ds,
    )
    decision = decide(evidence, config)
    if champion is not None and champion.get("error") and not decision.promote:
        decision = dataclasses.replace(
            decision, reason=f"{decision.reason} (re-evaluation failed: {champion['error']})"
        )
    tags = decision.tags()
    tags.update(
        {
            "gate.horizon_s": str(h),
            "gate.max_ade_m": str(config.max_ade_m),
            "gate.unicycle_margin": str(config.unicycle_margin),
            "gate.champion_margin": str(config.champion_margin),
            "gate.reference": ref_name,
            "gate.split": str(report.get("split")),
        }
    )
    return evidence, decision, tags
