"""The one module that talks to MLflow: runs, metrics, the model, the registry (issue 7; docs/operations.md).

Everything goes through a :class:`Tracker` built from a :class:`TrackingConfig`; runs are addressed
by id through ``MlflowClient`` (no reliance on a thread-local active run), so Prefect tasks in any
thread or process can log to the same run. Nothing happens at import: the tracking URI is read when
a ``Tracker`` is made (``TrackingConfig.tracking_uri``, else ``$MLFLOW_TRACKING_URI``).

Registry conventions (aliases, never stages):
- every training run registers a version of ``pincode-forecaster`` and points ``challenger`` at it;
- the gate (``pincode.registry.gates``) moves ``champion``; the champion it replaces becomes
  ``previous-champion``, so a rollback is one command. Both aliases are a view of the champion
  history: every promoted version carries a ``champion.since_ms`` stamp; ``champion`` is the newest,
  ``previous-champion`` the next (:meth:`Tracker.promote` says why, with concurrent promotions);
- version tags: ``ade_m.<h>s`` per horizon, ``unicycle_ade_m.<h>s``, ``champion_ade_m.<h>s``
  (the champion re-evaluated on the same windows), ``dataset_id``, ``git_commit``,
  ``gate.verdict``, ``gate.reason``, ``gate.*margin``; every move of ``champion`` adds ``alias.reason``,
  ``alias.by`` and ``champion.since_ms``.

The served model itself (its columns, signature and ``ForecasterPyfunc``) is
:mod:`pincode.forecast.pyfunc`, which logs it through :meth:`Tracker.log_python_model`; this module
only knows the key :data:`MODEL_ARTIFACT` under which the model folder travels, and never imports
``pincode.forecast``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import mlflow
import mlflow.pyfunc
import numpy as np

from pincode.core.checksums import sha256_file
from pincode.core.errors import ConfigError, PincodeError
from pincode.registry.config import TrackingConfig

if TYPE_CHECKING:  # pragma: no cover
    from mlflow.tracking import MlflowClient

CHAMPION = "champion"
CHALLENGER = "challenger"
PREVIOUS = "previous-champion"
ALIASES = (CHAMPION, CHALLENGER, PREVIOUS)
#: artifact key (and folder name inside the logged model) of our model folder
MODEL_ARTIFACT = "forecaster"
SINCE_TAG = "champion.since_ms"
"""Version tag: stamp of the version's latest promotion [ms since the epoch, raised above the newest
stamp already there so promotions one after another stay in order whatever the clocks say]. The
stamped versions, newest first, are the champion history (:meth:`Tracker.history`)."""
WEIGHTS_TAG = "weights_sha256"
"""Version tag (and run tag ``pincode.weights_sha256``): SHA-256 of the registered weights.safetensors;
a downloaded version whose weights differ is refused before anything loads them."""


@dataclass(frozen=True)
class VersionInfo:
    """One registered version as people see it in ``pincode registry status``."""

    version: str
    run_id: str | None
    aliases: tuple[str, ...]
    tags: dict[str, str]
    created_ms: int

    def ade(self, horizon_s: int) -> float | None:
        value = self.tags.get(f"ade_m.{horizon_s}s")
        return float(value) if value not in (None, "") else None


def git_commit(repo: Path | None = None) -> str:
    """The checkout's commit (``+dirty`` when tracked files changed), or ``unknown`` outside git."""
    where = str(repo or Path(__file__).resolve().parents[2])
    try:
        sha = subprocess.run(
            ["git", "-C", where, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", where, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return sha + ("+dirty" if dirty else "")


def flatten(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings as dotted keys (``{"model": {"hidden": 64}}`` -> ``{"model.hidden": 64}``)."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def metric_name(name: str) -> str:
    """A name MLflow accepts: ``ade_m@60`` -> ``ade_m_at60``; other odd characters become ``_``."""
    return re.sub(r"[^\w\-. :/]", "_", name.replace("@", "_at"))


class MlflowLogger:
    """``pincode.train.logger.Logger`` that writes to one MLflow run; keys get ``prefix`` (``ae/``)."""

    def __init__(self, client: "MlflowClient", run_id: str, prefix: str = "") -> None:
        self.client, self.run_id, self.prefix = client, run_id, prefix

    def log_metrics(self, metrics: Mapping[str, float], step: int) -> None:
        import time

        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        batch = [
            Metric(metric_name(f"{self.prefix}{k}"), float(v), now, int(step))
            for k, v in metrics.items()
            if isinstance(v, (int, float)) and np.isfinite(v)
        ]
        if batch:
            self.client.log_batch(self.run_id, metrics=batch)

    def log_params(self, params: Mapping[str, Any]) -> None:
        from mlflow.entities import Param

        flat = flatten(params)
        batch = [Param(f"{self.prefix}{k}", str(v)[:6000]) for k, v in flat.items()]
        for start in range(0, len(batch), 100):  # MLflow caps a batch at 100 params
            self.client.log_batch(self.run_id, params=batch[start : start + 100])

    def set_tags(self, tags: Mapping[str, str]) -> None:
        """Set run tags (``selected_stage``, ...), one write each, unprefixed."""
        for key, value in tags.items():
            self.client.set_tag(self.run_id, key, value)


class Tracker:
    """Runs, the model and the registry on one MLflow tracking server."""

    def __init__(self, config: TrackingConfig | None = None) -> None:
        self.config = config or TrackingConfig()
        self.uri = self.config.tracking_uri or os.environ.get("MLFLOW_TRACKING_URI", "")
        if not self.uri:
            raise ConfigError(
                "tracking: no MLflow tracking URI; "
                "set MLFLOW_TRACKING_URI (e.g. http://127.0.0.1:5000) or tracking.tracking_uri"
            )
        from mlflow.tracking import MlflowClient

        self.client = MlflowClient(tracking_uri=self.uri, registry_uri=self.uri)
        self._experiment_id: str | None = None

    # ---- runs -------------------------------------------------------------------------------------
    @property
    def experiment_id(self) -> str:
        """Id of ``config.experiment``, created on first use."""
        from mlflow.exceptions import MlflowException

        if self._experiment_id is None:
            exp = self.client.get_experiment_by_name(self.config.experiment)
            if exp is None:
                try:
                    self._experiment_id = self.client.create_experiment(
                        self.config.experiment, artifact_location=self.config.artifact_location or None
                    )
                except MlflowException as exc:  # another process created it first
                    if "RESOURCE_ALREADY_EXISTS" not in str(exc.error_code):
                        raise
                    existing = self.client.get_experiment_by_name(self.config.experiment)
                    assert existing is not None  # the server just said it exists
                    self._experiment_id = existing.experiment_id
            else:
                self._experiment_id = exp.experiment_id
        return self._experiment_id

    def run_url(self, run_id: str) -> str | None:
        """The MLflow UI's page of run ``run_id``; None when the tracking URI is not a server (``sqlite:``, a path)."""
        if not self.uri.startswith("http"):
            return None
        return f"{self.uri.rstrip('/')}/#/experiments/{self.experiment_id}/runs/{run_id}"

    def start_run(self, run_name: str, config: Mapping[str, Any], tags: Mapping[str, str] | None = None) -> str:
        """Create a run holding the whole ``config`` (params + ``config.json``) and the git commit; its id."""
        run_tags = {"git_commit": git_commit(), "mlflow.runName": run_name, **(tags or {})}
        run = self.client.create_run(self.experiment_id, run_name=run_name, tags=run_tags)
        run_id = run.info.run_id
        MlflowLogger(self.client, run_id).log_params(config)
        self.client.log_dict(run_id, dict(config), "config.json")
        return run_id

    def logger(self, run_id: str, prefix: str = "") -> MlflowLogger:
        """A ``Logger`` for per-step metrics of one training stage (``prefix`` like ``cde/``)."""
        return MlflowLogger(self.client, run_id, prefix)

    def end_run(self, run_id: str, ok: bool = True) -> None:
        self.client.set_terminated(run_id, "FINISHED" if ok else "FAILED")

    def log_dataset(
        self, run_id: str, dataset_id: str, path: Path | str, manifest: Mapping[str, Any] | None = None
    ) -> None:
        """Record the dataset as the run's input (name and digest = the dataset id) and as a tag."""
        from mlflow.entities import Dataset, DatasetInput, InputTag

        profile = (
            json.dumps(
                {k: manifest[k] for k in ("splits", "counts", "window_s", "top_n") if k in manifest}, default=str
            )
            if manifest
            else None
        )
        entity = Dataset(
            name=dataset_id,
            digest=dataset_id[:36],
            source_type="local",
            source=json.dumps({"uri": str(path)}),
            profile=profile,
        )
        self.client.log_inputs(
            run_id, datasets=[DatasetInput(entity, tags=[InputTag("mlflow.data.context", "training")])]
        )
        self.client.set_tag(run_id, "dataset_id", dataset_id)

    def log_evaluation(self, run_id: str, report: Mapping[str, Any], files: Iterable[Path | str] = ()) -> None:
        """Log an evaluation JSON (docs/evaluation.md) as ``evaluation.json`` plus metrics ``<model>.ade_m.<h>s``."""
        import time

        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        metrics = []
        for model, per in (report.get("models") or {}).items():
            for kind in ("ade_m", "fde_m"):
                for h, value in (per.get(kind) or {}).items():
                    if isinstance(value, (int, float)) and np.isfinite(value):
                        metrics.append(Metric(f"{model}.{kind}.{h}s", float(value), now, 0))
        for start in range(0, len(metrics), 1000):
            self.client.log_batch(run_id, metrics=metrics[start : start + 1000])
        self.client.log_dict(run_id, dict(report), "evaluation/evaluation.json")
        for f in files:
            p = Path(f)
            if p.is_dir():
                self.client.log_artifacts(run_id, str(p), f"evaluation/{p.name}")
            elif p.is_file():
                self.client.log_artifact(run_id, str(p), "evaluation")

    def set_run_tags(self, run_id: str, tags: Mapping[str, str]) -> None:
        """Set tags on run ``run_id`` (the gate's verdict, the weights hash), one write each."""
        for key, value in tags.items():
            self.client.set_tag(run_id, key, value)

    def log_artifact(self, run_id: str, path: Path | str, artifact_path: str | None = None) -> None:
        """Upload the file ``path`` into run ``run_id``'s artifacts, under the folder ``artifact_path``."""
        self.client.log_artifact(run_id, str(path), artifact_path)

    def log_python_model(
        self,
        run_id: str,
        code: str,
        artifacts: Mapping[str, str],
        signature: Any,
        pip_requirements: list[str],
        name: str,
        code_paths: list[str] | None = None,
    ) -> str:
        """Log a pyfunc "model from code" named ``name`` to run ``run_id``; returns its ``models:/m-…`` URI.

        ``code`` is the source of the model file (it ends with ``mlflow.models.set_model(...)``), stored
        with the model and run again whenever MLflow loads it; ``artifacts`` maps keys to local paths the
        model reads through ``context.artifacts``; ``signature`` is an ``mlflow.models.ModelSignature``;
        ``code_paths`` are folders or files stored under the model's ``code/``, which MLflow puts first
        on ``sys.path`` before it runs ``code``. The run stays ``RUNNING``.
        """
        mlflow.set_tracking_uri(self.uri)
        mlflow.set_registry_uri(self.uri)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "pincode_forecaster_pyfunc.py"
            path.write_text(code)
            with mlflow.start_run(run_id=run_id, nested=bool(mlflow.active_run())), warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*input example was not provided.*")
                info = mlflow.pyfunc.log_model(
                    name=name,
                    python_model=str(path),
                    artifacts=dict(artifacts),
                    signature=signature,
                    pip_requirements=pip_requirements,
                    code_paths=list(code_paths) if code_paths else None,
                )
            self.client.update_run(run_id, status="RUNNING")
        return info.model_uri

    # ---- registry ---------------------------------------------------------------------------------
    def register(self, model_uri: str, run_id: str, tags: Mapping[str, Any] | None = None) -> str:
        """Register ``model_uri`` as a new version, tag it, point ``challenger`` at it; its version."""
        from mlflow.exceptions import MlflowException

        name = self.config.model_name
        try:
            self.client.create_registered_model(name, description="PINCoDE fleet forecaster (docs/operations.md)")
        except MlflowException as exc:
            if "RESOURCE_ALREADY_EXISTS" not in str(exc.error_code):
                raise
        model_id = model_uri.split("/", 1)[1] if model_uri.startswith("models:/m-") else None
        tags = {k: str(v) for k, v in (tags or {}).items()}
        weights = self.client.get_run(run_id).data.tags.get(f"pincode.{WEIGHTS_TAG}")
        if (
            weights and WEIGHTS_TAG not in tags
        ):  # from pincode.forecast.pyfunc.log_forecaster: the registry keeps the hash apart from the files
            tags[WEIGHTS_TAG] = weights
        mv = self.client.create_model_version(name, source=model_uri, run_id=run_id, tags=tags, model_id=model_id)
        self._write(self.client.set_registered_model_alias, name, CHALLENGER, mv.version)
        return str(mv.version)

    def tag_version(self, version: str, tags: Mapping[str, Any]) -> None:
        for key, value in tags.items():
            self._write(self.client.set_model_version_tag, self.config.model_name, str(version), key, str(value))

    def _write(self, call: Any, *args: Any, attempts: int = 4) -> None:
        """Make one idempotent registry write (set or delete an alias, set a version tag), again when
        a concurrent write of the same row made it fail.

        MLflow's SQL store writes these as SELECT then INSERT (or DELETE): two processes setting one
        alias (or tag) that does not exist yet both INSERT, and the later one fails with a UNIQUE
        violation, which the server answers 400 BAD_REQUEST and the client does not retry (this broke
        two processes registering at once: both set ``challenger`` for the first time). Written again,
        the write finds the other's row and updates (or skips) it.
        """
        import time

        from mlflow.exceptions import MlflowException

        for attempt in range(1, attempts + 1):
            try:
                call(*args)
                return
            except MlflowException as exc:
                if exc.error_code != "BAD_REQUEST" or attempt == attempts:
                    raise
                time.sleep(0.05 * attempt)

    def aliases(self) -> dict[str, str]:
        """Alias -> version of the registered model ({} if it does not exist yet)."""
        from mlflow.exceptions import MlflowException

        try:
            return {k: str(v) for k, v in self.client.get_registered_model(self.config.model_name).aliases.items()}
        except MlflowException as exc:
            if "RESOURCE_DOES_NOT_EXIST" in str(exc.error_code):
                return {}
            raise

    def version(self, version: str) -> VersionInfo:
        from mlflow.exceptions import MlflowException

        try:
            mv = self.client.get_model_version(self.config.model_name, str(version))
        except MlflowException as exc:
            raise PincodeError(f"registry: {self.config.model_name} has no version {version!r}") from exc
        by_version: dict[str, list[str]] = {}
        for alias, v in self.aliases().items():
            by_version.setdefault(v, []).append(alias)
        return VersionInfo(
            str(mv.version),
            mv.run_id,
            tuple(sorted(by_version.get(str(mv.version), []))),
            dict(mv.tags or {}),
            int(mv.creation_timestamp or 0),
        )

    def champion(self) -> VersionInfo | None:
        """The version under ``champion``, or None before the first promotion."""
        v = self.aliases().get(CHAMPION)
        return self.version(v) if v else None

    def versions(self) -> list[VersionInfo]:
        """Every version, newest first, with its aliases (from the model, since search omits them)."""
        by_version: dict[str, list[str]] = {}
        for alias, v in self.aliases().items():
            by_version.setdefault(v, []).append(alias)
        found = self.client.search_model_versions(f"name = '{self.config.model_name}'")
        out = [
            VersionInfo(
                str(m.version),
                m.run_id,
                tuple(sorted(by_version.get(str(m.version), []))),
                dict(m.tags or {}),
                int(m.creation_timestamp or 0),
            )
            for m in found
        ]
        return sorted(out, key=lambda v: int(v.version), reverse=True)

    # ---- champion history -------------------------------------------------------------------------
    # MLflow has no compare-and-set and no multi-alias write, and the server may be shared by
    # machines, so no lock can serialise promotions. Instead each promotion writes only its own
    # version's ``champion.since_ms`` tag (a row no other promotion writes, so none is lost), and the
    # two aliases are a view of that history, re-derived and re-checked until they agree with it.
    def history(self) -> list[str]:
        """Every version ever promoted (by :meth:`promote` or :meth:`rollback`), the champion first.

        The rollback history: versions carrying :data:`SINCE_TAG`, ordered by (stamp, version number),
        newest first. ``champion`` names its first entry and ``previous-champion`` its second once a
        promotion has finished; a version replaced by a concurrent promotion stays in the list.
        """
        return [v for _, v in self._stamps()]

    def _stamps(self) -> list[tuple[int, str]]:
        found = self.client.search_model_versions(f"name = '{self.config.model_name}'")
        stamped = []
        for mv in found:
            value = (mv.tags or {}).get(SINCE_TAG)
            if value in (None, ""):
                continue
            try:
                stamped.append((int(value), str(mv.version)))
            except ValueError:
                raise PincodeError(
                    f"registry: version {mv.version} of {self.config.model_name} has {SINCE_TAG} = {value!r}, "
                    "not an integer stamp; fix or delete that tag"
                ) from None
        return sorted(stamped, key=lambda sv: (sv[0], int(sv[1])), reverse=True)

    def _adopt_aliases(self) -> None:
        """Put a champion set without a stamp (before the history existed, or by hand in the MLflow
        UI) into the history: ``previous-champion`` first, then ``champion`` on top. Deterministic
        (the next stamps after the newest), so two processes adopting at once write the same tags."""
        al, stamps = self.aliases(), self._stamps()
        stamped = {v for _, v in stamps}
        top = stamps[0][0] if stamps else 0
        champion, previous = al.get(CHAMPION), al.get(PREVIOUS)
        if champion is None or champion in stamped:
            return
        if previous is not None and previous != champion and previous not in stamped:
            top += 1
            self.tag_version(previous, {SINCE_TAG: top})
        self.tag_version(champion, {SINCE_TAG: top + 1})

    def _stamp(self, version: str) -> None:
        """Put ``version`` on top of the history: now [ms], or just above the newest stamp when an
        earlier promotion's clock was ahead (so promotions one after another stay in order)."""
        import time

        stamps = self._stamps()
        stamp = max(int(time.time() * 1000), (stamps[0][0] + 1) if stamps else 0)
        self.tag_version(version, {SINCE_TAG: stamp})

    def _settle(self, rounds: int = 20) -> list[str]:
        """Move the aliases until they agree with the history; the history it agreed with.

        ``champion`` moves first; ``previous-champion`` is deleted beforehand when it names the new
        champion (a swap), so no state between two writes has both aliases on one version. A
        concurrent promotion can overwrite a write made here with its own stale view; the loop reads
        again after every write, and the last process to write reads last, so the final aliases
        always match the full history."""
        name = self.config.model_name
        for _ in range(rounds):
            al, hist = self.aliases(), self.history()
            if not hist:
                return hist
            champion, previous = al.get(CHAMPION), al.get(PREVIOUS)
            want_champion, want_previous = hist[0], (hist[1] if len(hist) > 1 else None)
            if (champion, previous) == (want_champion, want_previous):
                return hist
            if champion != want_champion:
                if previous == want_champion:
                    self._write(self.client.delete_registered_model_alias, name, PREVIOUS)
                    previous = None
                self._write(self.client.set_registered_model_alias, name, CHAMPION, want_champion)
            if previous != want_previous:
                if want_previous is None:
                    self._write(self.client.delete_registered_model_alias, name, PREVIOUS)
                else:
                    self._write(self.client.set_registered_model_alias, name, PREVIOUS, want_previous)
        raise PincodeError(
            f"registry: the aliases of {name} did not settle after {rounds} rounds "
            "(promotions running without pause?); run `pincode registry status` and promote again"
        )

    def promote(self, version: str, reason: str, by: str = "gate") -> str | None:
        """Point ``champion`` at ``version``; the old champion becomes ``previous-champion``. Returns
        the version it replaced (None for the first champion; ``version`` itself when it already is
        the champion, a no-op).

        Order of writes: tags ``alias.reason``/``alias.by``, then the stamp :data:`SINCE_TAG` that
        adds ``version`` to :meth:`history`, then ``champion``, then ``previous-champion`` (see
        :meth:`_settle`). Two promotions at once, from any machines: both versions stay in the
        history, the one stamped later ends as champion and the other as previous-champion, whatever
        order their alias writes interleave in; while they overlap an alias can briefly show a stale
        value. A promotion killed after its stamp is finished by the next ``promote`` or ``rollback``.
        """
        version = self.version(version).version  # raises a clear error for an unknown version
        self._adopt_aliases()
        hist = self._settle()
        if hist and hist[0] == version:
            return version
        self.tag_version(version, {"alias.reason": reason, "alias.by": by})
        self._stamp(version)
        hist = self._settle()
        below = hist[hist.index(version) + 1 :] if version in hist else []
        return below[0] if below else None

    def rollback(self, reason: str, by: str = "cli") -> tuple[str, str]:
        """Make ``previous-champion`` (the second entry of :meth:`history`) the champion again, by
        promoting it; returns (new champion, old champion). A second rollback undoes the first."""
        self._adopt_aliases()
        hist = self._settle()
        if len(hist) < 2:
            raise PincodeError(
                f"registry: rollback needs both '{CHAMPION}' and '{PREVIOUS}' aliases on {self.config.model_name}; "
                f"found {sorted(self.aliases()) or 'none'}"
            )
        new, old = hist[1], hist[0]
        self.promote(new, f"rollback: {reason}", by=by)
        return new, old

    def download_forecaster(self, version: str, dst: Path | str) -> Path:
        """Download ``version``'s model folder (safetensors + config.json) under ``dst``; its path."""
        import mlflow.artifacts

        local = mlflow.artifacts.download_artifacts(
            artifact_uri=f"models:/{self.config.model_name}/{version}",
            dst_path=str(dst),
            tracking_uri=self.uri,
            registry_uri=self.uri,
        )
        from mlflow.models import Model

        flavor = Model.load(str(Path(local) / "MLmodel")).flavors.get("python_function", {})
        rel = (flavor.get("artifacts", {}).get(MODEL_ARTIFACT) or {}).get("path", f"artifacts/{MODEL_ARTIFACT}")
        folder = Path(local) / rel
        if not (folder / "config.json").is_file():
            raise PincodeError(f"registry: version {version} has no {MODEL_ARTIFACT} model folder (looked in {folder})")
        expected = self.version(version).tags.get(WEIGHTS_TAG)
        if expected is not None and sha256_file(folder / "weights.safetensors") != expected:
            raise PincodeError(
                f"registry: version {version}: downloaded weights.safetensors does not match the "
                f"version's {WEIGHTS_TAG} tag (tampered or corrupt artifact store); refusing to load it"
            )
        return folder
