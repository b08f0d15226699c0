"""``Settings``: every config of one profile, built once, and the data paths; what flows and the CLI pass down.

A profile (``demo``, ``bench``, ``paper``, ``production`` or a TOML path) is read once into one frozen
:class:`Settings`; a task or a command then hands ``settings.evaluate``, ``settings.gates``,
``settings.tracker()`` ... to the library instead of re-reading the file for every section::

    settings = Settings.load("demo")
    tracker = settings.tracker()
    horizons = settings.gate_horizons_s()

Prefect task parameters stay the profile *name* (a string a deployment can carry and a cache key can
hash); each task builds its ``Settings`` from it. :class:`DataPaths` names the folders below a data root.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from pincode.core.config import as_dict, from_mapping, load_profile, profile_path
from pincode.core.errors import ConfigError
from pincode.data.config import DatasetConfig
from pincode.eval.config import EvalConfig
from pincode.lake.config import IngestConfig
from pincode.lake.health_config import HealthConfig
from pincode.model.config import ModelConfig
from pincode.registry.config import TrackingConfig
from pincode.registry.gates import GateConfig
from pincode.retrain.alerts import AlertConfig
from pincode.retrain.timeouts import TimeoutConfig
from pincode.sim.config import SimConfig
from pincode.train.config import TrainConfig
from pincode.train.stage_config import StageConfig

if TYPE_CHECKING:
    from pincode.registry.tracking import Tracker
    from pincode.train.baselines import BaselineTraining


C = TypeVar("C")


def overridden(config: C, **overrides: Any) -> C:
    """``config`` with the fields of ``overrides`` that are not None replaced (validated again), as
    :func:`pincode.core.config.load_section` applies command-line options over a profile's table."""
    changes = {k: v for k, v in overrides.items() if v is not None}
    return dataclasses.replace(config, **changes) if changes else config  # type: ignore[type-var]


@dataclass(frozen=True)
class DataPaths:
    """The folders below one data root (``make demo``: ``data/``), relative to the working directory unless absolute."""

    root: Path = Path("data")
    """The data root."""

    @property
    def lake(self) -> Path:
        """The DuckDB/Parquet lake (``root/lake``)."""
        return self.root / "lake"

    @property
    def datasets(self) -> Path:
        """Built datasets, one folder per dataset id (``root/datasets``)."""
        return self.root / "datasets"

    @property
    def runs(self) -> Path:
        """Training folders, one per (dataset, stage config, code) key (``root/runs``)."""
        return self.root / "runs"

    @property
    def retrains(self) -> Path:
        """Retrain reports, one folder per month and run (``root/retrains``)."""
        return self.root / "retrains"


