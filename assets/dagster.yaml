# The project's instance settings, copied into $DAGSTER_HOME (data/dagster_home unless set) by
# `gaze-pipeline demo` and `gaze-pipeline dev` when it has no dagster.yaml of its own.
telemetry:
  enabled: false
# One machine: queue runs and run at most two at once (one per core). Beyond one machine, use the
# Helm chart's K8sRunLauncher (a pod per run) instead; nothing here changes.
concurrency:
  runs:
    max_concurrent_runs: 2
# Runs print their events to the console of `dagster dev` at INFO instead of Dagster's default
# DEBUG (step workers, resource inits, inputs and outputs: most of its lines). Dagster's events
# bypass this level, so the event log and the UI still have every one of them.
python_logs:
  python_log_level: INFO
