"""The Examples in the docstrings of the main entry points run and show what they say."""

import doctest
import importlib

import pytest

MODULES = (
    "gaze_pipeline.vision.pupil",  # detect_pupil
    "gaze_pipeline.vision.tracker",  # FaceTracker
    "gaze_pipeline.vision.extract",  # extract_video
    "gaze_pipeline.features",  # owlness
    "gaze_pipeline.glances.segmentation",  # segment
    "gaze_pipeline.learning.loso",  # loso_fold
    "gaze_pipeline.learning.forest_store",  # save_forest / load_forest
)


@pytest.mark.parametrize("name", MODULES)
def test_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name}: no example ran"
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} example lines failed"
