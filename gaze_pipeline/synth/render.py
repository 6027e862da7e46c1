"""Render sample drives: driver-camera video with known head pose, eye pose and glance labels.

A drive folder is the pipeline's input contract (see :mod:`gaze_pipeline.synth`). Each frame
rotates and projects the driver's textured head mesh through a pinhole camera placed off-axis as
in the study's vehicles, warps the photo triangle by triangle onto the cabin, draws the eyes
(sclera, iris, pupil, lids with blinks, a corneal glint) at the pose the behaviour gives, and
applies the camera's troubles: gain and gamma drift, dark bridge periods, glare, sensor noise,
vibration and motion blur.
"""

from dataclasses import asdict, dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from gaze_pipeline.markup import LEFT_EYE, N_LANDMARKS, RIGHT_EYE
from gaze_pipeline.synth.behaviour import VEHICLES, Motion, Strategy, wander
from gaze_pipeline.synth.face_model import FaceModel, Identity

RENDERER_VERSION = "1.3"
#: Glasses reflect where the lighting's ``sky`` plus the lenses' facing of the window exceeds this.
_SKY_REFLECTS = 0.55
WIDTH, HEIGHT, FPS = 800, 600, 30.0
#: The head turns about a pivot behind and below the eyes (the neck), mm in head coordinates.
_PIVOT = np.array([0.0, 70.0, 95.0])
_IRIS_MM, _PUPIL_MM, _EYEBALL_MM = 6.0, 2.2, 12.0
#: Lid-globe synergy: the upper and lower lids follow the eye's vertical rotation by these shares
#: of the iris's vertical travel, so the iris stays between the lids when the driver looks down.
_UPPER_LID_FOLLOW, _LOWER_LID_FOLLOW = 0.7, 0.35
#: The cornea: its centre of curvature ahead of the eyeball's centre, its radius, and the half-angle
#: of the cap it covers, as seen from the eyeball's centre.
_CORNEA_CENTRE_MM, _CORNEA_RADIUS_MM, _CORNEA_HALF_ANGLE_DEG = 5.7, 7.8, 35.0
#: Head orientation relative to the camera beyond which the study's detector fails (notes: 30-40 deg).
DETECTABLE_YAW, DETECTABLE_PITCH = 30.0, 25.0


