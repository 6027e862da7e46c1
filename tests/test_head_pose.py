import cv2
import numpy as np
import pandas as pd
import pytest

from gaze_pipeline.features import HEAD_POSE_FEATURES
from gaze_pipeline.markup import N_LANDMARKS
from gaze_pipeline.vision.head_pose import (
    camera_matrix,
    euler_angles,
    generic_head_model,
    head_pose,
    head_pose_table,
    rotation_matrix,
)

SIZE = (800, 600)


def project(model, yaw, pitch, roll, t=(40.0, -25.0, 650.0)):
    rvec = cv2.Rodrigues(rotation_matrix(yaw, pitch, roll))[0]
    return cv2.projectPoints(model, rvec, np.array(t), camera_matrix(SIZE), None)[0][:, 0]


def test_generic_head_is_a_symmetric_face_with_the_nose_forward():
    m = generic_head_model()
    assert m.shape == (N_LANDMARKS, 3)
    # Person's right eye (36-41) on the image's left, 63 mm between the eye centres.
    assert np.linalg.norm(m[42:48].mean(0) - m[36:42].mean(0)) == pytest.approx(63.0)
    assert m[36:42, 0].mean() < 0 < m[42:48, 0].mean()
    # Mirror pairs: the jaw's ends and the mouth corners.
    for a, b in ((0, 16), (48, 54), (36, 45)):
        np.testing.assert_allclose(m[a] * [-1, 1, 1], m[b], atol=1.5)
    assert m[30, 2] == m[:, 2].min()  # the nose tip is nearest the camera
    assert m[8, 1] == m[:, 1].max()  # the chin is lowest


@pytest.mark.parametrize(
    "yaw,pitch,roll", [(0, 0, 0), (25, 0, 0), (-30, 10, 0), (0, -20, 0), (10, 15, -12), (-15, -10, 8)]
)
def test_solvepnp_recovers_the_pose_of_projected_landmarks(yaw, pitch, roll):
    m = generic_head_model()
    np.testing.assert_allclose(
        head_pose(project(m, yaw, pitch, roll)[None], SIZE)[0], [yaw, pitch, roll], atol=0.05
    )


def test_pose_of_another_face_with_landmark_noise_is_close():
    # A face that is not the model (5% wider, 10% flatter, 1-px landmark noise) still gives the pose within a
    # few degrees plus a share of the angle (a flatter face turns its landmarks less): the generic
    # head serves drivers whose faces it is not.
    rng = np.random.default_rng(0)
    m = generic_head_model() * [1.05, 0.97, 0.9]
    truth = np.array([[20.0, -8.0, 5.0], [-25.0, 12.0, -6.0], [5.0, 18.0, 0.0]])
    pts = np.stack([project(m, *t) + rng.normal(0, 1.0, (N_LANDMARKS, 2)) for t in truth])
    err = np.abs(head_pose(pts, SIZE) - truth)
    assert (err < 2.0 + 0.3 * np.abs(truth)).all(), err


def test_pose_signs_follow_the_documented_convention():
    m = generic_head_model()
    frontal = project(m, 0, 0, 0)
    right = project(m, 20, 0, 0)  # toward the person's right: the nose moves to the image's left
    assert right[30, 0] < frontal[30, 0]
    up = project(m, 0, 15, 0)
    assert up[30, 1] < frontal[30, 1]
    np.testing.assert_allclose(euler_angles(rotation_matrix(12, -7, 3)), [12, -7, 3], atol=1e-9)


def test_head_pose_table_leaves_frames_without_a_face_empty():
    pts = project(generic_head_model(), 10, 5, 0)
    row = {f"x{i}": pts[i, 0] for i in range(N_LANDMARKS)} | {f"y{i}": pts[i, 1] for i in range(N_LANDMARKS)}
    table = pd.DataFrame([row, {k: np.nan for k in row}])
    table.insert(0, "frame", [0, 1])
    table.insert(1, "timestamp_s", [0.0, 1 / 30])
    out = head_pose_table(table, SIZE)
    assert list(out.columns) == ["frame", "timestamp_s", *HEAD_POSE_FEATURES]
    np.testing.assert_allclose(out.iloc[0][list(HEAD_POSE_FEATURES)].to_numpy(float), [10, 5, 0], atol=0.05)
    assert out.iloc[1][list(HEAD_POSE_FEATURES)].isna().all()


def test_geometric_feature_sets_are_offered_only_when_asked():
    from gaze_pipeline.features import EYE_FEATURES
    from gaze_pipeline.learning import compared_features

    assert set(compared_features()) == {"head", "head_eye"}  # the paper's protocol is unchanged
    sets = compared_features(geometric=True)
    assert sets["head_geometric"] == list(HEAD_POSE_FEATURES)
    assert sets["head_geometric_eye"] == list(HEAD_POSE_FEATURES) + list(EYE_FEATURES)


def test_a_forest_trains_on_the_geometric_angles():
    from gaze_pipeline.annotations import REGIONS
    from gaze_pipeline.learning import Preset, votes_on_drivers

    rng = np.random.default_rng(1)
    region = np.repeat(np.array(REGIONS, dtype=object), 15)
    yaw = np.repeat(np.linspace(-30, 30, 6), 15)  # the regions lie at different yaws
    rows = [
        pd.DataFrame(
            {"driver": d, "region": region, "head_yaw": yaw + rng.normal(0, 1, len(yaw))}
            | {"head_pitch": rng.normal(0, 5, len(yaw)), "head_roll": rng.normal(0, 5, len(yaw))}
        )
        for d in ("a", "b")
    ]
    features = pd.concat(rows, ignore_index=True)
    test = features[features.driver == "b"]
    classes, proba = votes_on_drivers(
        features,
        ["a"],
        test[list(HEAD_POSE_FEATURES)].to_numpy(),
        Preset(n_estimators=10),
        0,
        "head_geometric",
    )
    assert (classes[proba.argmax(axis=1)] == test.region.to_numpy()).mean() > 0.8
