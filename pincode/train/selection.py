"""Which trained stage becomes the model of a training run: the best at the selection horizon.

The CDE stage (60 s) and each curriculum stage (120/180/240 s) write a model and validation
metrics on the same fixed subset of validation windows (``pincode.train.stages.VAL_SEED``), so
their ``ade_m@H`` are comparable. A curriculum stage that is too short to help (the CPU ``demo``
profile gives each only a few steps) can lose skill at the horizon the registry gates on; the
run's model is then the stage that is best there, not blindly the last one. ``select_stage =
"last"`` keeps the paper's rule (the 240 s stage), for budgets where the curriculum has converged.

The chosen stage's ADE is still only a training-time estimate; the registry gate re-evaluates the
model on every validation window against the unicycle and the champion (docs/evaluation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from pincode.core.errors import DataError

RULES = ("best", "last")


@dataclass(frozen=True)
class Selection:
    """The stage chosen and why."""

    stage: str
    """Name of the chosen stage (``cde_60``, ``curriculum_120``, ...)."""
    artifact: str
    """Its model artifact folder."""
    horizon_s: int
    """Horizon the stages were compared at [s]."""
    ade_m: float | None
    """The chosen stage's validation ADE at ``horizon_s`` [m] (None when no stage has one)."""
    reason: str
    """One sentence for logs, tags and the report."""
    ade_by_stage: dict[str, float | None]
    """Every candidate's validation ADE at ``horizon_s`` [m], in training order."""


def _ade(stage: Mapping[str, Any], horizon_s: int) -> float | None:
    raw: Any = (stage.get("metrics") or {}).get(f"ade_m@{horizon_s}")  # float() below rejects a non-number
    try:
        value = float(raw)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def select_stage(stages: Sequence[Mapping[str, Any]], horizon_s: int, rule: str = "best") -> Selection:
    """Choose among forecasting stages (``StageResult.to_dict()`` forms, in training order).

    ``rule="best"``: the stage with the lowest finite validation ``ade_m@horizon_s`` (the earlier on
    a tie: less fine-tuning for the same skill); if no stage has a finite value, the last stage
    (the gate then fails closed on its evaluation). ``rule="last"``: the last stage.
    Raises :class:`DataError` on an empty list or an unknown rule.
    """
    if rule not in RULES:
        raise DataError(f"select_stage: rule {rule!r} is not one of {', '.join(RULES)}")
    candidates = [s for s in stages if s.get("stage") != "ae"]
    if not candidates:
        raise DataError("select_stage: no forecasting stage to choose from (train the CDE stage first)")
    ades = {str(s["stage"]): _ade(s, horizon_s) for s in candidates}
    last = candidates[-1]
    if rule == "last":
        return Selection(
            str(last["stage"]),
            str(last["artifact"]),
            horizon_s,
            ades[str(last["stage"])],
            f"the last stage ({last['stage']}), by rule 'last'",
            ades,
        )
    scored = [(ade, i) for i, ade in enumerate(ades.values()) if ade is not None]
    if not scored:
        return Selection(
            str(last["stage"]),
            str(last["artifact"]),
            horizon_s,
            None,
            f"no stage has a finite validation ADE at {horizon_s} s; the last ({last['stage']}) by default",
            ades,
        )
    best_ade, best_i = min(scored)
    best = candidates[best_i]
    listing = ", ".join(f"{k} {'n/a' if v is None else f'{v:.3f}'}" for k, v in ades.items())
    return Selection(
        str(best["stage"]),
        str(best["artifact"]),
        horizon_s,
        best_ade,
        f"{best['stage']} has the lowest validation ADE at {horizon_s} s ({listing} m)",
        ades,
    )
