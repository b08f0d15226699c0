"""Find and load the models to evaluate: one artifact folder, a tree of them, or a registry URI.

``--model`` accepts:

- an artifact folder (``config.json`` + ``weights.safetensors``): a PINCoDE model (kind ``pincode``,
  loaded by :func:`pincode.model.artifact.load_artifact`) or a learned baseline (kind ``baseline``,
  :func:`pincode.baselines.artifact.load_baseline`);
- any folder above artifacts, searched recursively (hidden folders skipped): a training output
  (``OUT/ae``, ``OUT/cde_60/model``, ``OUT/curriculum_*/model``, ``OUT/model``), several of them
  (per layout, per ablation) and trained baselines (``OUT/baselines/<name>/model``);
- ``models:/<registered name>/<version>`` or ``models:/<registered name>@<alias>``: downloaded through
  :mod:`pincode.registry.tracking` (the one module that talks to MLflow).

Naming (DESIGN §6): a PINCoDE artifact is named by its config (``pincode_per_robot``,
``pincode_joint``, or its ablation: ``node_no_controls``, ``pincode_no_physics``, ``pincode_no_history``,
...), a baseline by its kind (``gru``, ``gru_full``, ...). Each one's provenance carries ``inputs``:
what it sees (controls, physics losses, prior, history, online calibration, learnt correction, heading
features), read from its artifact's config.
Autoencoder-only stages (``stage == "ae"``) are skipped; copies with identical weights (``OUT/model``
is a copy of the last stage) are loaded once. When several artifacts share a name, the one trained to
the longest horizon (``cde_60`` < ``curriculum_120`` < ... < ``curriculum_240``) keeps the plain name
and the others are named ``<name>@<stage or folder>``, except in a training run folder, where the stage
the run selected (:func:`run_selection`: the profile's ``select_stage`` rule on the stages'
``metrics.json``, the model the retrain registers) keeps the plain name. ``pincode`` is an alias of the profile's
layout (``pincode_<[model] layout>``) when present, else of the only PINCoDE layout found.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pincode.core.errors import DataError, PincodeError
from pincode.model.config import ABLATIONS as _ABLATION_NAMES
from pincode.registry.config import TrackingConfig

MAX_DEPTH = 4
ABLATIONS = tuple(_ABLATION_NAMES.values())


@dataclass
class Candidate:
    """One artifact found under ``--model``."""

    folder: Path
    """The artifact folder."""
    kind: str
    """``pincode`` or ``baseline``."""
    name: str
    """Evaluation name from its config."""
    stage: str
    """Training stage (``cde_60``, ``curriculum_240``, ...) or ``""``."""
    horizon_s: int
    """Horizon the artifact was trained to (0 when unknown)."""
    digest: str
    """Weights SHA-256 (or the folder path when not recorded)."""
    info: dict[str, Any] = field(default_factory=dict)
    """Provenance for the evaluation JSON."""


def _stage_horizon(stage: str) -> int:
    m = re.search(r"(\d+)$", stage or "")
    return int(m.group(1)) if m else 0


def _candidate(folder: Path, root: Path) -> Candidate | None:
    path = folder / "config.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: cannot read the artifact config: {exc}") from exc
    if not isinstance(doc, dict):
        return None
    rel = str(folder.relative_to(root)) if folder != root else folder.name
    kind = doc.get("kind")
    if kind == "pincode":
        extra = doc.get("extra") or {}
        stage = str(extra.get("stage", ""))
        if stage == "ae":
            return None
        name = str(doc.get("name") or "")
        if not name:
            raise DataError(f"{path}: the artifact names no model (key 'name')")
        return Candidate(
            folder,
            "pincode",
            name,
            stage,
            _stage_horizon(stage),
            str(doc.get("weights_sha256") or folder),
            {
                "folder": str(folder),
                "stage": stage,
                "trained_on": extra.get("dataset", ""),
                "trained_inputs": str((extra.get("train") or {}).get("inputs", "logged")),
                "layout": (doc.get("model") or {}).get("layout", ""),
                "unicycle_prior": bool(
                    (doc.get("model") or {}).get("unicycle_prior")
                    or (doc.get("model") or {}).get("joint_unicycle_prior")
                ),
                **_model_inputs(doc.get("model"), path),
            },
        )
    if kind == "baseline":
        trained = doc.get("trained") or {}
        return Candidate(
            folder,
            "baseline",
            str(doc.get("name")),
            "",
            int(trained.get("horizon_s", 0) or 0),
            f"baseline:{folder.resolve()}",
            {
                "folder": str(folder),
                "trained_on": trained.get("dataset", ""),
                "relative": rel,
                **_baseline_inputs(doc.get("spec"), path),
            },
        )
    return None


def _model_inputs(model: Any, path: Path) -> dict[str, Any]:
    """``{"inputs": ...}`` of a PINCoDE artifact's ``[model]`` table (:func:`pincode.model.ablations.inputs_of`),
    ``{}`` when it is not a valid config (the loader then names the problem)."""
    from pincode.core.config import from_mapping
    from pincode.model.ablations import inputs_of
    from pincode.model.config import ModelConfig

    try:
        return {"inputs": inputs_of(from_mapping(ModelConfig, model or {}, f"{path} [model]"))}
    except (PincodeError, TypeError, ValueError):
        return {}


def _baseline_inputs(spec: Any, path: Path) -> dict[str, Any]:
    """``{"inputs": ...}`` of a baseline artifact's spec (:meth:`pincode.baselines.spec.NetSpec.inputs`), or ``{}``."""
    from pincode.baselines.spec import NetSpec

    try:
        return {"inputs": NetSpec.from_dict(spec or {}).inputs()}
    except (PincodeError, TypeError, ValueError):
        return {}


