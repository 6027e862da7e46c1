# Dagster's instance in PostgreSQL, for several people or machines sharing one instance: runs, their
# events and materializations, schedule and sensor ticks and cursors, and the drivers' partitions.
# Copy to $DAGSTER_HOME/dagster.yaml and set the DAGSTER_PG_* variables; needs the postgres extra
# (pip install -e ".[postgres]"). Without a dagster.yaml of its own the instance is SQLite files in
# $DAGSTER_HOME. tests/test_postgres.py runs the sensor and a run on this file.
storage:
  postgres:
    postgres_db:
      hostname: {env: DAGSTER_PG_HOST}
      port: {env: DAGSTER_PG_PORT}
      username: {env: DAGSTER_PG_USER}
      password: {env: DAGSTER_PG_PASSWORD}
      db_name: {env: DAGSTER_PG_DB}
      # The driver dagster-postgres installs: SQLAlchemy 2.1 would take psycopg 3 for "postgresql".
      scheme: postgresql+psycopg2
# The rest as in assets/dagster.yaml (see there why).
telemetry:
  enabled: false
concurrency:
  runs:
    max_concurrent_runs: 2
python_logs:
  python_log_level: INFO
