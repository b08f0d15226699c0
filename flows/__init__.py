"""Prefect orchestration of the pincode library (issue 7).

One module per flow; each task calls one ``pincode`` function and passes paths and ids:
``ingest_month`` (flow ``ingest-month``), ``build_dataset`` (``build-dataset``),
``train_forecaster`` (``train-forecaster``), ``evaluate_register`` (``evaluate-and-register``) and
the parent ``monthly_retrain`` (``monthly-retrain``, deployed as ``monthly`` by ``prefect.yaml``).
``caching`` holds the cache-key and retry rules, ``runners`` the task-runner setting.
Nothing is imported here, so importing one flow does not import the others.
"""