@dataclass(frozen=True)
class Settings:
    """Every section of one profile, validated together (a bad value anywhere fails at load, naming it)."""

    profile: str
    """The profile name or TOML path it was loaded from (logged with every run)."""
    ingest: IngestConfig
    """``[ingest]``."""
    dataset: DatasetConfig
    """``[dataset]`` (the whole lake's day range; :meth:`dataset_for` narrows it)."""
    stage: StageConfig
    """``[model]`` and ``[train]``."""
    evaluate: EvalConfig
    """``[evaluate]``."""
    gates: GateConfig
    """``[gates]``."""
    tracking: TrackingConfig
    """``[tracking]``."""
    simulate: SimConfig = SimConfig()
    """``[simulate]``: the simulator run the profile describes (what the diagnostic ``unicycle_true_controls``
    recomputes the truth from)."""
    timeouts: TimeoutConfig = TimeoutConfig()
    """``[timeouts]``: how long each part of an unattended retrain may run (``flows/`` applies them)."""
    alerts: AlertConfig = AlertConfig()
    """``[alerts]``: where a failed run's or a rejected challenger's alert goes (``pincode.retrain.alerts``)."""
    health: HealthConfig = HealthConfig()
    """``[health]``: how damaged a month's data may be and still be trained on (``pincode.lake.health_config``)."""

    @classmethod
    def load(cls, profile: str | Path) -> "Settings":
        """Read ``profile`` once and build every section (unknown keys and bad values raise ``ConfigError``).

        ``profile`` is a profile name, a TOML path, or a ``.json`` file of :meth:`to_plain` (what a pinned
        run hands a stage it launches in a child process: :func:`write_resolved`)."""
        if str(profile).endswith(".json"):
            return cls.from_plain(read_resolved(profile))
        tables = load_profile(profile)  # the one read: a missing file or invalid TOML fails here, naming the file
        return cls._from_tables(tables, str(profile), "profile", profile_path(profile))

    @classmethod
    def from_plain(cls, plain: dict[str, Any]) -> "Settings":
        """The :class:`Settings` that :meth:`to_plain` wrote ``plain`` from (also after a JSON round trip:
        lists become tuples where a field is a tuple); a missing ``profile``, an unknown section or key,
        or a bad value raises ``ConfigError`` naming the section."""
        if not isinstance(plain, dict) or not isinstance(plain.get("profile"), str):
            raise ConfigError(f"settings: expected a mapping with a 'profile' name, got {str(plain)[:80]!r}")
        tables = {k: v for k, v in plain.items() if k != "profile"}
        unknown = sorted(set(tables) - {name for name, _ in _TABLES} - {"model", "train"})
        if unknown:
            raise ConfigError(f"settings of profile {plain['profile']}: unknown section(s) {', '.join(unknown)}")
        return cls._from_tables(tables, plain["profile"], "settings of profile", None)

    @classmethod
    def _from_tables(cls, tables: dict[str, Any], profile: str, source: str, file: Path | None) -> "Settings":
        """Every section from ``tables`` (a profile's tables or :meth:`to_plain`'s); errors name
        ``f"{source} {profile} [section]"`` and ``file``."""

        def section(name: str, config: type[C]) -> C:
            table = tables.get(name, {})
            if not isinstance(table, dict):
                raise ConfigError(f"{source} {profile} [{name}]: must be a table, got {table!r}")
            return from_mapping(config, dict(table), f"{source} {profile} [{name}]", file=file)

        sections: dict[str, Any] = {name: section(name, config) for name, config in _TABLES}
        stage = StageConfig(section("model", ModelConfig), section("train", TrainConfig))
        return cls(profile=profile, stage=stage, **sections)

    def to_plain(self) -> dict[str, Any]:
        """Every section as nested plain, JSON-able data keyed as the profile's tables (``model`` and
        ``train`` for :attr:`stage`), with ``profile``: :meth:`from_plain` rebuilds these settings from it."""
        plain: dict[str, Any] = {"profile": self.profile}
        for name, _ in _TABLES:
            plain[name] = as_dict(getattr(self, name))
            if name == "dataset":  # the profile's table order
                plain["model"] = as_dict(self.stage.model)
                plain["train"] = as_dict(self.stage.train)
        return plain

    def tracker(self) -> "Tracker":
        """An MLflow client for ``[tracking]`` (no server call until it is used)."""
        from pincode.registry.tracking import Tracker

        return Tracker(self.tracking)

    def baseline_training(self, **train_overrides: Any) -> "BaselineTraining":
        """What a learned baseline trains with: ``[model]``, ``[train]`` (``train_overrides`` win) and
        ``[evaluate.learned]``, PINCoDE's loss, schedule and parameter budget."""
        from pincode.train.baselines import BaselineTraining

        train = overridden(self.stage.train, **train_overrides)
        return BaselineTraining(self.stage.model, train, self.evaluate.learned)

    def dataset_for(self, start: Any = None, end: Any = None) -> DatasetConfig:
        """``[dataset]`` restricted to the days ``start..end`` (``None``: the profile's value)."""
        return overridden(self.dataset, start=start, end=end)

    def gate_horizons_s(self) -> list[int]:
        """Horizons a retrain evaluates [s]: the evaluation's, the curriculum's and the gate's, sorted."""
        cfg = self.evaluate
        return sorted(set(cfg.horizons_s) | set(cfg.curriculum_horizons_s) | {self.gates.horizon_s})

    def whole_config(self) -> dict[str, Any]:
        """The sections logged whole with a retrain's MLflow run (:meth:`to_plain`'s ``profile``, ``ingest``,
        ``dataset``, ``model``, ``train``, ``evaluate`` and ``gates``), as nested plain data."""
        plain = self.to_plain()
        return {k: plain[k] for k in ("profile", "ingest", "dataset", "model", "train", "evaluate", "gates")}


_TABLES: tuple[tuple[str, type], ...] = (
    ("ingest", IngestConfig),
    ("dataset", DatasetConfig),
    ("evaluate", EvalConfig),
    ("gates", GateConfig),
    ("tracking", TrackingConfig),
    ("simulate", SimConfig),
    ("timeouts", TimeoutConfig),
    ("alerts", AlertConfig),
    ("health", HealthConfig),
)
"""Each profile table that is one :class:`Settings` field of the same name, and its config class
(``[model]`` and ``[train]`` together are :attr:`Settings.stage`)."""


def write_resolved(settings: Settings, path: str | Path) -> Path:
    """Write ``settings`` as its resolved JSON (:meth:`Settings.to_plain`) to ``path``, atomically; ``path``.

    ``Settings.load(path)`` reads it back unchanged: a child process handed this file runs on the
    configuration its parent pinned, whatever the profile file says by then."""
    from pincode.core.atomic import write_text_atomic

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(settings.to_plain(), indent=1, sort_keys=True) + "\n")
    return path


def read_resolved(path: str | Path) -> dict[str, Any]:
    """The resolved configuration in JSON file ``path``; ``ConfigError`` naming the file if it is missing or
    not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such resolved settings file") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: not a resolved settings file (JSON): {exc}") from None
