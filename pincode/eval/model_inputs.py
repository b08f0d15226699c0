"""What each evaluated model sees, for the tables: read from the evaluation JSON's ``info.inputs``, else
from what its ablation switches off.

``info.inputs`` (:mod:`pincode.eval.models`, from each artifact's config) is ``{"controls", "physics",
"prior", "history_s", "calibration", "calibrates_controls", "correction", "heading", "reader"}``
(:func:`pincode.model.ablations.inputs_of` for PINCoDE, :meth:`pincode.baselines.spec.NetSpec.inputs` for
a learned baseline). A JSON written before it existed has none: an ablation's row then says what its
:data:`ABLATION_ROWS` entry switches off and takes the rest from the chosen model (``not recorded`` where
that is unknown too).

Plain data only (no torch): :mod:`pincode.report.results_doc` renders from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pincode.model.config import ABLATIONS

NOT_RECORDED = "not recorded"


@dataclass(frozen=True)
class Switches:
    """What one ablation of Table II switches; None: as in the model it ablates (the chosen PINCoDE)."""

    controls: bool
    """Goal controls drive the CDE."""
    physics: bool
    """The physics losses (``W_uni``, ``W_acc``) are on."""
    prior: bool | None
    """The unicycle prior is in the field."""
    history: bool | None = None
    """The history encoder reads each robot's past."""
    calibration: bool | None = None
    """The encoder calibrates each robot's odometry online."""
    heading: bool | None = None
    """The field reads the site-heading features."""
    reader: bool | None = None
    """The reference reader reads the whole reference before the control path."""
    paper: tuple[bool, bool] | None = None
    """Its row of the paper's Table II, by (goal controls, physics); None: the paper has no such row."""


ABLATION_ROWS: Mapping[str, Switches] = {
    ABLATIONS["no_physics"]: Switches(True, False, False, paper=(True, False)),
    ABLATIONS["no_prior"]: Switches(True, True, False),
    ABLATIONS["no_controls"]: Switches(False, True, False, heading=False, paper=(False, True)),
    ABLATIONS["no_controls_no_physics"]: Switches(False, False, False, heading=False, paper=(False, False)),
    ABLATIONS["no_history"]: Switches(True, True, None, history=False, calibration=False),
    ABLATIONS["no_calibration"]: Switches(True, True, None, calibration=False),
    ABLATIONS["no_heading"]: Switches(True, True, None, heading=False),
    ABLATIONS["no_reader"]: Switches(True, True, None, reader=False),
}
"""Table II's ablation rows, in order (the heading features need controls, so ``no_controls`` lacks them)."""

INPUT_COLUMNS = ("history", "online calibration", "heading features", "reference reader")
"""Table II's columns of PINCoDE's inputs (after the paper's figures)."""


def recorded_inputs(entry: Mapping | None) -> Mapping[str, Any] | None:
    """A model entry's ``info.inputs``, None when the JSON does not record it."""
    info = entry.get("info") if isinstance(entry, Mapping) else None
    inputs = info.get("inputs") if isinstance(info, Mapping) else None
    return inputs if isinstance(inputs, Mapping) else None


def _yes(value: Any) -> str:
    return "yes" if value else "no"


CONTEXT_ONLY = "fit in context"
"""The online calibration's cell of a model that reads the fit as context without applying it to its
controls (``calibrates_controls`` false: a model for known inputs, whose references are not odometry)."""


def _calibration(inputs: Mapping) -> str:
    if not inputs.get("calibration"):
        return "no"
    return CONTEXT_ONLY if inputs.get("calibrates_controls") is False else "yes"


def _history(seconds: Any) -> str:
    return f"{int(seconds)} s" if seconds else "no"


def _cells(inputs: Mapping) -> list[str]:
    history, heading, reader = inputs.get("history_s"), inputs.get("heading"), inputs.get("reader")
    return [_history(history), _calibration(inputs), _yes(heading), _yes(reader)]


def input_cells(entry: Mapping, switches: Switches | None, chosen: Mapping | None) -> list[str]:
    """The :data:`INPUT_COLUMNS` cells of one Table II row: ``"300 s"`` / ``"no"``, ``"yes"`` / ``"no"`` (a
    JSON written before the reference reader existed records no ``reader``: none).

    The row's own ``info.inputs`` when recorded; else the chosen model's with what ``switches`` turns off
    set to ``no`` (``not recorded`` where neither says).
    """
    own = recorded_inputs(entry)
    if own is not None:
        return _cells(own)
    base = recorded_inputs(chosen)
    cells = _cells(base) if base is not None else [NOT_RECORDED] * len(INPUT_COLUMNS)
    if switches is not None:
        for i, off in enumerate((switches.history, switches.calibration, switches.heading, switches.reader)):
            if off is False:
                cells[i] = "no"
    return cells


def is_full_baseline(name: str) -> bool:
    """A learned baseline on PINCoDE's inputs (``gru_full``, ...)."""
    return name.endswith("_full")


def full_baselines_note(models: Mapping[str, Mapping]) -> str:
    """One paragraph under Table I on the ``*_full`` rows and the parameter match ("" when there are none)."""
    full = [n for n in models if is_full_baseline(n)]
    if not full:
        return ""
    seen = next((i for i in (recorded_inputs(models[n]) for n in full) if i is not None), None)
    if seen is None:
        what = "PINCoDE's inputs (its inputs were not recorded in this JSON)"
    else:
        history = (
            f"a history encoder over each robot's last {int(seen['history_s'])} s"
            + (" with the online odometry calibration" if seen.get("calibration") else "")
            + (
                " (read as context, not applied to the plans' references)"
                if seen.get("calibrates_controls") is False
                else ""
            )
            + (" and a learnt correction" if seen.get("correction") else "")
            if seen.get("history_s")
            else "no history (the PINCoDE it mirrors reads none)"
        )
        heading = "the site-heading features (cos, sin of theta - phi and 4 (theta - phi))"
        if seen.get("idle"):
            what = (
                f"PINCoDE's inputs: {history}, {heading}, and at every step whether the controls move again later "
                "(PINCoDE's idle channel)"
            )
        else:
            what = f"PINCoDE's inputs: {history}, and {heading}"
    return (
        f"\n`*_full` rows ({', '.join(f'`{n}`' for n in full)}): the same network as the plain row on {what}. "
        "Every learned baseline's parameters, its own history encoder included, are matched to what PINCoDE's CDE "
        "stage trains (its vector field, history encoder and reference reader, where it has them; the autoencoder "
        "is frozen).\n"
    )