def discover(path: str | Path) -> list[Candidate]:
    """Every loadable artifact at or under ``path`` (deduplicated by weights), in path order."""
    root = Path(path)
    if not root.exists():
        raise DataError(f"--model: {root} does not exist")
    if (root / "config.json").is_file():
        found = [_candidate(root, root)]
    else:
        found = []
        for cfg in sorted(root.rglob("config.json")):
            rel = cfg.parent.relative_to(root)
            if len(rel.parts) > MAX_DEPTH or any(p.startswith(".") for p in rel.parts):
                continue
            found.append(_candidate(cfg.parent, root))
    out, seen = [], set()
    for cand in found:
        if cand is None or cand.digest in seen:
            continue
        seen.add(cand.digest)
        out.append(cand)
    if not out:
        raise DataError(f"--model: no model artifact (config.json with kind pincode or baseline) at or under {root}")
    return out


def run_selection(root: str | Path, train_config: Any) -> Path | None:
    """The artifact folder of the stage the training run at ``root`` selected, or None (not a run folder).

    The same rule the retrain applies before registering (``pincode.train.selection.select_stage`` with
    ``[train] select_stage`` and ``selection_horizon_s`` on ``root/cde_<H>`` and ``root/curriculum_*``; for
    a run trained for known inputs on ``root/known_<H>`` instead of the logged ``cde_<H>`` it started from,
    as ``pincode train all`` reports it).
    """
    from pincode.train.selection import select_stage

    root = Path(root)
    first = "known" if getattr(train_config, "inputs", "logged") == "known" else "cde"
    stages = []
    for path in [
        root / f"{first}_{train_config.horizon_s}" / "metrics.json",
        *(root / f"curriculum_{h}" / "metrics.json" for h in train_config.curriculum_horizons_s),
    ]:
        if path.is_file():
            doc = json.loads(path.read_text(encoding="utf-8"))
            doc["artifact"] = str(path.parent / "model")
            stages.append(doc)
    if not stages:
        return None
    chosen = select_stage(stages, train_config.selection_horizon_s, train_config.select_stage)
    return Path(chosen.artifact)