@dataclass(frozen=True)
class DriverSpec:
    """Everything that makes one rendered driver; saved as ``drive.json``."""

    driver_id: str
    vehicle: str
    seed: int
    photo: str
    strategy: Strategy
    identity: Identity
    seat_mm: tuple[float, float, float]
    glasses: bool = False

    def as_dict(self) -> dict:
        d = asdict(self)
        d["camera"] = VEHICLES[self.vehicle]["camera"]
        d["renderer_version"] = RENDERER_VERSION
        return d


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Rotation in camera axes (x right, y down, z away) for a head turning ``yaw`` to the driver's
    right, ``pitch`` up and ``roll``, degrees: intrinsic yaw about y, then pitch about x (up is -y,
    so its sign flips), then roll about z."""
    return Rotation.from_euler("YXZ", [yaw, -pitch, roll], degrees=True).as_matrix()


def cabin_background(vehicle: str) -> np.ndarray:
    """A static cabin behind the driver (a little larger than the frame, for vibration)."""
    rng = np.random.default_rng(sum(map(ord, vehicle)))  # the same cabin for every driver of a vehicle
    h, w = HEIGHT + 20, WIDTH + 20
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    bg = 70 + 30 * (1 - yy / h) + 8 * np.sin(xx / 90.0)
    window = np.array([[0, 0], [int(w * 0.42), 0], [int(w * 0.30), int(h * 0.55)], [0, int(h * 0.62)]])
    cv2.fillConvexPoly(bg, window.astype(np.int32), 175.0 if vehicle == "equinox" else 160.0)
    cv2.line(bg, (int(w * 0.36), 0), (int(w * 0.25), int(h * 0.6)), 45.0, 26)  # the B-pillar
    cv2.ellipse(bg, (w // 2 + 40, int(h * 0.30)), (150, 120), 0, 0, 360, 52.0, -1)  # headrest
    cv2.rectangle(bg, (w // 2 - 150, int(h * 0.62)), (w // 2 + 230, h), 40.0, -1)  # seat back
    cv2.line(bg, (w // 2 + 220, int(h * 0.55)), (w // 2 - 60, h), 30.0, 30)  # seat belt
    bg += cv2.GaussianBlur(rng.normal(0, 12, (h, w)).astype(np.float32), (0, 0), 6)
    return np.clip(cv2.GaussianBlur(bg, (0, 0), 1.5), 0, 255).astype(np.float32)


@dataclass(frozen=True)
class Lighting:
    """Per-frame imaging conditions; arrays of shape (n,)."""

    gain: np.ndarray
    gamma: np.ndarray
    dark: np.ndarray  # bool: a bridge or tunnel
    glare: np.ndarray  # glare amplitude, grey levels
    glare_xy: np.ndarray  # (n, 2) glare centre, pixels
    shake: np.ndarray  # (n, 2) vibration, pixels
    sky: np.ndarray  # how much bright window and sky a pair of glasses would mirror, standard units

    def clear(self, glasses: bool) -> np.ndarray:
        """Frames (bool, shape (n,)) whose light shows the face and eyes: no bridge, no glare and,
        for a glasses wearer, no bright sky in the lenses."""
        clear = self.condition == "normal"
        return clear & (self.sky <= _SKY_REFLECTS) if glasses else clear

    @property
    def condition(self) -> np.ndarray:
        return np.where(self.dark, "dark", np.where(self.glare > 0, "glare", "normal"))


def simulate_lighting(rng: np.random.Generator, n: int, fps: float) -> Lighting:
    t = np.arange(n) / fps
    phase = rng.uniform(0, 2 * np.pi, 3)
    gain = 1 + 0.12 * np.sin(2 * np.pi * t / 23 + phase[0]) + 0.06 * np.sin(2 * np.pi * t / 7.3 + phase[1])
    gamma = 1 + 0.1 * np.sin(2 * np.pi * t / 31 + phase[2])
    # Bridges and overpasses: the image goes nearly black for 0.5-1.5 s every 6-14 s.
    dark = np.zeros(n, bool)
    s = rng.uniform(2, 10)
    while s < t[-1]:
        d = rng.uniform(0.5, 1.5)
        dark |= (t >= s) & (t < s + d)
        depth = rng.uniform(0.08, 0.18)
        ramp = np.clip(np.minimum(t - s + 0.1, s + d + 0.1 - t) / 0.1, 0, 1)
        gain = gain * (1 - (1 - depth) * ramp)
        s += d + rng.uniform(6, 14)
    # Low sun: a bright flare over the face for 0.5-2 s every 6-14 s (the driver squints into it).
    glare = np.zeros(n)
    glare_xy = np.zeros((n, 2))
    s = rng.uniform(2, 15)
    while s < t[-1]:
        d = rng.uniform(0.5, 2.0)
        idx = (t >= s) & (t < s + d)
        glare[idx] = rng.uniform(120, 220)
        glare_xy[idx] = rng.uniform([300, 150], [500, 350])
        s += d + rng.uniform(6, 14)
    shake = rng.normal(0, 0.6, (n, 2))
    # Windows, sky and passing things move across a glasses wearer's lenses as the car drives: a
    # smooth random process (1-s time constant, knots every 0.25 s), so reflections come in spells
    # of a second or so and fall on every gaze region alike (a periodic one could lock onto the
    # glance cycle).
    knots = np.arange(0, t[-1] + 0.5, 0.25)
    sky = np.interp(t, knots, wander(rng, len(knots), 4.0, np.array([1.0]), 1.0)[:, 0])
    return Lighting(gain, gamma, dark, glare, glare_xy, shake, sky)


class HeadRenderer:
    """Renders one driver's head into frames; holds the per-driver precomputation."""

    def __init__(self, model: FaceModel, spec: DriverSpec) -> None:
        self.model = model
        cam = VEHICLES[spec.vehicle]["camera"]
        self.focal = cam["focal_px"]
        self.camera = rotation(cam["yaw_deg"], cam["pitch_deg"], 0.0)
        pts = spec.identity.apply(model.points)
        self.points = pts * [1, 1, -1]  # head z toward the camera -> camera z away from it
        self.pivot = _PIVOT * [1, 1, -1]
        x, y, z = spec.seat_mm
        self.translation = np.array([x, y, cam["distance_mm"] + z])
        self.background = cabin_background(spec.vehicle)
        self.src_uv = model.uv[model.triangles].astype(np.float64)  # (m, 3, 2) texture triangles
        self.src_area = _signed_area(self.src_uv)
        rng = np.random.default_rng(spec.seed + 1)
        self.noise_bank = [rng.normal(0, 4.5, (HEIGHT, WIDTH)).astype(np.float32) for _ in range(6)]
        self.defocus = float(rng.uniform(0.5, 1.2))  # lens focus differs per drive
        self.glint = rng.random() < 0.7
        # Eyeglasses: rims, and lens reflections that wash out the eyes at some head angles.
        self.glasses = spec.glasses
        self.reflection_phase = float(rng.uniform(0, 2 * np.pi))

    def to_camera(self, points: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Head-space points (n, 3), mm, to camera space (the camera at the origin), mm."""
        return (points - self.pivot) @ rot.T + self.pivot + self.translation

    def pinhole(self, cam: np.ndarray, shake: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera-space points (n, 3), mm, to pixels (n, 2) and depths (n,), mm."""
        uv = self.focal * cam[:, :2] / cam[:, 2:3] + [WIDTH / 2 + shake[0], HEIGHT / 2 + shake[1]]
        return uv, cam[:, 2]

    def project(
        self, points: np.ndarray, rot: np.ndarray, shake: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        return self.pinhole(self.to_camera(points, rot), shake)

    def head_rotation(self, yaw: float, pitch: float, roll: float) -> np.ndarray:
        return self.camera @ rotation(yaw, pitch, roll)

    def eye_landmarks(self, openness: float, eye_pitch: float) -> np.ndarray:
        """Head-space landmarks with the lids following ``eye_pitch`` (degrees, + up) and the upper
        lids lowered for ``openness`` (1 open, 0 shut)."""
        pts = self.points[:N_LANDMARKS].copy()
        travel = -_EYEBALL_MM * np.sin(np.radians(eye_pitch))  # the iris's drop, mm (y is down)
        for eye in (RIGHT_EYE, LEFT_EYE):
            # A view of the eye's six points: outer corner, upper lid (1, 2), inner corner, lower lid.
            contour = pts[eye]
            contour[[1, 2], 1] += _UPPER_LID_FOLLOW * travel
            contour[[4, 5], 1] += _LOWER_LID_FOLLOW * travel
            for upper, lower in ((1, 5), (2, 4)):
                contour[upper] = contour[lower] + openness * (contour[upper] - contour[lower])
        return pts

    def render(self, frame_no: int, motion: Motion, light: Lighting) -> tuple[np.ndarray, dict]:
        """One frame (uint8, HEIGHT x WIDTH) and its truth row."""
        i = frame_no
        rot = self.head_rotation(motion.head_yaw[i], motion.head_pitch[i], motion.head_roll[i])
        shake = light.shake[i]
        uv, depth = self.project(self.points, rot, shake)
        sx, sy = int(round(10 + shake[0])), int(round(10 + shake[1]))
        frame = self.background[sy : sy + HEIGHT, sx : sx + WIDTH].copy()
        box = self._warp_face(frame, uv, depth)
        landmarks_3d = self.eye_landmarks(float(motion.openness[i]), float(motion.eye_pitch[i]))
        lm_uv, _ = self.project(landmarks_3d, rot, shake)
        eye_rot = rotation(motion.eye_yaw[i], motion.eye_pitch[i], 0.0)
        pupils = [self._draw_eye(frame, lm_uv, eye, rot, eye_rot, shake) for eye in (RIGHT_EYE, LEFT_EYE)]
        reflection = False
        if self.glasses:
            reflection = bool(self.lenses_reflect(motion.head_yaw[i], motion.head_pitch[i], light.sky[i]))
            self._draw_glasses(frame, lm_uv, reflection)
        if box is not None and i > 0:
            speed = np.hypot(
                motion.head_yaw[i] - motion.head_yaw[i - 1], motion.head_pitch[i] - motion.head_pitch[i - 1]
            )
            if speed > 1.2:
                x0, y0, x1, y1 = box
                k = int(min(9, 1 + 2 * speed))
                frame[y0:y1, x0:x1] = cv2.blur(frame[y0:y1, x0:x1], (k, max(1, k // 3)))
        x0, y0, x1, y1 = box if box is not None else (0, 0, WIDTH, HEIGHT)
        frame[y0:y1, x0:x1] = cv2.GaussianBlur(frame[y0:y1, x0:x1], (0, 0), self.defocus)
        out = self._imaging(frame, light, i)
        truth = {
            "landmarks": lm_uv,
            "right_pupil": pupils[0],
            "left_pupil": pupils[1],
            "reflection": reflection,
        }
        return out, truth

    def _warp_face(self, frame: np.ndarray, uv: np.ndarray, depth: np.ndarray) -> tuple | None:
        tri = self.model.triangles
        dst = uv[tri].astype(np.float32)
        area = _signed_area(dst)
        front = (np.sign(area) == np.sign(self.src_area)) & (np.abs(area) > 0.5)
        if not front.any():
            return None
        x0, y0 = np.floor(uv.min(axis=0)).astype(int)
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, WIDTH), min(y1, HEIGHT)
        if x1 <= x0 or y1 <= y0:
            return None
        ids = np.zeros((y1 - y0, x1 - x0), np.uint16)
        order = np.flatnonzero(front)
        order = order[np.argsort(-depth[tri[order]].mean(axis=1))]  # far first: painter's algorithm
        for k in order:
            cv2.fillConvexPoly(ids, np.round(dst[k] - [x0, y0]).astype(np.int32), int(k + 1))
        # Per-triangle affine maps from frame pixels back to texture pixels.
        d_h = np.concatenate([dst[order], np.ones((len(order), 3, 1), np.float32)], axis=2)
        affine = np.zeros((len(tri), 3, 2), np.float32)
        affine[order] = np.linalg.solve(d_h.astype(np.float64), self.src_uv[order])
        yy, xx = np.nonzero(ids)
        a = affine[ids[yy, xx].astype(np.int64) - 1]
        px = (xx + x0).astype(np.float32)
        py = (yy + y0).astype(np.float32)
        map_x = np.full(ids.shape, -1, np.float32)
        map_y = np.full(ids.shape, -1, np.float32)
        map_x[yy, xx] = px * a[:, 0, 0] + py * a[:, 1, 0] + a[:, 2, 0]
        map_y[yy, xx] = px * a[:, 0, 1] + py * a[:, 1, 1] + a[:, 2, 1]
        tex = cv2.remap(self.model.texture, map_x, map_y, cv2.INTER_LINEAR, borderValue=0).astype(np.float32)
        alpha = cv2.remap(self.model.alpha, map_x, map_y, cv2.INTER_LINEAR, borderValue=0)
        roi = frame[y0:y1, x0:x1]
        roi += alpha * (tex - roi)
        return x0, y0, x1, y1

    def _draw_eye(self, frame, lm_uv, eye: slice, rot, eye_rot, shake) -> np.ndarray:
        """Draw one eye (``face.RIGHT_EYE`` or ``LEFT_EYE``) inside its lids; returns the projected
        iris (= pupil) centre."""
        centre = self.points[eye].mean(axis=0) + [0, 0, _EYEBALL_MM]
        iris = centre + eye_rot @ np.array([0, 0, -_EYEBALL_MM])
        (iris_uv,), (iris_z,) = self.project(iris[None], rot, shake)
        poly = lm_uv[eye]
        x0, y0 = np.floor(poly.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(poly.max(axis=0)).astype(int) + 3
        if x0 < 0 or y0 < 0 or x1 > WIDTH or y1 > HEIGHT:
            return iris_uv
        roi = frame[y0:y1, x0:x1]
        mask = np.zeros(roi.shape, np.uint8)
        cv2.fillPoly(mask, [np.round((poly - [x0, y0]) * 16).astype(np.int32)], 1, cv2.LINE_AA, shift=4)
        if not mask.any():
            return iris_uv
        local = float(np.median(roi))
        eye = np.full(roi.shape, 0.78 * local + 45, np.float32)
        scale = self.focal / iris_z
        c = (iris_uv - [x0, y0]) * 16
        cv2.circle(
            eye,
            tuple(np.round(c).astype(int)),
            int(_IRIS_MM * scale * 16),
            0.35 * local + 20,
            -1,
            cv2.LINE_AA,
            shift=4,
        )
        cv2.circle(
            eye, tuple(np.round(c).astype(int)), int(_PUPIL_MM * scale * 16), 18.0, -1, cv2.LINE_AA, shift=4
        )
        glint = self._glint(centre, rot, eye_rot, shake) if self.glint else None
        if glint is not None:
            g = (glint - [x0, y0]) * 16
            cv2.circle(
                eye,
                tuple(np.round(g).astype(int)),
                int(max(1.0, 0.5 * scale) * 16),
                235.0,
                -1,
                cv2.LINE_AA,
                shift=4,
            )
        m = mask.astype(bool)
        roi[m] = eye[m]
        upper = np.round((poly[[0, 1, 2, 3]] - [x0, y0]) * 16).astype(np.int32)
        cv2.polylines(roi, [upper], False, 0.3 * local, 2, cv2.LINE_AA, shift=4)
        return iris_uv

    def _glint(self, centre, rot, eye_rot, shake) -> np.ndarray | None:
        """Where the camera's own illuminator reflects on the cornea, pixels, or ``None`` when that
        point is off the cornea. The reflection is the point of the corneal sphere whose normal faces
        the camera: it stays put while the pupil moves with the gaze (what pupil-and-glint eye
        trackers rely on)."""
        gaze = eye_rot @ np.array([0, 0, -1.0])
        cornea = self.to_camera((centre + _CORNEA_CENTRE_MM * gaze)[None], rot)[0]
        toward_camera = -cornea / np.linalg.norm(cornea)
        if toward_camera @ (rot @ gaze) < np.cos(np.radians(_CORNEA_HALF_ANGLE_DEG)):
            return None
        (uv,), _ = self.pinhole((cornea + _CORNEA_RADIUS_MM * toward_camera)[None], shake)
        return uv

    def lenses_reflect(self, yaw, pitch, sky):
        """Whether the glasses' lenses reflect at head ``yaw``, ``pitch`` (degrees) under the
        lighting's ``sky`` (:class:`Lighting`); scalars or arrays. The head angle sets how much of
        the bright window the lenses face, so how often they reflect differs per driver and pose;
        about 30 % of the time on average, in spells of a second or so."""
        facing = 0.3 * np.sin(np.radians(3 * np.asarray(yaw) + 2 * np.asarray(pitch)) + self.reflection_phase)
        return np.asarray(sky) + facing > _SKY_REFLECTS

    def _draw_glasses(self, frame: np.ndarray, lm_uv: np.ndarray, reflecting: bool) -> None:
        """Draw the rims and bridge, and the lenses washed out where they reflect."""
        for contour in (lm_uv[RIGHT_EYE], lm_uv[LEFT_EYE]):
            centre = contour.mean(axis=0)
            width = np.linalg.norm(contour[3] - contour[0])
            axes = (int(0.95 * width), int(0.6 * width))
            if reflecting:
                lens = np.zeros(frame.shape, np.uint8)
                cv2.ellipse(lens, tuple(np.round(centre).astype(int)), axes, 0, 0, 360, 1, -1)
                m = lens.astype(bool)
                frame[m] = 0.1 * frame[m] + 0.9 * 250.0
            cv2.ellipse(frame, tuple(np.round(centre).astype(int)), axes, 0, 0, 360, 70.0, 2, cv2.LINE_AA)
        # The bridge, between the eyes' inner corners.
        cv2.line(
            frame,
            tuple(np.round(lm_uv[RIGHT_EYE][3] + [3, -4]).astype(int)),
            tuple(np.round(lm_uv[LEFT_EYE][0] + [-3, -4]).astype(int)),
            70.0,
            2,
            cv2.LINE_AA,
        )

    def _imaging(self, frame: np.ndarray, light: Lighting, i: int) -> np.ndarray:
        if light.glare[i] > 0:
            cx, cy = light.glare_xy[i]
            yy, xx = np.ogrid[0:HEIGHT, 0:WIDTH]
            frame += light.glare[i] * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * 110.0**2)).astype(
                np.float32
            )
        lut = 255 * (np.arange(256) / 255.0) ** light.gamma[i] * light.gain[i]
        img = cv2.LUT(np.clip(frame, 0, 255).astype(np.uint8), np.clip(lut, 0, 255).astype(np.uint8))
        noisy = img.astype(np.float32) + self.noise_bank[i % len(self.noise_bank)]
        return np.clip(noisy, 0, 255).astype(np.uint8)


def _signed_area(tri: np.ndarray) -> np.ndarray:
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))
