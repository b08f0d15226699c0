# Prefect deployments of pincode (issue 7). `prefect --no-prompt deploy --all` from the repo root
# (infra/demo.sh does it) registers deployment `monthly` of flow `monthly-retrain`, so that
#   prefect deployment run 'monthly-retrain/monthly' [-p month=2026-11]
# runs the whole retrain on a worker of the process pool (infra/services.sh starts one).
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
      profile: demo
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
