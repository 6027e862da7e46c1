"""Pictures of the vision path, like the paper's pupil figure: the face with its landmarks and
pupils, and under it the six steps of the pupil detection for the parameters that won the search."""

import cv2
import numpy as np

from gaze_pipeline.markup import LEFT_EYE, RIGHT_EYE
from gaze_pipeline.vision.extract import FrameResult
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, EYE_WIDTH_PX, cdf_steps, crop_eye

STEP_NAMES = ("crop", "masked", "rescaled", "threshold", "opening", "closing")
_GREEN, _RED, _YELLOW, _WHITE = (60, 200, 60), (40, 40, 230), (0, 220, 255), (255, 255, 255)


def draw_landmarks(
    image: np.ndarray, result: FrameResult, origin: tuple[float, float] = (0, 0), scale: float = 1.0
) -> np.ndarray:
    """A BGR copy of an image with the face box, 68 landmarks and both pupils drawn.

    ``image`` may be a crop of the frame starting at ``origin`` and resized by ``scale``; the
    result's frame coordinates are mapped onto it.
    """
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    if result.face is None:
        cv2.putText(out, "no face", (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, _RED, 2, cv2.LINE_AA)
        return out

    def px(x: float, y: float) -> tuple[int, int]:
        return int(round((x - origin[0]) * scale)), int(round((y - origin[1]) * scale))

    f = result.face
    cv2.rectangle(out, px(f.left, f.top), px(f.right, f.bottom), _YELLOW, 1)
    for x, y in result.landmarks:
        cv2.circle(out, px(x, y), 2, _GREEN, -1, cv2.LINE_AA)
    for pupil in (result.right, result.left):
        if pupil.found:
            cv2.drawMarker(out, px(pupil.x, pupil.y), _RED, cv2.MARKER_CROSS, 10, 1, cv2.LINE_AA)
    return out


def _step_strip(image: np.ndarray, eye: np.ndarray, pupil, tile_w: int, method: str) -> np.ndarray:
    """The six CDF steps of one eye, side by side, each ``tile_w`` wide, labelled."""
    patch = crop_eye(image, eye, EYE_WIDTH_PX[method])
    tile_h = tile_w // 2
    tiles = []
    if patch is None or pupil.params is None:
        blank = np.full((tile_h + 18, tile_w * 6, 3), 40, np.uint8)
        why = pupil.reason or "no steps"
        cv2.putText(blank, f"pupil not found: {why}", (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.6, _WHITE, 1)
        return blank
    steps = cdf_steps(patch, *pupil.params)
    for name in STEP_NAMES:
        tile = cv2.resize(
            (steps[name] * 255).astype(np.uint8), (tile_w, tile_h), interpolation=cv2.INTER_NEAREST
        )
        tile = cv2.cvtColor(tile, cv2.COLOR_GRAY2BGR)
        label = np.full((18, tile_w, 3), 30, np.uint8)
        cv2.putText(label, name, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _WHITE, 1, cv2.LINE_AA)
        tiles.append(np.vstack([tile, label]))
    return np.hstack(tiles)


def draw_pupil_figure(
    image: np.ndarray, result: FrameResult, method: str = DEFAULT_METHOD, width: int = 720
) -> np.ndarray:
    """The paper's pupil figure for one image; ``method`` is the one that produced ``result``.

    Returns
    -------
    ndarray of shape (h, width, 3), uint8 BGR
        The face (cropped around it when found) with landmarks and pupils, then a row of the six
        CDF steps for each eye: "right" is the person's right eye (landmarks 36-41). For the mesh
        front end's ``"iris"``, which has no CDF steps, a row of both eyes enlarged instead.
    """
    h, w = image.shape[:2]
    x0, y0, x1, y1 = 0, 0, w, h
    if result.face is not None:
        f = result.face
        m = 0.35 * f.width
        x0, y0 = int(max(0, f.left - m)), int(max(0, f.top - m))
        x1, y1 = int(min(w, f.right + m)), int(min(h, f.bottom + m))
    scale = width / (x1 - x0)
    crop = cv2.resize(
        image[y0:y1, x0:x1], (width, int(round((y1 - y0) * scale))), interpolation=cv2.INTER_LINEAR
    )
    rows = [draw_landmarks(crop, result, (x0, y0), scale)]
    if result.landmarks is not None and method == "iris":
        rows.append(
            np.hstack([_eye_closeup(image, result, eye, width // 2) for eye in (RIGHT_EYE, LEFT_EYE)])
        )
    elif result.landmarks is not None:
        tile_w = width // 6
        for name, eye, pupil in (("right eye", RIGHT_EYE, result.right), ("left eye", LEFT_EYE, result.left)):
            header = np.full((22, width, 3), 15, np.uint8)
            params = "" if pupil.params is None else " cdf={:.2f} open={} close={}".format(*pupil.params)
            cv2.putText(
                header, name + params, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, _YELLOW, 1, cv2.LINE_AA
            )
            strip = _step_strip(image, result.landmarks[eye], pupil, tile_w, method)
            rows += [header, cv2.copyMakeBorder(strip, 0, 0, 0, width - strip.shape[1], cv2.BORDER_CONSTANT)]
    return np.vstack(rows)


def _eye_closeup(image: np.ndarray, result: FrameResult, eye: slice, width: int) -> np.ndarray:
    """One eye, twice its corner-to-corner width across, enlarged to ``width`` with the landmarks and
    its pupil (or the reason there is none)."""
    points = result.landmarks[eye]
    centre, half = points.mean(axis=0), max(float(np.ptp(points[:, 0])), 4.0)
    x0, y0 = int(max(0, centre[0] - half)), int(max(0, centre[1] - half / 2))
    x1 = int(min(image.shape[1], centre[0] + half))
    y1 = int(min(image.shape[0], centre[1] + half / 2))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return np.zeros((width // 2, width, 3), np.uint8)
    scale = width / (x1 - x0)
    crop = cv2.resize(
        image[y0:y1, x0:x1], (width, int(round((y1 - y0) * scale))), interpolation=cv2.INTER_CUBIC
    )
    pupil = result.right if eye == RIGHT_EYE else result.left
    tile = draw_landmarks(crop, result, (x0, y0), scale)[: width // 2]
    # Both eyes' tiles the same height, where the frame's edge cut one.
    tile = cv2.copyMakeBorder(tile, 0, width // 2 - tile.shape[0], 0, 0, cv2.BORDER_CONSTANT)
    return label(tile, "iris" if pupil.found else f"no pupil: {pupil.reason}")


def contact_sheet(tiles: list[np.ndarray], columns: int = 6, tile_width: int = 200) -> np.ndarray:
    """Pictures side by side in rows, each resized to ``tile_width`` and padded to the tallest.

    Parameters
    ----------
    tiles : list of ndarray, each (h, w) grayscale or (h, w, 3) BGR, uint8
    columns : int, default 6
    tile_width : int, default 200, pixels

    Returns
    -------
    ndarray of shape (rows * tile_height, columns * tile_width, 3), uint8 BGR
        A dark strip 20 px high and ``tile_width`` wide when ``tiles`` is empty.
    """
    if not tiles:
        return np.full((20, tile_width, 3), 30, np.uint8)
    resized = []
    for tile in tiles:
        bgr = cv2.cvtColor(tile, cv2.COLOR_GRAY2BGR) if tile.ndim == 2 else tile
        height = max(1, int(round(bgr.shape[0] * tile_width / bgr.shape[1])))
        resized.append(cv2.resize(bgr, (tile_width, height), interpolation=cv2.INTER_AREA))
    tile_h = max(t.shape[0] for t in resized)
    padded = [cv2.copyMakeBorder(t, 0, tile_h - t.shape[0], 0, 0, cv2.BORDER_CONSTANT) for t in resized]
    padded += [np.zeros_like(padded[0])] * (-len(padded) % columns)
    rows = [np.hstack(padded[i : i + columns]) for i in range(0, len(padded), columns)]
    return np.vstack(rows)


def label(image: np.ndarray, text: str) -> np.ndarray:
    """A BGR copy of ``image`` with ``text`` written in its top-left corner on a dark band."""
    out = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    scale = max(0.4, out.shape[1] / 400)
    cv2.rectangle(out, (0, 0), (out.shape[1], int(24 * scale)), (20, 20, 20), -1)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(out, text, (4, int(17 * scale)), font, 0.5 * scale, _WHITE, 1, cv2.LINE_AA)
    return out
