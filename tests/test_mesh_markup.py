"""The 68 iBUG points of the face mesh: a map onto distinct vertices of the right parts of the mesh,
and the rule that corrected the published map (``benchmarks/mesh_markup_check.py``)."""

import json

import numpy as np
import pytest

from gaze_pipeline.markup import LEFT_EYE, N_LANDMARKS, RIGHT_EYE
from gaze_pipeline.vision.mesh_markup import (
    IBUG68_FROM_MESH,
    MESH_FACE_OVAL,
    MESH_LEFT_EYE,
    MESH_LEFT_EYEBROW,
    MESH_LIPS,
    MESH_RIGHT_EYE,
    MESH_RIGHT_EYEBROW,
    N_MESH_VERTICES,
)


def test_the_map_names_68_distinct_mesh_vertices():
    assert IBUG68_FROM_MESH.shape == (N_LANDMARKS,)
    assert np.issubdtype(IBUG68_FROM_MESH.dtype, np.integer)
    assert IBUG68_FROM_MESH.min() >= 0 and IBUG68_FROM_MESH.max() < N_MESH_VERTICES
    assert len(set(IBUG68_FROM_MESH.tolist())) == N_LANDMARKS
    with pytest.raises(ValueError):
        IBUG68_FROM_MESH[0] = 1


def test_each_part_lies_on_its_contour_on_the_persons_side():
    parts = [
        (slice(0, 17), MESH_FACE_OVAL),
        (slice(17, 22), MESH_RIGHT_EYEBROW),
        (slice(22, 27), MESH_LEFT_EYEBROW),
        (RIGHT_EYE, MESH_RIGHT_EYE),
        (LEFT_EYE, MESH_LEFT_EYE),
        (slice(48, 68), MESH_LIPS),
    ]
    for points, contour in parts:
        off = set(IBUG68_FROM_MESH[points].tolist()) - set(contour)
        assert not off, (points, off)
    # the nose is on none of them
    assert not set(IBUG68_FROM_MESH[27:36].tolist()) & {*MESH_FACE_OVAL, *MESH_LIPS, *MESH_RIGHT_EYE}


def test_the_eye_corners_are_mediapipes():
    # outer, inner of the person's right eye (iBUG 36, 39); inner, outer of the left (42, 45): the
    # corners MediaPipe builds its iris crops from, so both front ends' eye boxes mean the same
    assert IBUG68_FROM_MESH[[36, 39, 42, 45]].tolist() == [33, 133, 362, 263]
    # the chin's lowest point is the mesh's
    assert IBUG68_FROM_MESH[8] == 152


def _errors_where_published_is_best(check):
    published = np.array(check.PUBLISHED_IBUG68_FROM_MESH)
    every = np.full((68, N_MESH_VERTICES), 0.5)
    every[np.arange(68), published] = 0.02
    return published, every, np.full(68, 0.02)


def test_the_rule_keeps_a_published_map_that_fits(bench):
    check = bench("mesh_markup_check")
    published, every, dlib = _errors_where_published_is_best(check)
    proposed, changed = check.propose(every, dlib)
    assert changed == [] and np.array_equal(proposed, published)


def test_the_rule_moves_a_point_clearly_off_and_the_one_whose_vertex_it_takes(bench):
    check = bench("mesh_markup_check")
    published, every, dlib = _errors_where_published_is_best(check)
    # iBUG 19 fits 20's vertex far better (it is off by 5x dlib's error); 20 fits vertex 65
    every[19, published[19]], every[19, published[20]] = 0.10, 0.03
    every[20, 65] = 0.021
    # iBUG 40 is only a little off: kept
    every[40, published[40]], every[40, 154] = 0.03, 0.025
    proposed, changed = check.propose(every, dlib)
    assert changed == [19, 20]
    assert proposed[19] == published[20] and proposed[20] == 65
    assert len(set(proposed.tolist())) == 68


def test_markup_files_read_as_zero_based_x_y(bench, tmp_path):
    check = bench("mesh_markup_check")
    points = np.arange(136, dtype=float).reshape(68, 2)
    pts = tmp_path / "a.pts"
    pts.write_text("version: 1\nn_points: 68\n{\n" + "".join(f"{x} {y}\n" for x, y in points + 1) + "}\n")
    assert np.array_equal(check.read_markup(pts), points)
    ljson = tmp_path / "b.ljson"  # menpo's: [y, x]
    ljson.write_text(json.dumps({"groups": {"LJSON": {"landmarks": {"points": points[:, ::-1].tolist()}}}}))
    assert np.array_equal(check.read_markup(ljson), points)
