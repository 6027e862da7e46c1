"""Test videos of a real photo moving over a textured background, with the face's size and place known.

A rendered drive (:func:`gaze_pipeline.synth.render_drive`) warps a face model through a camera; a
photo clip is simpler and closer to the raw photo: the head-and-shoulders region of one grayscale
photo (default: scikit-image's public-domain astronaut), scaled so dlib's HOG box on its face has a
chosen width, is blended onto a seeded cluttered background and drifts like a head. The face can
sweep through sizes and leave the frame and come back, so a face detector can be scored on small
faces, large faces, lost faces and frames where no face is there at all.
"""

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import dlib
import numpy as np

#: Frames a face takes to slide out of the frame, and to slide back in, during a ``leave`` interval.
SLIDE_FRAMES = 15
#: Gap kept between the face box and the frame's edge while the face is meant to be visible, pixels.
_EDGE_MARGIN_PX = 8.0
#: Head drift: amplitude (pixels, at most) and period (frames) in x and y; about 4 and 2 px per frame.
_DRIFT_AMPLITUDE_PX = np.array([150.0, 60.0])
_DRIFT_PERIOD_FRAMES = np.array([240.0, 170.0])
#: Scales at which the photo's box is measured: one octave, evenly in log scale. dlib's boxes come in
#: pyramid steps of 6/5, so a box measured at one scale is off by up to ~10 %; the mean over an
#: octave is what the detector gives on average at any size.
_CALIBRATION_SCALES = np.geomspace(1.0, 2.0, 8, endpoint=False)

_calibrations: dict[str, "FaceCalibration"] = {}


@dataclass(frozen=True)
class FaceCalibration:
    """Where dlib's HOG detector puts the face box on an unscaled photo.

    Attributes
    ----------
    box : ndarray of shape (4,), float
        ``left, top, right, bottom`` of the box in the photo's pixels (right/bottom exclusive),
        the mean over :data:`_CALIBRATION_SCALES` of the boxes mapped back to scale 1.
    widths : ndarray of shape (k,), float
        The box width found at each calibration scale, in the unscaled photo's pixels.
    """

    box: np.ndarray
    widths: np.ndarray

    @property
    def width(self) -> float:
        return float(self.box[2] - self.box[0])


@dataclass(frozen=True)
class PhotoClip:
    """A rendered photo clip and its per-frame truth.

    Attributes
    ----------
    path : Path
        The grayscale mp4 video.
    fps : float
    face_width_px : ndarray of shape (n,), float
        The face's width in the frame in dlib-HOG-box units, pixels; NaN on frames where it is absent.
    face_visible : ndarray of shape (n,), bool
        The whole face box is inside the frame.
    face_absent : ndarray of shape (n,), bool
        No part of the face box is inside the frame.
    face_box : ndarray of shape (n, 4), float
        ``left, top, right, bottom`` of the face box in frame pixels (it may extend past the frame).
    passenger_box : ndarray of shape (4,), float, or None
        The still second face's box (``passenger_px``), pixels.
    """

    path: Path
    fps: float
    face_width_px: np.ndarray
    face_visible: np.ndarray
    face_absent: np.ndarray
    face_box: np.ndarray
    passenger_box: np.ndarray | None = None


def default_photo() -> np.ndarray:
    """scikit-image's astronaut, grayscale, shape (512, 512), uint8."""
    import skimage.data

    return cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)


