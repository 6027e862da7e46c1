"""Step 0 of the pipeline: stream grayscale frames from a driver-facing camera video, or read a
still image.

Frames are decoded one at a time with OpenCV, so a video of any length is never held in memory.
"""

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from gaze_pipeline.errors import ImageError, VideoError


def read_image(path: str | Path) -> np.ndarray:
    """Read a still image as grayscale, refusing one that decodes only in part.

    OpenCV decodes a truncated JPEG or PNG without a word, filling what is missing with grey; a
    face search on it finds nothing, or a face cut in half. Pillow reads the file to its end and
    says where the data stops.

    Returns
    -------
    ndarray of shape (height, width), uint8

    Raises
    ------
    ImageError
        If OpenCV cannot read the file, or its data is truncated or corrupt; names the file.
    """
    path = Path(path)
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ImageError(f"{path}: not an image OpenCV can read")
    try:
        with Image.open(path) as still:
            still.load()
    except (UnidentifiedImageError, Image.DecompressionBombError):
        pass  # a format Pillow does not know, or too large for its guard: OpenCV read it, its word stands
    except (OSError, SyntaxError, ValueError) as err:
        if "not available" not in str(err):  # else a codec this Pillow lacks (JPEG 2000, some TIFFs)
            raise ImageError(
                f"{path}: the image is truncated or corrupt ({err}): only part of it decodes; "
                "copy or export it again"
            ) from err
    return image


@dataclass(frozen=True)
class Frame:
    """One decoded frame.

    Attributes
    ----------
    index : int
        0-based frame number in the file.
    timestamp_s : float
        ``index / fps``, seconds from the start of the video.
    image : ndarray of shape (height, width), uint8
        The grayscale frame.
    """

    index: int
    timestamp_s: float
    image: np.ndarray


@dataclass(frozen=True)
class VideoInfo:
    """What the container says about a video: frame rate, declared frame count and size in pixels."""

    path: Path
    fps: float
    frame_count: int
    width: int
    height: int


def _open(path: Path) -> cv2.VideoCapture:
    if not path.is_file():
        raise VideoError(f"{path}: no such video file")
    try:
        capture = cv2.VideoCapture(str(path))
    except cv2.error as err:
        raise VideoError(f"{path}: OpenCV cannot open this video ({err.msg or err})") from err
    if not capture.isOpened():
        raise VideoError(
            f"{path}: OpenCV cannot open this video (corrupt, truncated before its index, or an "
            "unsupported codec); re-export it as mp4 (H.264/mp4v) or avi (MJPG)"
        )
    return capture


def probe_video(path: str | Path) -> VideoInfo:
    """Read a video's frame rate, declared frame count and frame size without decoding it.

    Raises
    ------
    VideoError
        If the file is missing or OpenCV cannot open it.
    """
    path = Path(path)
    capture = _open(path)
    try:
        fps = capture.get(cv2.CAP_PROP_FPS)
        if not fps or not np.isfinite(fps) or fps <= 0:
            raise VideoError(f"{path}: the container declares no frame rate; cannot time its frames")
        return VideoInfo(
            path=path,
            fps=float(fps),
            frame_count=int(capture.get(cv2.CAP_PROP_FRAME_COUNT)),
            width=int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
            height=int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
    finally:
        capture.release()


def read_frames(path: str | Path, *, tolerance_frames: int = 2) -> Iterator[Frame]:
    """Yield every frame of a video as grayscale, in order.

    Parameters
    ----------
    path : str or Path
        Any file OpenCV can decode (mp4, avi, mkv, ...).
    tolerance_frames : int, default 2
        Containers often declare a frame count a frame or two off; decoding that ends within this
        many frames of the declared count is a normal end, anything earlier is a truncated video.

    Yields
    ------
    Frame

    Raises
    ------
    VideoError
        If the file cannot be opened, or decoding stops before the declared last frame; the message
        names the file and the first frame that could not be decoded.
    """
    path = Path(path)
    info = probe_video(path)
    capture = _open(path)
    index = 0
    try:
        while True:
            try:
                ok, image = capture.read()
            except cv2.error as err:
                raise VideoError(
                    f"{path}: frame {index} (t = {index / info.fps:.2f} s) cannot be decoded "
                    f"({err.msg or err}); the file is corrupt from there on"
                ) from err
            if not ok:
                break
            if image.ndim == 3:
                image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            yield Frame(index=index, timestamp_s=index / info.fps, image=image)
            index += 1
    finally:
        capture.release()
    if index == 0:
        raise VideoError(f"{path}: no frame could be decoded (frame 0); the file is corrupt")
    if info.frame_count > 0 and index < info.frame_count - tolerance_frames:
        raise VideoError(
            f"{path}: decoding stopped at frame {index} of {info.frame_count} declared "
            f"(t = {index / info.fps:.2f} s); the file is truncated or corrupt from there on"
        )
