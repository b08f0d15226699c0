"""pincode: physics-informed, goal-conditioned neural CDEs for warehouse-fleet motion forecasting.

The library. It never imports Prefect (``flows/`` orchestrates) and does no work at import time.
The public API is listed by area; import from the sub-packages:

- ``pincode.sim``: the warehouse fleet simulator (embedded default source).
- ``pincode.lake``: ingest, validation, quarantine and the DuckDB/Parquet lake.
- ``pincode.data``: 1 Hz resampling, windowing, datasets and the torch loader.
- ``pincode.model``: autoencoder, latent CDE, losses, model artifacts.
- ``pincode.train``: the training loop and its stages.
- ``pincode.eval``: baselines, metrics and reports.
"""

__version__ = "0.1.0"
