"""The model ``mlflow models serve`` serves: columns, signature and ``ForecasterPyfunc`` (docs/forecast.md).

The model is logged as a pyfunc "model from code" whose only artifact is our model folder
(safetensors + config.json, loaded with ``pincode.model.artifact.load_artifact``; never pickled),
so ``mlflow models serve -m models:/pincode-forecaster@champion --env-manager local`` serves it.
The stored code is :data:`MODEL_CODE`: it imports :class:`ForecasterPyfunc` from this module by
name whenever MLflow loads the model. The model carries that code: a clean copy of the ``pincode``
package that logged it (schemas and SQL included, :func:`package_code`) is logged as its
``code_paths``, which MLflow puts first on ``sys.path`` before it runs the model code: a serving
process that had not imported pincode yet runs the logged copy, so a host without pincode installed
serves the version (a process that already imported pincode, such as a retrain, keeps its own).
Its request/response frames are described in :func:`forecast_frame`, which hands them to the one
forecast implementation, :mod:`pincode.forecast.service` (also behind ``pincode forecast``). It is logged with
:func:`log_forecaster` through :class:`pincode.registry.tracking.Tracker`, the one module that talks to MLflow.
"""

from __future__ import annotations

import importlib.util
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
from mlflow.pyfunc import PythonModel

from pincode.core.checksums import sha256_file
from pincode.core.errors import PincodeError
from pincode.registry.tracking import MODEL_ARTIFACT, WEIGHTS_TAG

if TYPE_CHECKING:  # pragma: no cover
    from pincode.registry.tracking import Tracker

#: the window request frame and its answer (also defined, and answered, in pincode.forecast.service)
INPUT_COLUMNS = ("window_id", "robot", "step", "v", "omega", "x0", "y0", "theta0")
OUTPUT_COLUMNS = ("window_id", "robot", "step", "x", "y", "theta")
MODEL_CODE = (
    "import mlflow\nfrom pincode.forecast.pyfunc import ForecasterPyfunc\n\n"
    "mlflow.models.set_model(ForecasterPyfunc())\n"
)
"""The model file logged with every version (MLflow runs it to build the served model)."""


def _requirements() -> list[str]:
    """The pins of what serving the model imports besides the logged pincode code (that code is not
    pip-installed where MLflow builds an environment, so its run-time needs are listed here)."""
    import importlib.metadata as md

    pins = []
    for pkg in ("torch", "torchcde", "torchsde", "safetensors", "numpy", "scipy", "pandas", "pyarrow", "mlflow"):
        try:
            pins.append(f"{pkg}=={md.version(pkg)}")
        except md.PackageNotFoundError:
            pins.append(pkg)
    return pins


#: subpackages an installed wheel holds inside ``pincode/`` that a checkout maps from its top-level folders
#: (``schemas/``, ``sql/``: setup.py); :func:`package_code` copies them in from wherever they import from
MAPPED_SUBPACKAGES = ("schemas", "_sql")


def package_code(dest: Path | str) -> Path:
    """A clean copy of the importable ``pincode`` package at ``dest/pincode``, as a wheel would install it.

    The package folder is copied without ``__pycache__``; the subpackages of :data:`MAPPED_SUBPACKAGES`
    that a checkout keeps outside it (``schemas/`` -> ``pincode/schemas``, ``sql/`` -> ``pincode/_sql``)
    are copied in from where they import from. Raises ``PincodeError`` when one cannot be found.
    """
    import pincode

    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    target = Path(dest) / "pincode"
    shutil.copytree(Path(pincode.__file__).resolve().parent, target, ignore=ignore)
    for sub in MAPPED_SUBPACKAGES:
        if (target / sub).is_dir():
            continue
        spec = importlib.util.find_spec(f"pincode.{sub}")
        where = list(spec.submodule_search_locations or []) if spec is not None else []
        if not where:
            raise PincodeError(f"tracking: package pincode.{sub} not found; cannot log the model's code")
        shutil.copytree(Path(where[0]), target / sub, ignore=ignore)
    return target


