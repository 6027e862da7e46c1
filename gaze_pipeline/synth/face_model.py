"""A real frontal photo lifted to a 3D head: fitted landmarks, a generic depth, a dense mesh.

The photo's 68 landmarks (fitted with the pipeline's own aligner) are scaled to millimetres by a
63-mm inter-ocular distance, given a generic face depth (an ellipsoidal head plus a nose ridge),
and extended with forehead, temple, ear and neck points so the warped photo covers the whole head.
Everything is in head coordinates: x to the image's right, y down, z toward the camera, origin
between the eye centres.
"""

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import Delaunay

from gaze_pipeline.errors import SourcePhotoError
from gaze_pipeline.markup import LEFT_EYE, RIGHT_EYE
from gaze_pipeline.vision.extract import VisionPath
from gaze_pipeline.vision.face import FaceDetector

INTER_OCULAR_MM = 63.0
#: Depth of the nose landmarks 27-35 in front of the ellipsoid, mm.
_NOSE_DEPTH = {27: 6, 28: 11, 29: 16, 30: 22, 31: 10, 32: 13, 33: 16, 34: 13, 35: 10}
#: Ellipsoidal head: half-width, half-height (mm), its depth and the height of its centre.
_HEAD_A, _HEAD_B, _HEAD_D, _HEAD_Y0 = 80.0, 125.0, 75.0, 20.0
#: Both eyes' contour landmarks.
_EYES = np.r_[RIGHT_EYE, LEFT_EYE]


@dataclass(frozen=True)
class FaceModel:
    """A textured 3D head mesh built from one photo.

    Attributes
    ----------
    texture : ndarray of shape (h, w), uint8
        The grayscale photo, eyes painted over with lid skin.
    alpha : ndarray of shape (h, w), float32
        1 inside the head, fading to 0 at the mesh border.
    uv : ndarray of shape (n, 2), float32
        Texture pixel of each mesh vertex; the first 68 are the landmarks.
    points : ndarray of shape (n, 3), float64
        Vertex positions, mm, head coordinates.
    triangles : ndarray of shape (m, 3), int
    name : str
        The photo's name.
    """

    texture: np.ndarray
    alpha: np.ndarray
    uv: np.ndarray
    points: np.ndarray
    triangles: np.ndarray
    name: str


def generic_depth(xy: np.ndarray) -> np.ndarray:
    """z (mm, toward the camera) of an ellipsoidal head at head-plane points ``xy`` (n, 2) mm."""
    u = (xy[:, 0] / _HEAD_A) ** 2 + ((xy[:, 1] - _HEAD_Y0) / _HEAD_B) ** 2
    return _HEAD_D * np.sqrt(np.clip(1 - u, 0.02, None)) - _HEAD_D


def _dense_points(lm: np.ndarray) -> np.ndarray:
    """Forehead, crown, temple, ear and neck points around 68 landmarks (mm, head plane)."""
    brows = lm[17:27]
    jaw = lm[0:17]
    chin_y = lm[8, 1]
    extra = [brows + [0, -28], brows * [1.08, 1] + [0, -62], brows * [1.15, 1] + [0, -95]]
    centre = jaw.mean(axis=0)
    outward = (jaw - centre) / np.linalg.norm(jaw - centre, axis=1, keepdims=True)
    extra += [jaw + 14 * outward, jaw + 30 * outward]
    neck_x = np.linspace(-45, 45, 5)
    extra += [
        np.stack([neck_x, np.full(5, chin_y + 35)], 1),
        np.stack([neck_x * 1.1, np.full(5, chin_y + 75)], 1),
    ]
    return np.concatenate(extra)


def _paint_eyes(gray: np.ndarray, lm_px: np.ndarray) -> np.ndarray:
    """Paint each eye with the lid skin just above it, so the renderer draws its own eyes."""
    out = gray.copy()
    for eye in (lm_px[RIGHT_EYE], lm_px[LEFT_EYE]):
        width = np.linalg.norm(eye[3] - eye[0])
        mask = np.zeros_like(gray)
        hull = cv2.convexHull(np.round(eye).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 255)
        mask = cv2.dilate(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5)))
        above = eye[1:3].mean(axis=0) - [0, 0.35 * width]
        y, x = int(above[1]), int(above[0])
        r = max(2, int(width * 0.1))
        skin = float(np.median(gray[y - r : y + r, x - r : x + r]))
        out[mask > 0] = skin
        out = np.where(mask > 0, cv2.GaussianBlur(out, (0, 0), 2), out)
    return out


