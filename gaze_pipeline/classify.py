"""Gaze for a video nobody annotated: the saved ``gaze_model`` over one drive.

Steps 1-4 (:func:`~gaze_pipeline.vision.extract.extract_video`), then step 5 with the deployable
forest, the paper's decision pruning, and the glance HMM (:mod:`gaze_pipeline.glances`) whose prior
the model file keeps from the annotated drives it was trained on. The per-frame decisions are those
of ``gaze_decisions`` for a driver outside the training set, and the glances those of
``predicted_glances`` by :data:`~gaze_pipeline.glances.DEFAULT_METHOD`.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.ensemble import RandomForestClassifier

from gaze_pipeline import glances as gm
from gaze_pipeline.errors import ForestFileError
from gaze_pipeline.learning import decision_table, frame_rate, normalise
from gaze_pipeline.learning.forest_store import load_forest, read_header
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme
from gaze_pipeline.vision.extract import VisionTables, extract_video, vision_path, vision_settings
from gaze_pipeline.vision.video import probe_video

#: The columns of ``glances.parquet``.
GLANCE_OUTPUT_COLUMNS = ["region", "start_s", "end_s", "duration_s"]


@dataclass(frozen=True)
class GazeModel:
    """A ``gaze_model`` file, checked to carry what classification needs.

    Attributes
    ----------
    path : Path
    forest : RandomForestClassifier
        Head + eye features (:attr:`features`, in order) to the paper's 6 regions.
    features : list of str
        The ``features`` table columns the forest reads.
    confidence_threshold : float
        The preset's: decisions with ``p1 / p2`` at most this are not kept.
    normalisation : str
        The preset's (:data:`~gaze_pipeline.features.NORMALISATIONS`), applied to the run's features
        over the whole video.
    vision : dict
        The vision settings its training features came from (``pupil_method``).
    prior : TemporalPrior
        The glance HMM's prior from the training drivers' annotations.
    scheme : dict
        The coding scheme its training labels were mapped with (:meth:`CodingScheme.as_dict`; a model
        saved before schemes were recorded has the paper's, the only one there was).
    drivers : list of str
        The drivers it was trained on.
    """

    path: Path
    forest: RandomForestClassifier
    features: list[str]
    confidence_threshold: float
    normalisation: str
    vision: dict
    prior: gm.TemporalPrior
    drivers: list[str]
    scheme: dict


def read_gaze_model(path: str | Path) -> GazeModel:
    """Load and check a ``gaze_model`` file (``warehouse/gaze_model/model.forest``).

    Raises
    ------
    ForestFileError
        If the file is missing, not a forest file, damaged, or was written without the vision
        settings and glance prior (by an older gaze-pipeline); the message says how to make one.
    """
    path = Path(path)
    if not path.is_file():
        raise ForestFileError(
            f"{path}: no trained gaze model there. Make one by annotating at least 2 drives (glances.csv "
            "beside each video in data/drives/<driver>/) and materializing gaze_model (`gaze-pipeline "
            "demo` does it, on sample drives when data/drives is empty), or pass --model PATH"
        )
    header = read_header(path)
    about = header.get("metadata", {})
    missing = [k for k in ("preset", "vision", "glance_prior") if k not in about]
    if missing:
        raise ForestFileError(
            f"{path}: the model does not record its {', '.join(missing)} (an older gaze-pipeline saved it); "
            "materialize gaze_model again"
        )
    forest = load_forest(path)
    return GazeModel(
        path=path,
        forest=forest,
        features=list(header["features"]),
        confidence_threshold=float(about["preset"]["confidence_threshold"]),
        normalisation=about["preset"].get("normalisation", "paper"),
        vision=dict(about["vision"]),
        prior=gm.TemporalPrior.from_dict(about["glance_prior"]),
        drivers=list(about.get("drivers", [])),
        scheme=dict(about.get("scheme") or DEFAULT_SCHEME.as_dict()),
    )


def check_compatible(
    model: GazeModel,
    pupil_method: str,
    fps: float,
    video: str | Path = "the video",
    scheme: CodingScheme = DEFAULT_SCHEME,
    front_end: str = "dlib",
) -> None:
    """Refuse a run whose features the model was not trained on, before the pass over the video.

    Raises
    ------
    ValueError
        If the model was trained on another coding scheme than ``scheme``, the run's front end
        (``dlib`` or ``mesh``) or pupil method is not the model's, or the video's frame rate is not
        the one the glance prior counts transitions at.
    """
    if model.scheme.get("fingerprint") != scheme.fingerprint():
        trained = f"{model.scheme.get('name')!r} (regions {', '.join(model.scheme.get('regions', []))})"
        raise ValueError(
            f"{model.path}: the model was trained on coding scheme {trained}, fingerprint "
            f"{model.scheme.get('fingerprint')}; this run's is {scheme.describe()}, fingerprint "
            f"{scheme.fingerprint()}: give the scheme the model was trained on (--scheme FILE), or train a "
            "model on this one (materialize gaze_model)"
        )
    trained_front = model_front_end(model)
    if trained_front != front_end:
        raise ValueError(
            f"{model.path}: the model was trained on features from the {trained_front!r} front end, this run "
            f"uses {front_end!r}; leave --vision out (the run then uses the model's, {trained_front!r}), or "
            f"train a model on {front_end!r} features (materialize process_driver and gaze_model with "
            f"vision: {front_end}, or run gaze-pipeline demo --vision {front_end})"
        )
    trained = model.vision.get("pupil_method")
    if trained != pupil_method:
        raise ValueError(
            f"{model.path}: the model was trained on features from pupil method {trained!r}, this run "
            f"uses {pupil_method!r}; leave --method out (the run then uses the model's, {trained!r}), or "
            f"train a model on {pupil_method!r} features (materialize process_driver and gaze_model with it)"
        )
    if abs(model.prior.fps - fps) > 0.5:
        raise ValueError(
            f"{video}: the video runs at {fps:g} frames/s, the model's glance prior counts transitions at "
            f"{model.prior.fps:g}; convert the video to {model.prior.fps:g} frames/s (ffmpeg -r), or train "
            "on drives recorded at its rate"
        )


def model_front_end(model: GazeModel) -> str:
    """The front end the model's features came from; models saved before there was a choice are
    ``dlib``'s."""
    return model.vision.get("front_end", "dlib")


@dataclass(frozen=True)
class Classification:
    """One video's gaze.

    Attributes
    ----------
    tables : VisionTables
        Steps 1-4 (landmarks, pupils, pruning flags, features).
    decisions : DataFrame
        Per usable frame, :func:`~gaze_pipeline.learning.decision_table`'s columns but
        ``true_region``.
    glances : DataFrame
        :data:`GLANCE_OUTPUT_COLUMNS` plus frames, by the default temporal model, in time order.
    kept_glances : DataFrame
        The same columns: the glances of the kept (confident) decisions alone, the paper's output.
    metrics : dict
        :func:`~gaze_pipeline.glances.drive_metrics` of :attr:`glances`.
    """

    tables: VisionTables
    decisions: pd.DataFrame
    glances: pd.DataFrame
    kept_glances: pd.DataFrame
    metrics: dict

    @property
    def frames_per_second(self) -> float:
        """Frames per second of the pass over the video."""
        return self.tables.frames_per_second


def classify_video(
    video: str | Path,
    model: GazeModel,
    pupil_method: str | None = None,
    *,
    front_end: str | None = None,
    centre_first_s: float | None = None,
    progress: bool = True,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> Classification:
    """Gaze region per frame and glances for one video, from a saved model.

    Parameters
    ----------
    video : path of the video
    model : GazeModel
        From :func:`read_gaze_model`.
    pupil_method : str, optional
        The run's pupil detector; default the model's. Another one is refused.
    front_end : {"dlib", "mesh"}, optional
        The run's front end; default the model's. Another one is refused.
    centre_first_s : float, optional
        With a ``driver_median`` model, centre on the video's first this many seconds only (as a
        system deciding during the drive must; ``benchmarks/centring_window.py`` measures what it
        costs); default the whole video.
    progress : bool, default True
        A progress bar with frames/s on stderr for the pass over the video.
    scheme : CodingScheme, default the paper's
        The run's coding scheme: a model trained on another is refused.

    Raises
    ------
    ValueError
        If the model does not fit the run (:func:`check_compatible`), checked before the video is read.
    gaze_pipeline.vision.video.VideoError
        If the video cannot be opened or stops decoding early.
    """
    front_end = front_end or model_front_end(model)
    method = pupil_method or vision_settings(front_end, model.vision.get("pupil_method"))["pupil_method"]
    check_compatible(model, method, probe_video(video).fps, video, scheme, front_end)
    if centre_first_s is not None and model.normalisation != "driver_median":
        raise ValueError(
            f"{model.path}: the model's features are not centred (normalisation {model.normalisation!r}), "
            "so there is no centring window to choose; leave --centre-first-s out"
        )
    tables = extract_video(video, None, vision=vision_path(front_end, method), progress=progress)
    flags = tables.pruning_flags
    # The drive is one driver: centred (if the model's features were) on its own median.
    feats = normalise(tables.features.assign(driver="video"), model.normalisation, centre_first_s)
    missing = [c for c in model.features if c not in feats]
    if missing:
        raise ValueError(f"{model.path}: the model reads features this version does not make: {missing[:5]}")
    proba = (
        model.forest.predict_proba(feats[model.features].to_numpy())
        if len(feats)
        else np.zeros((0, len(model.forest.classes_)))
    )
    decisions = decision_table(
        feats.frame.to_numpy(), feats.timestamp_s.to_numpy(), np.full(len(feats), None, object),
        model.forest.classes_, proba, model.confidence_threshold, scheme.regions,
    ).drop(columns="true_region")  # fmt: skip
    fps = frame_rate(flags.frame, flags.timestamp_s)
    obs = gm.observations_from_decisions(decisions, len(flags), fps, scheme.regions)
    glances = gm.drive_glances(
        obs, model.prior, np.full(len(flags), gm.NO_REGION), model.confidence_threshold
    )
    by = {m: g.drop(columns="source").reset_index(drop=True) for m, g in glances.groupby("source")}
    empty = pd.DataFrame(columns=list(gm.GLANCE_COLUMNS))
    mine, kept = by.get(gm.DEFAULT_METHOD, empty), by.get("kept", empty)
    return Classification(tables, decisions, mine, kept, gm.drive_metrics(mine, scheme=scheme))


def write_classification(
    result: Classification,
    out_dir: str | Path,
    title: str,
    video: str | Path | None = None,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> dict[str, Path]:
    """``out_dir/decisions.parquet`` and ``glances.parquet`` as one set (a kill leaves both old or
    both new), then ``out_dir/timeline.png`` (``title`` above it; the regions' colours those of
    ``scheme``), and with ``video`` the glances for a coder to correct, ``glances.eaf`` and
    ``glances.boris`` (a tier / subject per method: the default temporal model's and the kept
    decisions'). Returns the paths."""
    import matplotlib.pyplot as plt

    from gaze_pipeline.report.figures import glance_timeline_figure
    from gaze_pipeline.warehouse.atomic import to_arrow, write_atomic
    from gaze_pipeline.warehouse.table_sets import write_set

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {n: out_dir / f"{n}.parquet" for n in ("decisions", "glances")}
    write_set(
        {
            paths["decisions"]: to_arrow(result.decisions, None, None),
            paths["glances"]: to_arrow(result.glances[GLANCE_OUTPUT_COLUMNS], None, None),
        },
        txn_dir=out_dir,
        name="classification",
    )
    fig = glance_timeline_figure(
        {title: {gm.DEFAULT_METHOD: result.glances, "kept": result.kept_glances}}, scheme=scheme
    )
    paths["timeline"] = write_atomic(
        out_dir / "timeline.png", lambda tmp: fig.savefig(tmp, format="png", dpi=100)
    )
    plt.close(fig)
    if video is not None:
        from gaze_pipeline.annotation_files import glances_of_table, write_for_correction

        flags = result.tables.pruning_flags
        n, fps = len(flags), frame_rate(flags.frame, flags.timestamp_s)  # the video's rate
        codings = {gm.DEFAULT_METHOD: result.glances, "kept": result.kept_glances}
        paths |= write_for_correction(
            out_dir / "glances.eaf", out_dir / "glances.boris",
            {k: glances_of_table(v, scheme) for k, v in codings.items()}, video, fps, n / fps, scheme.labels,
        )  # fmt: skip
    return paths
