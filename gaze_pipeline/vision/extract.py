"""Steps 1-4 over a whole video: from frames to the per-frame tables of :mod:`gaze_pipeline.warehouse.schema`.

The frame loop only fills preallocated NumPy arrays; tables are built once at the end.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pyarrow as pa
from tqdm import tqdm

from gaze_pipeline.annotations import Glances, region_of
from gaze_pipeline.errors import TableSetError
from gaze_pipeline.features import extract_features
from gaze_pipeline.markup import LEFT_EYE, N_LANDMARKS, RIGHT_EYE
from gaze_pipeline.vision.face import (
    CnnFaceDetector,
    FaceBox,
    FaceDetector,
    LandmarkPredictor,
    StillFaceDetector,
)
from gaze_pipeline.vision.pupil import DEFAULT_METHOD, Pupil, detect_pupil
from gaze_pipeline.vision.tracker import FaceTracker
from gaze_pipeline.vision.video import probe_video, read_frames
from gaze_pipeline.warehouse.atomic import to_arrow
from gaze_pipeline.warehouse.schema import arrow_schema
from gaze_pipeline.warehouse.stamps import check_stamps, read_stamp
from gaze_pipeline.warehouse.table_sets import SET_TABLES, reading, write_set

_NO_FACE = Pupil.missing("no_face")


@dataclass(frozen=True)
class FrameResult:
    """Steps 1-3 on one image.

    Attributes
    ----------
    face : FaceBox or None
    landmarks : ndarray of shape (68, 2) or None, pixels
    right, left : Pupil
        The person's right eye (landmarks 36-41) and left eye (42-47).
    """

    face: FaceBox | None
    landmarks: np.ndarray | None
    right: Pupil
    left: Pupil


class VisionPath:
    """Face detection, alignment and pupil detection on one image at a time.

    Parameters
    ----------
    detector : FaceDetector or StillFaceDetector, optional
        Defaults to :class:`FaceDetector` (HOG, threshold 0).
    predictor : LandmarkPredictor, optional
    method : str, default :data:`gaze_pipeline.vision.pupil.DEFAULT_METHOD`
        Pupil detection method, one of :data:`gaze_pipeline.vision.pupil.METHODS`.
    follow : bool, default True
        Treat the images as a video: a :class:`FaceTracker` follows the face from frame to frame
        with ``detector`` and ``predictor``. ``False`` runs the detector on every whole image
        (stills, and the naive path the benchmarks compare against).
    profile_every : int, default 0
        With ``follow``, beyond the paper: where HOG finds no face, dlib's CNN detector looks for a
        face turned past HOG's reach on every ``profile_every``-th such frame
        (:class:`~gaze_pipeline.vision.tracker.FaceTracker`'s ``profile``); 0 leaves it off.
    """

    def __init__(
        self,
        detector: FaceDetector | StillFaceDetector | None = None,
        predictor: LandmarkPredictor | None = None,
        method: str = DEFAULT_METHOD,
        follow: bool = True,
        profile_every: int = 0,
    ) -> None:
        self.detector = detector or FaceDetector()
        self.predictor = predictor or LandmarkPredictor()
        self.method = method
        self.tracker = None
        if follow:
            profile = {"profile": CnnFaceDetector(), "profile_every": profile_every} if profile_every else {}
            self.tracker = FaceTracker(self.detector, self.predictor, **profile)

    def reset(self) -> None:
        """Forget the followed face (call between videos)."""
        if self.tracker is not None:
            self.tracker.reset()

    def __call__(self, image: np.ndarray) -> FrameResult:
        if self.tracker is not None:
            face, landmarks = self.tracker(image)
        else:
            face = self.detector(image)
            landmarks = None if face is None else self.predictor(image, face)
        if face is None:
            return FrameResult(None, None, _NO_FACE, _NO_FACE)
        right = detect_pupil(image, landmarks[RIGHT_EYE], method=self.method)
        left = detect_pupil(image, landmarks[LEFT_EYE], method=self.method)
        return FrameResult(face, landmarks, right, left)


#: The front ends steps 1-3 can run on: ``dlib`` is the paper's (HOG, the 68-point fit, a pupil
#: method of :data:`~gaze_pipeline.vision.pupil.METHODS`); ``mesh`` is MediaPipe's face mesh with its
#: iris model (:mod:`gaze_pipeline.vision.mesh`).
FRONT_ENDS = ("dlib", "mesh")
#: The mesh by default: on real driver video it finds the driver on 99.7-100 % of every shared
#: clip's frames where HOG finds 0-99.8 %, at 1.9 times the HOG tracker's speed, and on rendered
#: populations its head + eye accuracy is at least dlib's (docs/results/2026-12-24-mesh-front-end.md).
#: ``dlib`` is the paper's method, exactly.
DEFAULT_FRONT_END = "mesh"


def vision_settings(front_end: str = DEFAULT_FRONT_END, method: str = DEFAULT_METHOD) -> dict:
    """What the tables and a model record of the front end that made them (their set id hashes it).

    Parameters
    ----------
    front_end : {"dlib", "mesh"}
    method : str
        The pupil method of the ``dlib`` front end; ``mesh`` has one, ``"iris"``.
    """
    if front_end not in FRONT_ENDS:
        raise ValueError(f"vision must be one of {FRONT_ENDS}, got {front_end!r}")
    return {"front_end": front_end, "pupil_method": method if front_end == "dlib" else "iris"}


def vision_path(
    front_end: str = DEFAULT_FRONT_END, method: str = DEFAULT_METHOD, *, follow: bool = True, **options
):
    """Steps 1-3 of ``front_end``: a :class:`VisionPath` (``dlib``) or a
    :class:`~gaze_pipeline.vision.mesh.MeshPath` (``mesh``), both an image in and a
    :class:`FrameResult` out.

    Parameters
    ----------
    front_end : {"dlib", "mesh"}
    method : str
        The dlib front end's pupil method (ignored by ``mesh``, which reads the iris).
    follow : bool, default True
        Video (track from frame to frame) or stills.
    **options
        Passed on to the dlib path (``detector``, ``profile_every``).
    """
    vision_settings(front_end, method)  # refuses an unknown front end
    if front_end == "mesh":
        from gaze_pipeline.vision.mesh import MeshPath  # LiteRT loads only for this front end

        return MeshPath(follow=follow)
    return VisionPath(method=method, follow=follow, **options)


@dataclass(frozen=True)
class VisionTables:
    """The per-frame tables of one video (columns in :mod:`gaze_pipeline.warehouse.schema`).

    Attributes
    ----------
    landmarks, pupils, pruning_flags : DataFrame, one row per frame
    features : DataFrame, one row per usable frame
    frames_per_second : float
        Processing speed of the vision path over this video.
    """

    landmarks: pd.DataFrame
    pupils: pd.DataFrame
    pruning_flags: pd.DataFrame
    features: pd.DataFrame
    frames_per_second: float

    def items(self) -> list[tuple[str, pd.DataFrame]]:
        return [
            ("landmarks", self.landmarks),
            ("pupils", self.pupils),
            ("pruning_flags", self.pruning_flags),
            ("features", self.features),
        ]


class FrameColumns:
    """Steps 1-3 of a video's frames in preallocated arrays, filled frame by frame, turned into
    tables once by :func:`build_tables`.

    Parameters
    ----------
    expected_frames : int
        The frame count the video declares; the arrays double when more frames come.

    Attributes
    ----------
    frames : int
        Frames stored: the last index stored + 1.
    timestamp : ndarray of shape (capacity,), seconds
    box : ndarray of shape (capacity, 5)
        Face box left, top, right, bottom (pixels) and score; NaN without a face.
    landmarks : ndarray of shape (capacity, 68, 2), pixels; NaN without a face
    pupil_xy : ndarray of shape (capacity, 2, 2), pixels
        Per eye (right, left), the pupil centre; NaN when not found.
    found : ndarray of shape (capacity, 2), bool
    openness : ndarray of shape (capacity, 2)
    blob_area : ndarray of shape (capacity, 2), frame pixels
    reason : ndarray of shape (capacity, 2), object
        :data:`gaze_pipeline.vision.pupil.REASONS` key, or None when found.
    """

    def __init__(self, expected_frames: int) -> None:
        n = max(expected_frames, 1)
        self.frames = 0
        self.timestamp = np.zeros(n)
        self.box = np.full((n, 5), np.nan)
        self.landmarks = np.full((n, N_LANDMARKS, 2), np.nan)
        self.pupil_xy = np.full((n, 2, 2), np.nan)
        self.found = np.zeros((n, 2), bool)
        self.openness = np.full((n, 2), np.nan)
        self.blob_area = np.zeros((n, 2))
        self.reason = np.full((n, 2), None, dtype=object)

    def _arrays(self) -> dict[str, np.ndarray]:
        return {name: value for name, value in vars(self).items() if isinstance(value, np.ndarray)}

    def _ensure(self, i: int) -> None:
        if i < len(self.timestamp):
            return
        for name, arr in self._arrays().items():
            grown = np.empty((2 * len(arr), *arr.shape[1:]), arr.dtype)
            grown[: len(arr)] = arr
            grown[len(arr) :] = None if arr.dtype == object else (np.nan if arr.dtype.kind == "f" else 0)
            setattr(self, name, grown)

    def store(self, i: int, timestamp_s: float, result: FrameResult) -> None:
        """Keep frame ``i``'s result."""
        self._ensure(i)
        self.frames = max(self.frames, i + 1)
        self.timestamp[i] = timestamp_s
        if result.face is not None:
            self.box[i] = (*result.face.as_list(), result.face.score)
            self.landmarks[i] = result.landmarks
        for e, pupil in enumerate((result.right, result.left)):
            self.pupil_xy[i, e] = (pupil.x, pupil.y)
            self.found[i, e] = pupil.found
            self.openness[i, e] = pupil.openness
            self.blob_area[i, e] = pupil.blob_area
            self.reason[i, e] = pupil.reason


def _table(name: str, columns: dict) -> pd.DataFrame:
    # Through Arrow so the dtypes are exactly the documented schema's.
    return pa.Table.from_pydict(columns, schema=arrow_schema(name)).to_pandas()


def build_tables(
    cols: FrameColumns, glances: Glances | None, fps: float, region_of_label: dict[str, str] | None = None
) -> VisionTables:
    """The four tables of the frames stored in ``cols``; ``glances`` label them (their regions by
    ``region_of_label``, default the paper's), ``fps`` is the vision path's speed over them."""
    n = cols.frames
    frame = np.arange(n, dtype=np.int64)
    key = {"frame": frame, "timestamp_s": cols.timestamp[:n]}
    face_found = ~np.isnan(cols.box[:n, 0])
    xy = {f"{a}{i}": cols.landmarks[:n, i, k] for i in range(N_LANDMARKS) for k, a in enumerate("xy")}
    landmarks = _table(
        "landmarks",
        key
        | {"face_found": face_found}
        | {f"face_{s}": cols.box[:n, j] for j, s in enumerate(("left", "top", "right", "bottom", "score"))}
        | xy,
    )
    pupil_cols = {}
    for e, eye in enumerate(("right", "left")):
        pupil_cols |= {
            f"{eye}_x": cols.pupil_xy[:n, e, 0],
            f"{eye}_y": cols.pupil_xy[:n, e, 1],
            f"{eye}_found": cols.found[:n, e],
            f"{eye}_reason": cols.reason[:n, e],
            f"{eye}_openness": cols.openness[:n, e],
            f"{eye}_blob_area": cols.blob_area[:n, e],
        }
    pupils = _table("pupils", key | pupil_cols)

    labels = glances.label_at(cols.timestamp[:n]) if glances is not None else np.full(n, None, object)
    # Eye pose is both pupils: a frame goes on only when each eye gave one.
    pupils_found = cols.found[:n].all(axis=1)
    reason = cols.reason[:n]
    usable = face_found & pupils_found
    pruning = _table(
        "pruning_flags",
        key
        | {
            "face_found": face_found,
            "eye_closed": (reason == "closed").any(axis=1),
            "alignment_failure": (reason == "no_blob").any(axis=1),
            "pupil_found": pupils_found,
            "usable": usable,
            "label": labels,
        },
    )

    features = build_features(landmarks, pupils, pruning, region_of_label)
    return VisionTables(landmarks, pupils, pruning, features, fps)


def build_features(
    landmarks: pd.DataFrame,
    pupils: pd.DataFrame,
    pruning_flags: pd.DataFrame,
    region_of_label: dict[str, str] | None = None,
) -> pd.DataFrame:
    """Step 4 over whole tables: the ``features`` table of the usable frames.

    Parameters
    ----------
    landmarks, pupils, pruning_flags : DataFrame
        One video's tables (:mod:`gaze_pipeline.warehouse.schema`), row-aligned by frame.
    region_of_label : dict, optional
        The 11 -> 6 label mapping; labels it does not name get a null region.
        Defaults to the paper's (:data:`gaze_pipeline.annotations.DEFAULT_REGION_OF_LABEL`).
    """
    usable = pruning_flags.usable.to_numpy()
    xs, ys = [f"x{i}" for i in range(N_LANDMARKS)], [f"y{i}" for i in range(N_LANDMARKS)]
    xy = np.stack([landmarks[xs].to_numpy(), landmarks[ys].to_numpy()], axis=2)[usable]
    right = pupils[["right_x", "right_y"]].to_numpy()[usable]
    left = pupils[["left_x", "left_y"]].to_numpy()[usable]
    labels = pruning_flags.label.to_numpy(dtype=object, na_value=None)[usable]
    return _table(
        "features",
        {"frame": landmarks.frame.to_numpy()[usable], "timestamp_s": landmarks.timestamp_s.to_numpy()[usable]}
        | extract_features(xy, right, left)
        | {"label": labels, "region": region_of(labels, region_of_label)},
    )


def extract_video(
    video: str | Path,
    glances: Glances | None = None,
    *,
    vision: VisionPath | None = None,
    progress: bool = True,
    on_frame: Callable[[int, np.ndarray, FrameResult], None] | None = None,
    region_of_label: dict[str, str] | None = None,
) -> VisionTables:
    """Run steps 1-4 over every frame of a video.

    Parameters
    ----------
    video : path of the video
    glances : Glances, optional
        Annotations; they fill the ``label`` and ``region`` columns.
    vision : VisionPath or MeshPath, optional
        The front end (:func:`vision_path`); defaults to the paper's video path (:class:`VisionPath`).
        Its tracker is reset first.
    progress : bool, default True
        Show a progress bar with frames/s on stderr.
    on_frame : callable, optional
        Called as ``on_frame(index, image, result)`` for every frame (e.g. to keep a few for pictures).
    region_of_label : dict of str to str, optional
        The coding scheme's label -> region mapping for the ``region`` column; default the paper's.

    Returns
    -------
    VisionTables

    Raises
    ------
    gaze_pipeline.vision.video.VideoError
        If the video cannot be opened or stops decoding early (names the file and frame).

    Examples
    --------
    Five frames of the astronaut written as a video:

    >>> import tempfile, pathlib, cv2, numpy as np, skimage.data
    >>> image = cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2GRAY)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "astronaut.mp4"
    >>> writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (512, 512), False)
    >>> for i in range(5):
    ...     _ = writer.write(np.roll(image, 3 * i, axis=1))
    >>> writer.release()
    >>> tables = extract_video(path, progress=False)
    >>> tables.landmarks.face_found.tolist()
    [True, True, True, True, True]
    >>> tables.pruning_flags[["face_found", "pupil_found", "usable"]].sum().tolist()
    [5, 1, 1]
    >>> len(tables.features)  # a row per usable frame: both pupils found
    1
    """
    info = probe_video(video)
    vision = vision or VisionPath()
    vision.reset()
    cols = FrameColumns(info.frame_count)
    # The frame loop runs OpenCV on small images (eye patches, face windows), where its thread pool
    # costs more than it gains (~10 % of the loop on 2 cores); drives run in parallel processes.
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    start = time.perf_counter()
    try:
        with tqdm(
            total=info.frame_count or None,
            unit="frame",
            desc=Path(video).parent.name or str(video),
            disable=not progress,
            dynamic_ncols=True,
        ) as bar:
            for frame in read_frames(video):
                result = vision(frame.image)
                cols.store(frame.index, frame.timestamp_s, result)
                if on_frame is not None:
                    on_frame(frame.index, frame.image, result)
                bar.update(1)
    finally:
        cv2.setNumThreads(threads)
    fps = cols.frames / max(time.perf_counter() - start, 1e-9)
    return build_tables(cols, glances, fps, region_of_label)


def write_tables(tables: VisionTables, out_dir: str | Path, stamp: dict | None = None) -> dict[str, Path]:
    """Write each table as ``out_dir/<table>.parquet``, the four as one set
    (:func:`~gaze_pipeline.warehouse.table_sets.write_set`): a kill at any point leaves all the
    previous tables or all the new ones. ``stamp`` (the drive's content hash and the set id, see
    :mod:`gaze_pipeline.warehouse.stamps`) goes into every table's metadata, with the table's name.
    Returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {name: out_dir / f"{name}.parquet" for name, _ in tables.items()}
    arrow = {
        paths[name]: to_arrow(df, arrow_schema(name), None if stamp is None else stamp | {"table": name})
        for name, df in tables.items()
    }
    write_set(arrow, txn_dir=out_dir, name="tables")
    return paths


def read_tables(out_dir: str | Path) -> dict[str, pd.DataFrame]:
    """The four tables :func:`write_tables` wrote to ``out_dir``, after finishing any set a killed
    writer left; TableSetError if they are not one set (naming what to do)."""
    out_dir = Path(out_dir)
    paths = {name: out_dir / f"{name}.parquet" for name in SET_TABLES}
    with reading(out_dir, "tables"):
        missing = [str(p) for p in paths.values() if not p.is_file()]
        if missing:
            raise TableSetError(
                f"{out_dir}: missing {', '.join(missing)}; run gaze-pipeline extract --out {out_dir}"
            )
        check_stamps(
            {name: read_stamp(p) for name, p in paths.items()},
            str(out_dir),
            f"run gaze-pipeline extract --out {out_dir} again",
        )
        return {name: pd.read_parquet(p) for name, p in paths.items()}
