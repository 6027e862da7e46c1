"""Dagster definitions for gaze-pipeline: thin assets over the ``gaze_pipeline`` library."""
