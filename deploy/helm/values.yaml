# Values for Dagster's Helm chart (chart version = dagster version, 1.13.27):
#
#   docker build -t REGISTRY/gaze-pipeline:0.1.0 . && docker push REGISTRY/gaze-pipeline:0.1.0
#   kubectl create namespace dagster
#   kubectl -n dagster apply -f deploy/helm/warehouse-pvc.yaml
#   helm repo add dagster https://dagster-io.github.io/helm
#   helm upgrade --install dagster dagster/dagster --version 1.13.27 -n dagster \
#       -f deploy/helm/values.yaml --set "dagster-user-deployments.deployments[0].image.repository=REGISTRY/gaze-pipeline"
#
# Every run (one per driver partition of process_driver / evaluate_driver, or the combined
# evaluate job) is a Kubernetes Job launched by K8sRunLauncher from the code location's image;
# runs, partitions and sensor cursors live in Postgres; drives, warehouse and report live on one
# ReadWriteMany volume mounted at /data (GAZE_DATA_DIR) by the code server and every run pod.

dagster-user-deployments:
  enabled: true
  deployments:
    - name: gaze-pipeline
      image:
        repository: registry.example.com/gaze-pipeline
        tag: "0.1.0"
        pullPolicy: IfNotPresent
      dagsterApiGrpcArgs: ["--module-name", "assets.definitions"]
      port: 3030
      env:
        - name: GAZE_DATA_DIR
          value: /data
        # paper_stop: the paper's forests with the repeat-stopping rule (docs/protocol.md).
        - name: GAZE_PRESET
          value: paper_stop
      volumes:
        - name: gaze-data
          persistentVolumeClaim:
            claimName: gaze-data
      volumeMounts:
        - name: gaze-data
          mountPath: /data
      # Run pods inherit the env, volumes and volume mounts above.
      includeConfigInLaunchedRuns:
        enabled: true
      resources:
        requests: {cpu: 250m, memory: 1Gi}
        limits: {memory: 2Gi}

runLauncher:
  type: K8sRunLauncher
  config:
    k8sRunLauncher:
      # One fold (a driver of evaluate_driver) per pod: two cores, flat memory (forests are grown
      # 200 trees at a time; a 2000-tree fold of 11 drivers peaked at 0.6-0.8 GB).
      runK8sConfig:
        containerConfig:
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 4Gi}

# The chart's own Postgres (for a managed database: enabled: false and postgresqlHost /
# postgresqlUsername / postgresqlPassword of yours, with generatePostgresqlPasswordSecret: false).
postgresql:
  enabled: true
  postgresqlUsername: dagster
  postgresqlDatabase: dagster
  postgresqlPassword: change-me
  # The driver dagster-postgres installs: with SQLAlchemy 2.1 a plain "postgresql" URL loads
  # psycopg 3, which is not in the image (deploy/postgres/dagster.yaml, tests/test_postgres.py).
  postgresqlScheme: postgresql+psycopg2
generatePostgresqlPasswordSecret: true

dagsterDaemon:
  enabled: true
  runCoordinator:
    enabled: true
    type: QueuedRunCoordinator
    config:
      queuedRunCoordinator:
        # Folds running at once across the cluster (each asks for two cores).
        maxConcurrentRuns: 20

telemetry:
  enabled: false
