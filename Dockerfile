# The gaze-pipeline code location for Dagster's Helm chart (deploy/helm/values.yaml): the user
# deployment's gRPC server and, with K8sRunLauncher, every run pod use this image.
#
#   docker build -t gaze-pipeline:0.1.0 .
#
# The warehouse, drives and forests' inputs live on a volume every pod mounts at /data
# (GAZE_DATA_DIR); the instance (runs, partitions, sensor cursors) lives in Postgres.
FROM python:3.11-slim-bookworm

# OpenCV's headless wheel needs glib; dlib-bin's wheel needs the C++ runtime (in the base image).
RUN apt-get update \
    && apt-get install -y --no-install-recommends libglib2.0-0 libgomp1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/gaze-pipeline
COPY pyproject.toml README.md ./
COPY gaze_pipeline ./gaze_pipeline
COPY assets ./assets
COPY workspace.yaml ./
# k8s: dagster-k8s (K8sRunLauncher, k8s_job_executor) and dagster-postgres (the instance's storage).
RUN pip install --no-cache-dir ".[k8s]"

ENV GAZE_DATA_DIR=/data \
    PYTHONUNBUFFERED=1
EXPOSE 3030
# The Helm chart overrides this with its own dagster api grpc arguments (values.yaml).
CMD ["dagster", "api", "grpc", "-h", "0.0.0.0", "-p", "3030", "-m", "assets.definitions"]