def name_candidates(
    cands: list[Candidate], selected: Path | None = None, inputs: str | None = None
) -> dict[str, Candidate]:
    """Evaluation names: the ``selected`` artifact, else the one of a name trained on ``inputs`` (the
    evaluation's controls; a stage ``known_<H>`` beside the ``cde_<H>`` it was fine-tuned from), else the
    longest-trained one keeps it; the others get ``@stage``."""
    by_name: dict[str, list[Candidate]] = {}
    for c in cands:
        by_name.setdefault(c.name, []).append(c)
    named: dict[str, Candidate] = {}
    chosen = selected.resolve() if selected is not None else None
    for name, group in by_name.items():
        group = sorted(
            group,
            key=lambda c: (
                c.folder.resolve() == chosen,
                inputs is not None and c.info.get("trained_inputs", "logged") == inputs,
                c.horizon_s,
                str(c.folder),
            ),
            reverse=True,
        )
        named[name] = group[0]
        for c in group[1:]:
            folder_tag = c.folder.parent.name if c.folder.name == "model" else c.folder.name
            tag = c.stage or folder_tag
            key = f"{name}@{tag}"
            i = 2
            while key in named:
                key, i = f"{name}@{tag}-{i}", i + 1
            named[key] = c
    return named


def pincode_alias(names: list[str], layout: str | None) -> dict[str, str]:
    """``{"pincode": "pincode_<layout>"}`` for the profile's layout, else the only PINCoDE layout found."""
    layouts = [n for n in names if n in ("pincode_joint", "pincode_per_robot")]
    if layout and f"pincode_{layout}" in names:
        return {"pincode": f"pincode_{layout}"}
    if len(layouts) == 1:
        return {"pincode": layouts[0]}
    return {}


def resolve_uri(uri: str, download_dir: Path, config: TrackingConfig) -> Path:
    """A local folder for ``models:/name/version`` or ``models:/name@alias``, downloaded into ``download_dir``
    from the registry of ``config`` (a profile's ``[tracking]``), whose ``model_name`` the name must be."""
    m = re.fullmatch(r"models:/([^/@]+)(?:/(\d+)|@([\w-]+))", uri)
    if not m:
        raise PincodeError(f"--model: {uri!r} is neither a folder nor models:/NAME/VERSION or models:/NAME@ALIAS")
    from pincode.registry.tracking import Tracker

    if m.group(1) != config.model_name:
        raise PincodeError(f"--model: registered model {m.group(1)!r} is not this profile's {config.model_name!r}")
    tracker = Tracker(config)
    version = m.group(2)
    if version is None:
        aliases = tracker.aliases()
        if m.group(3) not in aliases:
            raise PincodeError(
                f"--model: {config.model_name} has no alias {m.group(3)!r} (has {sorted(aliases) or 'none'})"
            )
        version = aliases[m.group(3)]
    return tracker.download_forecaster(version, download_dir / f"v{version}")


def load_models(
    path: str | Path,
    layout: str | None = None,
    device: str = "cpu",
    train_config: Any = None,
    inputs: str | None = None,
) -> tuple[dict[str, Any], dict[str, str], dict[str, dict[str, Any]]]:
    """Load everything under ``path``: ``(name -> model, aliases, name -> provenance)``.

    With ``train_config`` (the profile's ``TrainConfig``) and ``path`` a training run folder, the
    stage the run selected is named plainly (and aliased ``pincode``), as in the retrain's report.
    ``inputs`` (the evaluation's controls): of artifacts sharing a name, the one trained on them keeps it
    (:func:`name_candidates`).
    """
    from pincode.baselines.artifact import load_baseline
    from pincode.model.artifact import load_artifact

    models: dict[str, Any] = {}
    info: dict[str, dict[str, Any]] = {}
    selected = run_selection(path, train_config) if train_config is not None and Path(path).is_dir() else None
    for name, cand in name_candidates(discover(path), selected, inputs).items():
        if cand.kind == "pincode":
            models[name] = load_artifact(cand.folder).to(device).eval()
        else:
            baseline = load_baseline(cand.folder, device)
            if cand.horizon_s:
                baseline.trained_horizon_s = cand.horizon_s  # scored up to the horizon it was trained for
            models[name] = baseline
        info[name] = cand.info
    return models, pincode_alias(list(models), layout), info