def pyfunc_signature():
    """Request: the columns of both request frames of :meth:`pincode.forecast.service.Forecaster.predict_frame`
    (every column optional: stacked pose-log tables (docs/forecast.md) with ``table``, or :data:`INPUT_COLUMNS`); params
    ``dt_s`` [s] and ``horizon_s`` [s] (0: the controls' last step). No output schema: the answer's
    columns follow the request (``robot_id, step, [ts,] x, y, theta`` or :data:`OUTPUT_COLUMNS`)."""
    from mlflow.models import ModelSignature
    from mlflow.types import ColSpec, ParamSchema, ParamSpec, Schema

    types = {"table": "string", "robot_id": "string", "ts": "string", "window_id": "long", "robot": "long"}
    columns = ("table", "robot_id", "ts", "step", "x", "y", "theta", "v", "omega") + tuple(
        c for c in INPUT_COLUMNS if c not in ("step", "v", "omega")
    )
    inputs = Schema([ColSpec(types.get(c, "double"), c, required=False) for c in columns])
    params = ParamSchema([ParamSpec("dt_s", "double", 1.0), ParamSpec("horizon_s", "long", 0)])
    return ModelSignature(inputs=inputs, params=params)


def log_forecaster(tracker: "Tracker", run_id: str, model_folder: Path | str) -> str:
    """Log ``model_folder`` as run ``run_id``'s pyfunc model; returns its ``models:/m-…`` URI.

    The model's code is the ``pincode`` package that logs it (:func:`package_code`, under the model's
    ``code/``). The run also gets the tag ``pincode.weights_sha256`` (SHA-256 of ``weights.safetensors``), which
    :meth:`pincode.registry.tracking.Tracker.register` copies onto the version. Raises ``PincodeError`` when
    ``model_folder`` has no ``config.json``.
    """
    folder = Path(model_folder)
    if not (folder / "config.json").is_file():
        raise PincodeError(f"tracking: {folder} is not a model folder (no config.json)")
    with tempfile.TemporaryDirectory(prefix="pincode-code-") as tmp:
        code = package_code(tmp)
        uri = tracker.log_python_model(
            run_id,
            MODEL_CODE,
            {MODEL_ARTIFACT: str(folder)},
            pyfunc_signature(),
            _requirements(),
            name="forecaster",
            code_paths=[str(code)],
        )
    if (folder / "weights.safetensors").is_file():
        tracker.set_run_tags(run_id, {f"pincode.{WEIGHTS_TAG}": sha256_file(folder / "weights.safetensors")})
    return uri


def forecast_frame(model: Any, frame: pd.DataFrame, dt_s: float = 1.0, horizon_s: int | None = None) -> pd.DataFrame:
    """Answer one request frame with ``model`` through the one forecast implementation,
    :meth:`pincode.forecast.service.Forecaster.predict_frame` (the CLI's and Python's too).

    Request, either: the tables of ``pincode forecast`` stacked with a column ``table``
    (``initial`` rows ``robot_id, x, y, theta[, ts]``; ``controls`` rows ``robot_id, step|ts, v, omega``
    or ``waypoints`` rows ``robot_id, x, y, theta, ts|step``; for a model with a history encoder also
    ``history`` rows ``robot_id, step (negative)|ts, x, y, theta, v, omega``), answered with ``robot_id, step[, ts],
    x, y, theta``
    for any number of robots (a joint model in spatial groups); or the window frame of
    :data:`INPUT_COLUMNS` (one row per ``window_id, robot, step`` with ``v, omega`` and the initial pose
    ``x0, y0, theta0`` read at step 0; every window the same robots and steps ``0 .. T-1``), answered with
    :data:`OUTPUT_COLUMNS`.
    """
    from pincode.forecast.service import Forecaster

    forecaster = model if isinstance(model, Forecaster) else Forecaster(model)
    return forecaster.predict_frame(frame, horizon_s=horizon_s, dt_s=dt_s)


class ForecasterPyfunc(PythonModel):
    """MLflow pyfunc: loads our model folder with ``load_artifact`` and answers :func:`forecast_frame` requests."""

    def load_context(self, context: Any) -> None:
        from pincode.forecast.service import Forecaster
        from pincode.model.artifact import load_artifact

        model = load_artifact(Path(context.artifacts[MODEL_ARTIFACT]))
        if hasattr(model, "eval"):
            model.eval()
        self.forecaster = Forecaster(model, source=str(context.artifacts[MODEL_ARTIFACT]))

    def predict(self, context: Any, model_input: pd.DataFrame, params: dict[str, Any] | None = None) -> pd.DataFrame:
        params = params or {}
        horizon = int(params.get("horizon_s", 0) or 0)
        return forecast_frame(self.forecaster, model_input, float(params.get("dt_s", 1.0)), horizon or None)
