"""Steps 2 and 3 of the face mesh: the 468 points on a face's crop, the iris on an eye's."""

import numpy as np

from gaze_pipeline.vision.eye_visibility import Iris
from gaze_pipeline.vision.mesh.models import _model, _tensor
from gaze_pipeline.vision.mesh.regions import Roi, roi_of_eye

N_MESH = 468


def fit_mesh(image: np.ndarray, roi: Roi) -> tuple[np.ndarray, float]:
    """Step 2: the 468-point face landmark model on the crop ``roi``.

    Parameters
    ----------
    image : ndarray of shape (height, width, 3) or (height, width), uint8
        RGB, or grayscale (fed to the model as three equal channels).
    roi : Roi

    Returns
    -------
    mesh : ndarray of shape (468, 2), frame pixels
    presence : float
        The model's face-presence score, a sigmoid in [0, 1].
    """
    model = _model("landmarks")
    points, flag = model(_tensor(roi.crop(image, model.size), 255.0))
    presence = float(1.0 / (1.0 + np.exp(-np.clip(flag.ravel()[0], -100, 100))))
    return roi.to_frame(points.reshape(N_MESH, 3)[:, :2], model.size), presence


def fit_iris(image: np.ndarray, corner_a: np.ndarray, corner_b: np.ndarray, mirrored: bool) -> Iris:
    """The iris landmark model on one eye, cropped from its corners.

    Parameters
    ----------
    image : ndarray of shape (height, width, 3) or (height, width), uint8
        RGB, or grayscale (fed to the model as three equal channels).
    corner_a, corner_b : ndarray of shape (2,)
        The eye's corners, left then right in the image.
    mirrored : bool
        Mirror the crop (the person's left eye: the model knows the other one).
    """
    model = _model("iris")
    roi = roi_of_eye(corner_a, corner_b)
    contour, iris = model(_tensor(roi.crop(image, model.size, flip=mirrored), 255.0))
    points = roi.to_frame(
        np.vstack([iris.reshape(5, 3), contour.reshape(71, 3)])[:, :2], model.size, mirrored
    )
    iris, contour = points[:5], points[5:]
    radius = float(np.linalg.norm(iris[1:] - iris[0], axis=1).mean())
    return Iris(iris[0], radius, contour)


# -- the tracker --------------------------------------------------------------------------------------
