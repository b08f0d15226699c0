# Prefect deployments of pincode: two deployments of flow `monthly-retrain`, each run on a worker of the
# process pool (infra/services.sh). `prefect --no-prompt deploy --name monthly` from the repo root registers
# production's (`--all` both); `make demo` registers only `monthly-demo` (infra/deploy_demo.sh):
#   monthly       the production retrain: profile `production` (the bench model, a gate with real
#                 margins: 5 % below the calibrated unicycle, 2 % below the champion), scheduled monthly;
#                 prefect deployment run 'monthly-retrain/monthly' [-p month=2026-11]
#   monthly-demo  what `make demo` runs: profile `demo` (minutes on a 2-core CPU, a relaxed gate, its own
#                 registered model `pincode-forecaster-demo`), never scheduled.
name: pincode
prefect-version: 3.9.4

build: null
push: null

# The worker runs flow code from the checkout it was started in (PINCODE_ROOT, set by
# infra/services.sh); the placeholder is resolved on the worker when a run starts.
pull:
  - prefect.deployments.steps.set_working_directory:
      directory: "{{ $PINCODE_ROOT }}"

deployments:
  - name: monthly
    description: "Monthly retrain: ingest last month, rebuild the dataset, train, evaluate, gate, register."
    entrypoint: flows/monthly_retrain.py:monthly_retrain
    work_pool:
      name: pincode-process
    parameters:
      source: data/source/poses
      profile: production
      data_root: data
      task_runner: local
    schedules:
      - cron: "0 3 1 * *"        # 03:00 UTC on the 1st; month defaults to the month before
        timezone: "UTC"
        active: true
    # Never two retrains at once: a trigger that arrives while one runs waits for it (ENQUEUE);
    # CANCEL_NEW would drop it instead.
    concurrency_limit:
      limit: 1
      collision_strategy: ENQUEUE
    tags: [retrain, pincode]

  - name: monthly-demo
    description: "The demo retrain (make demo): the demo profile's small model and relaxed gate; not scheduled."
    entrypoint: flows/monthly_retrain.py:monthly_retrain
    work_pool:
      name: pincode-process
    parameters:
      source: data/source/poses
      profile: demo
      data_root: data
      task_runner: local
    schedules: []
    # Never two retrains at once: a trigger that arrives while one runs waits for it (ENQUEUE);
    # CANCEL_NEW would drop it instead.
    concurrency_limit:
      limit: 1
      collision_strategy: ENQUEUE
    tags: [retrain, pincode, demo]