def build_face_model(gray: np.ndarray, name: str) -> FaceModel:
    """Fit, lift and mesh a frontal face photo.

    Parameters
    ----------
    gray : ndarray of shape (h, w), uint8
        A frontal photo with one face of at least ~80 px.
    name : str

    Raises
    ------
    SourcePhotoError
        If no face is found, or the face is too close to the photo's border for the mesh.
    """
    vision = VisionPath(detector=FaceDetector(upsample=1, threshold=0.0), follow=False)
    result = vision(gray)
    if result.face is None:
        raise SourcePhotoError(f"{name}: no frontal face found; use a frontal, evenly lit photo")
    lm_px = result.landmarks
    right, left = lm_px[RIGHT_EYE].mean(axis=0), lm_px[LEFT_EYE].mean(axis=0)
    eyes = (right + left) / 2
    mm_per_px = INTER_OCULAR_MM / np.linalg.norm(right - left)
    lm = (lm_px - eyes) * mm_per_px
    xy = np.concatenate([lm, _dense_points(lm)])
    uv = xy / mm_per_px + eyes
    h, w = gray.shape
    if uv.min() < 0 or uv[:, 0].max() > w - 1 or uv[:, 1].max() > h - 1:
        raise SourcePhotoError(
            f"{name}: the head is too close to the photo's border; crop it with more margin"
        )
    z = generic_depth(xy)
    for i, dz in _NOSE_DEPTH.items():
        z[i] += dz
    z[_EYES] -= 2.0  # eyes sit slightly back in their sockets
    triangles = Delaunay(xy).simplices

    alpha = np.zeros((h, w), np.float32)
    hull = cv2.convexHull(np.round(uv).astype(np.int32))
    cv2.fillConvexPoly(alpha, hull, 1.0)
    feather = max(3, int(8 / mm_per_px))
    alpha = cv2.erode(alpha, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (feather, feather)))
    alpha = cv2.GaussianBlur(alpha, (0, 0), feather / 2)
    return FaceModel(
        texture=_paint_eyes(gray, lm_px),
        alpha=alpha,
        uv=uv.astype(np.float32),
        points=np.column_stack([xy, z]),
        triangles=triangles,
        name=name,
    )


def usable_face_models(photos: list[tuple[str, np.ndarray]]) -> tuple[dict[str, FaceModel], dict[str, str]]:
    """The face model of each photo that can serve as a source face, by name, and why each other
    photo cannot (no frontal face, head too close to the border), by name."""
    models, refused = {}, {}
    for name, gray in photos:
        try:
            models[name] = build_face_model(gray, name)
        except SourcePhotoError as err:
            refused[name] = str(err).removeprefix(f"{name}: ")
    return models, refused


def source_photos(faces_dir: str | Path | None) -> list[tuple[str, np.ndarray]]:
    """The source photos: the user's folder of photos, or the scikit-image astronaut and its mirror
    image (a second identity at no cost)."""
    if faces_dir is None:
        import skimage.data

        gray = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
        return [("astronaut", gray), ("astronaut-mirrored", np.ascontiguousarray(gray[:, ::-1]))]
    faces_dir = Path(faces_dir)
    paths = sorted(p for p in faces_dir.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png", ".bmp"))
    if not paths:
        raise SourcePhotoError(f"{faces_dir}: no .jpg/.jpeg/.png/.bmp photos")
    photos = []
    for p in paths:
        gray = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if gray is None:
            raise SourcePhotoError(f"{p}: not an image OpenCV can read")
        photos.append((p.name, gray))
    return photos


@dataclass(frozen=True)
class Identity:
    """Geometric morphs that make one driver's face from a source face (factors around 1)."""

    eye_spacing: float
    face_width: float
    face_height: float
    nose_length: float
    jaw_width: float

    @classmethod
    def draw(cls, rng: np.random.Generator) -> "Identity":
        u = rng.uniform
        return cls(u(0.93, 1.07), u(0.9, 1.1), u(0.92, 1.08), u(0.85, 1.2), u(0.9, 1.1))

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Morphed copy of a face model's vertices (the first 68 are the landmarks)."""
        p = points.copy()
        p[:, 0] *= self.face_width
        p[:, 1] *= self.face_height
        p[_EYES, 0] *= self.eye_spacing
        p[27:36, 1] *= self.nose_length
        p[27:36, 2] *= self.nose_length
        p[0:17, 0] *= self.jaw_width
        return p
