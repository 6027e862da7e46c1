"""Steps 1 and 2 on video: :class:`FaceTracker` finds the driver's face, fits its 68 landmarks and
follows it from frame to frame, spending detection where the face can be (see its docstring)."""

import cv2
import numpy as np

from gaze_pipeline.vision.face import HOG_WINDOW_PX, CnnFaceDetector, FaceBox, FaceDetector, LandmarkPredictor

#: Cell of the thumbnail the tracker compares frames with while it has lost the face, pixels.
_CELL_PX = 16


def _thumbnail(image: np.ndarray) -> np.ndarray:
    """Mean grey level per ``_CELL_PX`` square cell, float32 of shape (height // 16, width // 16)."""
    h, w = image.shape[:2]
    cells = (max(1, w // _CELL_PX), max(1, h // _CELL_PX))
    return cv2.resize(image, cells, interpolation=cv2.INTER_AREA).astype(np.float32)


class FaceTracker:
    """Steps 1 and 2 on video: find the driver's face, fit its 68 landmarks, and follow it.

    The naive path runs the detector over the whole frame on every frame (~35 ms at 640 x 480). The
    tracker spends detection where the face can be, and every face it reports is one the detector
    accepted on that frame (the paper's low false-accept rate):

    1. **Following.** The detector confirms the face on the previous frame's box grown by
       ``margin``, resized so the face is ``face_px`` wide whatever its size in the frame (~0.5 ms),
       and gives the box the landmarks are fitted in, as on a fresh detection. Where that misses,
       it looks in a wider window (``search_margin``) with the face ``search_px`` wide: room for a
       fast head turn.
    2. **A miss while following.** The detector searches the whole frame, as the naive path does.
       HOG's score for one face swings by +-0.3 with the scale and the position of its cell grid
       (measured on real night video, ``benchmarks/real_video.py``), so a face the windows reject
       can pass on the naive path's pyramid: on the frame the windows lose the face, the tracker
       finds whatever the naive path finds, at the naive cost on that frame.
    3. **Lost, on every frame.** The driver's head stays where the seat puts it: the detector
       searches the wide window around the last face seen at ``face_px`` and at ``search_px`` (two
       scales, for the same reason as in 2), so a head turning back toward the camera is found on
       the frame it becomes detectable (~2 ms).
    4. **The whole frame, on a budget.** On every ``full_search_every``-th frame without a face (and
       on the first frame of a video) the detector searches the whole frame (at
       ``detector.downscale``, full resolution by default); only then is there "no face".
    5. **Where the picture changed, in between.** On the other frames without a face, the frame is
       compared, cell by cell (16-px cells, mean grey level), with the frame where the face was lost
       or the last whole-frame search. Where cells changed by more than ``change_level``, a face may
       be coming in: the detector searches their bounding box, grown by half a face. A change over
       more than half the frame is the light (a bridge, glare ending), which 3 already covers.

    **The driver, never a passenger.** Each search keeps its largest face. Once the tracker has seen
    a face, a whole-frame or changed-region find (2, 4, 5) narrower than ``passenger_ratio`` times
    the last face seen is someone else, a passenger behind the driver, and is not reported; the
    driver's own face, back in view, is found by 3. The rule lapses after ``passenger_memory``
    frames without a face (the driver may have moved the seat). And while following, every
    ``recheck_every``-th frame the whole frame is searched: a face wider than the followed one by
    ``1 / passenger_ratio`` is the driver, who was out of view when the tracker took up the face it
    followed (the passenger's, at the start of a drive).

    Parameters
    ----------
    detector : FaceDetector, optional
        Its threshold applies to every search (default 0, dlib's), its ``downscale`` and ``upsample``
        to the whole-frame searches.
    predictor : LandmarkPredictor, optional
    face_px : float, default 90
        Width of the followed face at the scale it is confirmed at: above the 80-px HOG window
        with room for a 10 % shrink between frames.
    margin : float, default 0.15
        Confirmation window: the previous frame's box grown by this fraction of its size on every side.
    search_px : float, default 120
        Width the face gets in the wider window (faces down to 2/3 of it are found).
    search_margin : float, default 0.5
        The wider window, as ``margin``: room for a head moving half its width between frames.
    max_upscale : float, default 2.0
        A face narrower than ``face_px`` is enlarged up to this factor in the window searches, so the
        tracker keeps a face a little below the detector's window once it has found it.
    full_search_every : int, default 10
        Whole-frame searches while there is no face: one frame in this many (3 a second at 30 fps).
        A face that appears away from the last one without changing the picture around it is found
        within this many frames.
    change_level : float, default 8.0
        Grey levels (0-255) by which a cell's mean must change to count as changed: well above the
        noise of a 16 x 16 mean, well below a face against a background.
    passenger_ratio : float, default 0.67
        A face narrower than this fraction of the last face seen is not the driver. HOG's boxes
        come in pyramid steps of 6/5, so the driver's own box can shrink by that much between two
        searches; a passenger in the back row sits half as far again from the camera or more, and
        its box is a half or less of the driver's.
    passenger_memory : int, default 300
        Frames without a face (10 s at 30 fps) after which the passenger rule lapses.
    recheck_every : int, default 90
        While following, one frame in this many (3 s at 30 fps) also searches the whole frame for
        a face wider than the followed one by ``1 / passenger_ratio``.
    profile : CnnFaceDetector, optional
        Beyond the paper: where HOG finds no face, dlib's CNN detector looks on every
        ``profile_every``-th such frame, in the wide window around the last face seen with that
        face scaled down to ``profile_px`` wide (or over the whole frame at its ``downscale`` when
        there is none), for a face turned past HOG's reach. Off by default: it finds the
        three-quarter profile HOG never finds, at a cost measured in ``benchmarks/real_video.py
        --profile-every``.
    profile_every : int, default 10
    profile_px : float, default 100

    Examples
    --------
    The astronaut's head moving 3 px a frame: one whole-frame search on the first frame, then a
    small window a frame.

    >>> import cv2, numpy as np, skimage.data
    >>> image = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
    >>> tracker = FaceTracker()
    >>> [round(tracker(np.roll(image, 3 * i, axis=1))[0].left) for i in range(5)]
    [179, 181, 185, 188, 190]
    >>> face, landmarks = tracker(np.full_like(image, 90))  # a blank frame: no face
    >>> face is None and landmarks is None
    True
    """

    def __init__(
        self,
        detector: FaceDetector | None = None,
        predictor: LandmarkPredictor | None = None,
        *,
        face_px: float = 90.0,
        margin: float = 0.15,
        search_px: float = 120.0,
        search_margin: float = 0.5,
        max_upscale: float = 2.0,
        full_search_every: int = 10,
        change_level: float = 8.0,
        passenger_ratio: float = 0.67,
        passenger_memory: int = 300,
        recheck_every: int = 90,
        profile: CnnFaceDetector | None = None,
        profile_every: int = 10,
        profile_px: float = 100.0,
    ) -> None:
        if profile_every < 1:
            raise ValueError(f"profile_every must be >= 1, got {profile_every}")
        if recheck_every < 1 or passenger_memory < 1:
            raise ValueError(
                f"recheck_every and passenger_memory must be >= 1, got {recheck_every}, {passenger_memory}"
            )
        if full_search_every < 1:
            raise ValueError(f"full_search_every must be >= 1, got {full_search_every}")
        if not 0 <= passenger_ratio < 1:
            raise ValueError(f"passenger_ratio must be in [0, 1), got {passenger_ratio}")
        self.detector = detector or FaceDetector()
        self.predictor = predictor or LandmarkPredictor()
        self.face_px = face_px
        self.margin = margin
        self.search_px = search_px
        self.search_margin = search_margin
        self.max_upscale = max_upscale
        self.full_search_every = full_search_every
        self.change_level = change_level
        self.passenger_ratio = passenger_ratio
        self.passenger_memory = passenger_memory
        self.recheck_every = recheck_every
        self.profile = profile
        self.profile_every = profile_every
        self.profile_px = profile_px
        self.reset()

    def reset(self) -> None:
        """Forget the followed face (call between videos)."""
        self._last_seen: FaceBox | None = None
        self._reference: np.ndarray | None = None  # thumbnail compared with while lost
        self._misses = 0  # consecutive frames without a face
        self._followed = 0  # frames followed since the last recheck

    def _window(self, image: np.ndarray, box: FaceBox, margin: float, px: float) -> FaceBox | None:
        scale = float(min(self.max_upscale, px / box.width))
        return self.detector.search(image, box.grown(margin, image.shape), scale)

    def _near_last(self, image: np.ndarray) -> FaceBox | None:
        """The wide window around the last face seen, at both window scales."""
        last = self._last_seen
        return self._window(image, last, self.search_margin, self.face_px) or self._window(
            image, last, self.search_margin, self.search_px
        )

    def _driver(self, face: FaceBox | None) -> FaceBox | None:
        """``face`` unless it is a passenger: narrower than ``passenger_ratio`` times the last face
        seen, within ``passenger_memory`` frames of it."""
        last = self._last_seen
        if face is None or last is None or self._misses >= self.passenger_memory:
            return face
        return face if face.width >= self.passenger_ratio * last.width else None

    def _recheck(self, image: np.ndarray, last: FaceBox) -> FaceBox | None:
        """On every ``recheck_every``-th followed frame, a face in the whole frame wider than the
        followed one by ``1 / passenger_ratio``: the driver, where the tracker followed a passenger."""
        self._followed += 1
        if self._followed < self.recheck_every:
            return None
        self._followed = 0
        face = self.detector(image)
        return face if face is not None and self.passenger_ratio * face.width > last.width else None

    def _changed_region(self, changed: np.ndarray, shape: tuple[int, ...]) -> tuple[int, int, int, int]:
        rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
        pad = 0.5 * (self._last_seen.width if self._last_seen is not None else 2 * HOG_WINDOW_PX)
        h, w = shape[:2]
        return (
            int(max(0, cols[0] * _CELL_PX - pad)),
            int(max(0, rows[0] * _CELL_PX - pad)),
            int(min(w, (cols[-1] + 1) * _CELL_PX + pad)),
            int(min(h, (rows[-1] + 1) * _CELL_PX + pad)),
        )

    def _detect(self, image: np.ndarray) -> FaceBox | None:
        last = self._last_seen
        if last is not None and self._misses == 0:  # following
            driver = self._recheck(image, last)
            if driver is not None:
                return driver
            face = self._window(image, last, self.margin, self.face_px) or self._window(
                image, last, self.search_margin, self.search_px
            )
            if face is not None:
                return face
            self._reference = _thumbnail(image)
            return self._driver(self.detector(image))  # the naive search, once per loss
        if last is not None:
            face = self._near_last(image)
            if face is not None:
                return face
        missing = self._misses + 1
        thumb = _thumbnail(image)
        if missing % self.full_search_every == 0 or (last is None and missing == 1):
            self._reference = thumb
            return self._driver(self.detector(image))
        if self._reference is None or self._reference.shape != thumb.shape:  # just lost
            self._reference = thumb
            return None
        changed = np.abs(thumb - self._reference) > self.change_level
        if not changed.any() or changed.mean() > 0.5:
            # A still scene has nothing new until the budget comes round; a change over most of the
            # frame is the light, and a face it hid is where it was, which the window covers.
            return None
        scale = 1.0 if last is None else float(min(1.0, self.search_px / last.width))
        return self._driver(self.detector.search(image, self._changed_region(changed, image.shape), scale))

    def _profile_search(self, image: np.ndarray) -> FaceBox | None:
        """The CNN's face on every ``profile_every``-th frame without a HOG face."""
        if (self._misses + 1) % self.profile_every:
            return None
        last = self._last_seen
        if last is None:
            return self.profile.search(image)
        region = last.grown(self.search_margin, image.shape)
        return self.profile.search(image, region, float(min(1.0, self.profile_px / last.width)))

    def __call__(self, image: np.ndarray) -> tuple[FaceBox | None, np.ndarray | None]:
        """Find and align the driver's face in the next frame of a video.

        Parameters
        ----------
        image : ndarray of shape (height, width), uint8

        Returns
        -------
        face : FaceBox or None
        landmarks : ndarray of shape (68, 2) or None, pixels
        """
        face = self._detect(image)
        if face is None and self.profile is not None:
            face = self._profile_search(image)
        if face is None:
            self._misses += 1
            return None, None
        landmarks = self.predictor(image, face)
        self._last_seen = face
        self._misses = 0
        self._reference = None
        return face, landmarks