def calibrate_face(photo: np.ndarray) -> FaceCalibration:
    """Measure dlib's HOG face box on a photo (the largest face), once per distinct photo.

    Parameters
    ----------
    photo : ndarray of shape (height, width), uint8

    Returns
    -------
    FaceCalibration

    Raises
    ------
    ValueError
        If the detector finds no face in the photo even with upsampling.
    """
    key = hashlib.sha1(photo.tobytes() + str(photo.shape).encode()).hexdigest()
    if key in _calibrations:
        return _calibrations[key]
    detector = dlib.get_frontal_face_detector()
    boxes = []
    for scale in _CALIBRATION_SCALES:
        scaled = cv2.resize(photo, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
        for upsample in (0, 1):
            rects = detector(scaled, upsample)
            if rects:
                r = max(rects, key=lambda r: r.area())
                boxes.append(np.array([r.left(), r.top(), r.right() + 1, r.bottom() + 1]) / scale)
                break
    if not boxes:
        raise ValueError("dlib's HOG detector finds no face in the photo")
    boxes = np.array(boxes)
    calibration = FaceCalibration(box=boxes.mean(axis=0), widths=boxes[:, 2] - boxes[:, 0])
    _calibrations[key] = calibration
    return calibration


def textured_background(frame_size: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A static cluttered scene: smooth shading, fine grain, and edges and shapes for HOG to see.

    Parameters
    ----------
    frame_size : (width, height), pixels
    rng : numpy Generator

    Returns
    -------
    ndarray of shape (height, width), uint8
    """
    width, height = frame_size
    image = np.zeros((height, width), np.float32)
    # Smooth noise at three scales: broad shading, blotches, grain.
    for cells, amplitude in ((6, 35.0), (40, 15.0), (200, 6.0)):
        grid = rng.normal(0.0, 1.0, (max(2, cells * height // width), cells)).astype(np.float32)
        image += amplitude * cv2.resize(grid, (width, height), interpolation=cv2.INTER_CUBIC)
    image += 110.0
    # Panels, bars and rings with sharp edges, like a cabin's trim, seats and windows.
    for _ in range(18):
        x, y = rng.integers(0, width), rng.integers(0, height)
        w, h = rng.integers(20, width // 3), rng.integers(20, height // 3)
        cv2.rectangle(image, (int(x), int(y)), (int(x + w), int(y + h)), float(rng.uniform(40, 210)), -1)
    for _ in range(25):
        p0 = tuple(int(v) for v in rng.integers(0, (width, height)))
        p1 = tuple(int(v) for v in rng.integers(0, (width, height)))
        cv2.line(image, p0, p1, float(rng.uniform(20, 235)), int(rng.integers(1, 6)), cv2.LINE_AA)
    for _ in range(10):
        centre = tuple(int(v) for v in rng.integers(0, (width, height)))
        radius = int(rng.integers(10, 80))
        cv2.circle(image, centre, radius, float(rng.uniform(20, 235)), int(rng.integers(2, 8)), cv2.LINE_AA)
    image = cv2.GaussianBlur(image, (0, 0), 1.0)
    return np.clip(image, 0, 255).astype(np.uint8)


def _width_schedule(face_width_px: float | Sequence[float], frames: int) -> np.ndarray:
    """Per-frame face width: constant, or through the given widths evenly over the clip (log-linear)."""
    knots = np.atleast_1d(np.asarray(face_width_px, dtype=float))
    if knots.ndim != 1 or len(knots) == 0 or not np.all(knots > 0):
        raise ValueError(
            f"face_width_px must be one positive width or a sequence of them, got {face_width_px}"
        )
    if len(knots) == 1:
        return np.full(frames, knots[0])
    at = np.linspace(0, frames - 1, len(knots))
    return np.exp(np.interp(np.arange(frames), at, np.log(knots)))


def _leave_weight(leave: Sequence[tuple[int, int]], frames: int) -> np.ndarray:
    """Per frame, how far the face has slid out: 0 in place, 1 wholly out (smooth ramps)."""
    weight = np.zeros(frames)
    for start, end in leave:
        if not 0 <= start < end <= frames or end - start < 3:
            raise ValueError(
                f"leave interval ({start}, {end}) must lie in [0, {frames}] and span >= 3 frames"
            )
        slide = min(SLIDE_FRAMES, (end - start) // 3)
        ramp = np.arange(1, slide + 1) / slide
        ramp = 0.5 - 0.5 * np.cos(np.pi * ramp)
        weight[start : start + slide] = ramp
        weight[start + slide : end - slide] = 1.0
        weight[end - slide : end] = ramp[::-1]
    return weight


def _head_crop(photo: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The head-and-shoulders region around the face box and a feathered elliptical alpha for it.

    Returns
    -------
    crop : ndarray of shape (h, w), uint8
    alpha : ndarray of shape (h, w), float32 in [0, 1]
    origin : ndarray of shape (2,), float
        The crop's top-left corner (x, y) in the photo, pixels.
    """
    left, top, right, bottom = box
    w, h = right - left, bottom - top
    x0, x1 = int(max(0, left - 0.9 * w)), int(min(photo.shape[1], right + 0.9 * w))
    y0, y1 = int(max(0, top - 0.9 * h)), int(min(photo.shape[0], bottom + 1.5 * h))
    crop = photo[y0:y1, x0:x1]
    ch, cw = crop.shape
    alpha = np.zeros((ch, cw), np.float32)
    cv2.ellipse(alpha, (cw // 2, ch // 2), (int(0.46 * cw), int(0.46 * ch)), 0, 0, 360, 1.0, -1)
    alpha = cv2.GaussianBlur(alpha, (0, 0), 0.04 * min(cw, ch))
    return crop, alpha, np.array([x0, y0], float)


def render_photo_clip(
    path: str | Path,
    face_width_px: float | Sequence[float],
    *,
    frames: int = 300,
    fps: float = 30.0,
    frame_size: tuple[int, int] = (800, 600),
    leave: Sequence[tuple[int, int]] = (),
    seed: int = 0,
    photo: np.ndarray | None = None,
    passenger_px: float | None = None,
) -> PhotoClip:
    """Render a grayscale mp4 of a photo's face drifting over a textured background.

    Parameters
    ----------
    path : str or Path
        Where to write the video (mp4v).
    face_width_px : float or sequence of float
        The face's width in the frame in dlib-HOG-box pixels: one width for the whole clip, or widths
        the clip sweeps through evenly over its length (``(80, 300)`` grows from 80 to 300 px,
        ``(300, 80, 300)`` shrinks then grows; log-linear between them).
    frames : int, default 300
    fps : float, default 30.0
    frame_size : (width, height), default (800, 600), pixels
    leave : sequence of (start_frame, end_frame)
        Intervals (end exclusive) during which the face slides out through the nearer side edge over
        up to :data:`SLIDE_FRAMES` frames, stays out, and slides back in over as many before ``end``.
    seed : int, default 0
        Seeds the background, the drift's phases and the sensor noise: the same seed gives the same
        frames.
    photo : ndarray of shape (height, width), uint8, optional
        A grayscale photo with one frontal face; defaults to :func:`default_photo`.
    passenger_px : float, optional
        Adds a second face, the same photo with its face this wide (dlib-HOG-box pixels), still in the
        frame's top-right corner and behind the driver's: a passenger in the back row. It must be
        narrower than the driver's face, which drifts clear of it.

    Returns
    -------
    PhotoClip

    Raises
    ------
    ValueError
        If a width does not fit in the frame, a ``leave`` interval is out of range, or the photo has
        no face dlib can find.
    OSError
        If the video cannot be written.
    """
    path = Path(path)
    photo = default_photo() if photo is None else photo
    if photo.ndim != 2 or photo.dtype != np.uint8:
        raise ValueError(f"photo must be a 2-D uint8 grayscale array, got {photo.dtype} {photo.shape}")
    frame_w, frame_h = frame_size
    widths = _width_schedule(face_width_px, frames)
    if widths.max() > min(frame_w, frame_h) - 2 * _EDGE_MARGIN_PX:
        raise ValueError(f"a {widths.max():.0f}-px face does not fit in a {frame_w}x{frame_h} frame")
    slid_out = _leave_weight(leave, frames)

    calibration = calibrate_face(photo)
    crop, alpha, origin = _head_crop(photo, calibration.box)
    face_in_crop = calibration.box - np.tile(origin, 2)
    face_centre = (face_in_crop[:2] + face_in_crop[2:]) / 2
    scale = widths / calibration.width

    rng = np.random.default_rng(seed)
    background = textured_background(frame_size, rng)
    phase = rng.uniform(0, 2 * np.pi, 2)
    # A small bank of sensor-noise frames, cycled (drawing fresh noise per frame would cost more
    # than the rest of the rendering); a slow gain drift like a camera's auto-exposure.
    noise_bank = rng.normal(0.0, 2.0, (7, frame_h, frame_w)).astype(np.float32)
    t = np.arange(frames)
    gain = 1.0 + 0.05 * np.sin(2 * np.pi * t / 410.0 + phase[0])

    # The face box's centre: a slow sinusoid within the room the face leaves, then the leave slide.
    half = widths / 2  # dlib's boxes are square
    room = np.stack([frame_w / 2 - half, frame_h / 2 - half], axis=1) - _EDGE_MARGIN_PX
    amplitude = np.minimum(_DRIFT_AMPLITUDE_PX, room)
    centre = np.array([frame_w, frame_h]) / 2 + amplitude * np.sin(
        2 * np.pi * t[:, None] / _DRIFT_PERIOD_FRAMES + phase
    )
    exit_left = centre[:, 0] < frame_w / 2
    for start, end in leave:
        # One exit side per interval, chosen where the face is when it starts to leave.
        exit_left[start:end] = exit_left[start]
    out_x = np.where(exit_left, -half - _EDGE_MARGIN_PX, frame_w + half + _EDGE_MARGIN_PX)
    centre[:, 0] = (1 - slid_out) * centre[:, 0] + slid_out * out_x

    face_box = np.concatenate([centre - half[:, None], centre + half[:, None]], axis=1)
    passenger_box, passenger = None, None
    if passenger_px is not None:
        if not 0 < passenger_px < widths.min():
            raise ValueError(
                f"passenger_px must be in (0, {widths.min():.0f}) (the driver's width), got {passenger_px}"
            )
        # Its face box's top-right corner a margin from the frame's: the head and shoulders around it
        # run off the frame as a seat's occupant would.
        p_scale = passenger_px / calibration.width
        p_centre = np.array(
            [frame_w - _EDGE_MARGIN_PX - passenger_px / 2, _EDGE_MARGIN_PX + passenger_px / 2]
        )
        passenger_box = np.concatenate([p_centre - passenger_px / 2, p_centre + passenger_px / 2])
        overlap = (face_box[:, :2] < passenger_box[2:]).all(axis=1) & (
            face_box[:, 2:] > passenger_box[:2]
        ).all(axis=1)
        if overlap.any():
            raise ValueError(
                f"the passenger's face would overlap the driver's on frame {np.flatnonzero(overlap)[0]}: "
                "use a larger frame or a smaller face"
            )
        shift = p_centre - p_scale * face_centre
        warp = np.array([[p_scale, 0, shift[0]], [0, p_scale, shift[1]]])
        p_head = cv2.warpAffine(crop, warp, (frame_w, frame_h), flags=cv2.INTER_LINEAR).astype(np.float32)
        p_weight = cv2.warpAffine(alpha, warp, (frame_w, frame_h), flags=cv2.INTER_LINEAR)
        passenger = (p_head, p_weight)
    face_visible = (
        (face_box[:, 0] >= 0)
        & (face_box[:, 1] >= 0)
        & (face_box[:, 2] <= frame_w)
        & (face_box[:, 3] <= frame_h)
    )
    face_absent = (
        (face_box[:, 2] <= 0)
        | (face_box[:, 0] >= frame_w)
        | (face_box[:, 3] <= 0)
        | (face_box[:, 1] >= frame_h)
    )

    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (frame_w, frame_h), isColor=False
    )
    if not writer.isOpened():
        raise OSError(f"{path}: cannot write an mp4v video")
    background_f = background.astype(np.float32)
    if passenger is not None:
        background_f = background_f + passenger[1] * (passenger[0] - background_f)
    try:
        for i in range(frames):
            # Crop pixels -> frame pixels: scale about the crop's origin, then put the face centre in place.
            shift = centre[i] - scale[i] * face_centre
            warp = np.array([[scale[i], 0, shift[0]], [0, scale[i], shift[1]]])
            head = cv2.warpAffine(crop, warp, (frame_w, frame_h), flags=cv2.INTER_LINEAR).astype(np.float32)
            weight = cv2.warpAffine(alpha, warp, (frame_w, frame_h), flags=cv2.INTER_LINEAR)
            frame = background_f + weight * (head - background_f)
            frame = gain[i] * frame + noise_bank[i % len(noise_bank)]
            writer.write(np.clip(frame, 0, 255).astype(np.uint8))
    finally:
        writer.release()

    return PhotoClip(
        path=path,
        fps=fps,
        face_width_px=np.where(face_absent, np.nan, widths),
        face_visible=face_visible,
        face_absent=face_absent,
        face_box=face_box,
        passenger_box=passenger_box,
    )
