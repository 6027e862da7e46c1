"""Beyond the paper: from per-frame decisions to glances, and the glance metrics that analysts of
driver distraction report.

A *glance* is a maximal run of consecutive video frames given the same gaze region; it spans the
half-open frame interval ``[start_frame, end_frame)``, so ``duration_s = (end_frame - start_frame)
/ fps``. Runs break at frames without a region and at frames the video does not have. Applied to
the annotation's region of every frame, the same segmentation gives the reference glances.

The paper keeps a decision only when its confidence ``p1 / p2`` exceeds 10: about one frame in
fourteen, so its decisions alone make glances of one frame (``"kept"`` below). Frames without a
confident decision, and frames without features (no face or no pupils), are filled by one of four
temporal models (:data:`METHODS`):

``"all"``
    every decision, none dropped (the forest's top class on every frame with features); no fill.
``"hold"``
    hysteresis: the last confident decision holds, through frames without features too, until a
    confident decision for another region; nothing before the first confident decision.
``"viterbi"``
    a hidden Markov model over the six regions, decoded with the Viterbi algorithm (the single
    likeliest sequence of regions). Transitions
    and how often each region's frames lack features come from the training drivers' annotated
    glances (:func:`estimate_prior`); a frame with features emits the forest's class
    probabilities, which are proportional to the likelihood because the forest trains on
    class-balanced frames; a frame without features emits "no features", which is likelier for
    regions the face turns away for. Each region's glances last at least the shortest 5% of the
    training drivers' glances of it (a row of states the chain passes through), so one wrong
    frame cannot make a glance. Emissions can be raised to an ``emission_weight`` below 1 to trust
    the chain more; leave-one-driver-out on a rendered 36-driver population chose 1 for every
    driver (``benchmarks/glance_metrics.py``).
``"posterior"``
    the same model decoded frame by frame (posterior decoding): each frame takes the region of
    highest probability given the whole drive, from the forward-backward algorithm
    (:func:`region_posteriors`). It maximises the expected number of frames right, where Viterbi
    maximises the probability of the whole sequence; so it does not give up a short glance
    between two others whenever one path through them is likelier than each of the rest. Same
    model, no parameter of its own (:data:`DEFAULT_METHOD`).

Analysts' metrics follow the NHTSA visual-manual guidelines' vocabulary: eyes-off-road time is
the total duration of glances to any region but the road (:data:`OFF_ROAD`), and a long glance
is an off-road glance of more than 2 s.
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gaze_pipeline.glances import REGIONS, Glances, region_of
from gaze_pipeline.learning import confidence_ratio, frame_rate

#: Regions whose glances count as eyes off the road: every region but the forward road scene,
#: mirrors included (NHTSA's eyes-off-road time counts every glance away from the forward road).
OFF_ROAD = tuple(r for r in REGIONS if r != "road")

#: Ways to give frames a region: the paper's kept decisions, every decision, hysteresis, the HMM
#: decoded as a whole sequence (Viterbi) and frame by frame (posterior decoding).
METHODS = ("kept", "all", "hold", "viterbi", "posterior")

#: The method the report and the UI show first: posterior decoding. The same model as Viterbi, no
#: parameter of its own; against Viterbi (quick preset, every eligible driver): on 38 rendered
#: 60-s drives, glance recall road 81% vs 76%, mirror 84% vs 82%, precision 82% both, eyes-off-road
#: share within 5 points for 92% of drives vs 76%; on 36 drives of 22 real faces, recall 43% vs
#: 39%, better for 47% of drivers and worse for 11% (``benchmarks/glance_metrics.py``).
DEFAULT_METHOD = "posterior"

#: NHTSA's limit on a single off-road glance, seconds.
LONG_GLANCE_S = 2.0

GLANCE_COLUMNS = ("region", "start_frame", "end_frame", "start_s", "end_s", "duration_s")
"""Columns of a glance table: ``region`` (one of :data:`~gaze_pipeline.glances.REGIONS`),
``start_frame`` and ``end_frame`` (0-based, half-open), ``start_s = start_frame / fps``,
``end_s = end_frame / fps`` and ``duration_s = end_s - start_s``, one row per glance in time
order."""

NO_REGION = -1


def region_codes(regions: np.ndarray) -> np.ndarray:
    """Region names (``None`` or NaN for no region) to indices into ``REGIONS`` (-1 for none).

    Raises
    ------
    ValueError
        On a name that is not one of the paper's six regions.
    """
    lookup = {r: i for i, r in enumerate(REGIONS)}
    out = np.full(len(regions), NO_REGION, dtype=np.int64)
    for i, r in enumerate(regions):  # object arrays of strings: no vectorised lookup in numpy
        if isinstance(r, str):
            if r not in lookup:
                raise ValueError(f"frame {i}: region {r!r} is not one of {', '.join(REGIONS)}")
            out[i] = lookup[r]
    return out


def segment(codes: np.ndarray, fps: float, frame: np.ndarray | None = None) -> pd.DataFrame:
    """Cut a per-frame region sequence into glances.

    Parameters
    ----------
    codes : ndarray of shape (n,), int
        Region index per frame (into ``REGIONS``), -1 where the frame has no region.
    fps : float
        The video's frame rate.
    frame : ndarray of shape (n,), int, optional
        The frame index of each element, strictly increasing; default ``0 .. n-1``. A run breaks
        where consecutive indices are not adjacent: a glance never spans frames the video lacks.

    Returns
    -------
    DataFrame
        Columns :data:`GLANCE_COLUMNS`.
    """
    codes = np.asarray(codes, dtype=np.int64)
    frame = np.arange(len(codes)) if frame is None else np.asarray(frame, dtype=np.int64)
    if len(frame) != len(codes):
        raise ValueError(f"{len(codes)} region codes for {len(frame)} frames")
    if len(frame) > 1 and not np.all(np.diff(frame) > 0):
        raise ValueError("frame indices must be strictly increasing")
    if not len(codes):
        return _glance_table(np.array([], np.int64), np.array([], np.int64), np.array([], np.int64), fps)
    new_run = np.ones(len(codes), dtype=bool)
    new_run[1:] = (codes[1:] != codes[:-1]) | (np.diff(frame) != 1)
    starts = np.flatnonzero(new_run)
    ends = np.append(starts[1:], len(codes)) - 1  # last element of each run
    keep = codes[starts] != NO_REGION
    starts, ends = starts[keep], ends[keep]
    return _glance_table(codes[starts], frame[starts], frame[ends] + 1, fps)


def _glance_table(code: np.ndarray, start: np.ndarray, end: np.ndarray, fps: float) -> pd.DataFrame:
    return pd.DataFrame(
        {
            "region": np.array(REGIONS, dtype=object)[code] if len(code) else np.array([], dtype=object),
            "start_frame": start.astype(np.int64),
            "end_frame": end.astype(np.int64),
            "start_s": start / fps,
            "end_s": end / fps,
            "duration_s": (end - start) / fps,
        },
        columns=list(GLANCE_COLUMNS),
    )


def label_codes(labels: np.ndarray, region_of_label: dict[str, str] | None = None) -> np.ndarray:
    """Region codes of study labels per frame (e.g. ``pruning_flags.label``); -1 for no label and
    for labels without a region (uncodable, other)."""
    return region_codes(region_of(np.asarray(labels, dtype=object), region_of_label))


def annotated_codes(
    glances: Glances, frames_total: int, fps: float, region_of_label: dict[str, str] | None = None
) -> np.ndarray:
    """The annotation's region of every frame of the video (-1 outside every interval and for labels
    without a region), for frames ``0 .. frames_total-1`` at ``frame / fps``: intervals past the
    video's end are cut at its last frame."""
    return label_codes(glances.label_at(np.arange(frames_total) / fps), region_of_label)


def reference_glances(
    glances: Glances, frames_total: int, fps: float, region_of_label: dict[str, str] | None = None
) -> pd.DataFrame:
    """The annotated glances of a drive, segmented like the predictions (columns
    :data:`GLANCE_COLUMNS`); adjacent intervals whose labels map to one region (left and
    left_blindspot) are one glance."""
    return segment(annotated_codes(glances, frames_total, fps, region_of_label), fps)


@dataclass(frozen=True)
class TemporalPrior:
    """What the training drivers' annotations say about glances over time, per video frame.

    Attributes
    ----------
    initial : ndarray of shape (6,)
        Share of annotated frames per region (the chain's start), in ``REGIONS`` order.
    transition : ndarray of shape (6, 6)
        ``transition[i, j]``: probability that a frame of region ``i`` is followed by one of ``j``;
        rows sum to 1. The diagonal holds the glances' mean length: ``1 / (1 - t_ii)`` frames.
    missing : ndarray of shape (6,)
        Share of each region's annotated frames without features (no face or no pupils).
    min_frames : ndarray of shape (6,), int
        The shortest glance the chain allows per region, frames (at least 1).
    fps : float
        The frame rate the counts were made at.
    """

    initial: np.ndarray
    transition: np.ndarray
    missing: np.ndarray
    min_frames: np.ndarray
    fps: float


def estimate_prior(
    pruning_flags: pd.DataFrame, pseudo_count: float = 1.0, min_glance_quantile: float = 0.05
) -> TemporalPrior:
    """Count region-to-region transitions between consecutive annotated frames of each driver.

    Parameters
    ----------
    pruning_flags : DataFrame
        The training drivers' ``pruning_flags`` tables (:mod:`gaze_pipeline.warehouse.schema`) with a
        ``driver`` column: ``frame``, ``timestamp_s``, ``usable`` and ``label`` are used. Labels map
        to regions by the paper's mapping; frames without a region break the chain.
    pseudo_count : float, default 1
        Added to every transition count, so a transition no training driver made is unlikely, not
        impossible.
    min_glance_quantile : float, default 0.05
        Each region's shortest glance (:attr:`TemporalPrior.min_frames`) is this quantile of the
        lengths of its annotated glances, glances cut by a drive's start or end left out; 0 allows
        one-frame glances (a plain HMM).
    """
    df = pruning_flags.sort_values(["driver", "frame"], kind="stable")
    if df.empty:
        raise ValueError("no training frames to estimate glance transitions from")
    codes = label_codes(df.label.to_numpy(dtype=object, na_value=None))
    driver = df.driver.astype(str).to_numpy()
    frame = df.frame.to_numpy()
    k = len(REGIONS)
    pair = (codes[1:] >= 0) & (codes[:-1] >= 0) & (driver[1:] == driver[:-1]) & (np.diff(frame) == 1)
    counts = np.full((k, k), float(pseudo_count))
    np.add.at(counts, (codes[:-1][pair], codes[1:][pair]), 1.0)
    coded = codes >= 0
    if not coded.any():
        raise ValueError("the training drivers' frames carry no region label")
    per_region = np.bincount(codes[coded], minlength=k).astype(float)
    unusable = np.bincount(codes[coded & ~df.usable.to_numpy(bool)], minlength=k).astype(float)
    # Glance lengths: runs within one driver, not touching the drive's first or last frame.
    new_run = np.ones(len(codes), dtype=bool)
    new_run[1:] = (codes[1:] != codes[:-1]) | (driver[1:] != driver[:-1]) | (np.diff(frame) != 1)
    starts = np.flatnonzero(new_run)
    lengths = np.diff(np.append(starts, len(codes)))
    ends = starts + lengths - 1
    first = np.ones(len(codes), dtype=bool)
    first[1:] = driver[1:] != driver[:-1]
    last = np.ones(len(codes), dtype=bool)
    last[:-1] = driver[1:] != driver[:-1]
    inner = (codes[starts] >= 0) & ~first[starts] & ~last[ends]
    min_frames = np.ones(k, dtype=np.int64)
    for r in range(k):
        runs = lengths[inner & (codes[starts] == r)]
        if len(runs) and min_glance_quantile > 0:
            min_frames[r] = max(1, int(np.quantile(runs, min_glance_quantile)))
    return TemporalPrior(
        initial=(per_region + pseudo_count) / (per_region + pseudo_count).sum(),
        transition=counts / counts.sum(axis=1, keepdims=True),
        missing=(unusable + pseudo_count) / (per_region + 2 * pseudo_count),
        min_frames=min_frames,
        fps=frame_rate(df.frame, df.timestamp_s),
    )


@dataclass(frozen=True)
class FrameObservations:
    """A drive's forest output laid on its whole timeline.

    Attributes
    ----------
    frames_total : int
        Frames of the video; the timeline is ``0 .. frames_total-1``.
    fps : float
    frame : ndarray of shape (m,), int
        The frames with features (strictly increasing, each below ``frames_total``).
    proba : ndarray of shape (m, 6)
        Class probabilities on those frames, columns in ``REGIONS`` order.
    """

    frames_total: int
    fps: float
    frame: np.ndarray
    proba: np.ndarray

    @classmethod
    def from_forest(
        cls, frames_total: int, fps: float, frame: np.ndarray, classes: np.ndarray, proba: np.ndarray
    ) -> "FrameObservations":
        """From a forest's ``classes_`` and ``predict_proba`` on the frames with features; classes the
        forest never saw get probability 0.

        Raises
        ------
        ValueError
            On a frame outside the video, frames out of order, or a class outside ``REGIONS``.
        """
        frame = np.asarray(frame, dtype=np.int64)
        proba = np.asarray(proba, dtype=float)
        if len(frame) != len(proba):
            raise ValueError(f"{len(proba)} rows of probabilities for {len(frame)} frames")
        if len(frame) and (frame.min() < 0 or frame.max() >= frames_total):
            bad = int(frame[(frame < 0) | (frame >= frames_total)][0])
            raise ValueError(
                f"frame {bad} has a decision but the video has frames 0..{frames_total - 1}: "
                "the decisions belong to another video, or frames_total is wrong"
            )
        if len(frame) > 1 and not np.all(np.diff(frame) > 0):
            raise ValueError("decision frames must be strictly increasing (one decision per frame)")
        unknown = set(map(str, classes)) - set(REGIONS)
        if unknown:
            raise ValueError(f"classes outside the paper's regions: {sorted(unknown)}")
        ordered = np.zeros((len(frame), len(REGIONS)))
        for j, c in enumerate(classes):
            ordered[:, REGIONS.index(str(c))] = proba[:, j]
        return cls(int(frames_total), float(fps), frame, ordered)


def observations_from_decisions(decisions: pd.DataFrame, frames_total: int, fps: float) -> FrameObservations:
    """:class:`FrameObservations` from a driver's ``gaze_decisions`` table (the output of
    :func:`gaze_pipeline.learning.decisions_for_driver`): its ``frame`` and ``proba_<region>``
    columns."""
    missing = [f"proba_{r}" for r in REGIONS if f"proba_{r}" not in decisions]
    if missing:
        raise ValueError(
            f"the decisions lack {', '.join(missing)}: written by an older gaze-pipeline; "
            "rematerialize gaze_decisions"
        )
    proba = decisions[[f"proba_{r}" for r in REGIONS]].to_numpy(float)
    return FrameObservations.from_forest(
        frames_total, fps, decisions.frame.to_numpy(), np.array(REGIONS), proba
    )


def confident_codes(obs: FrameObservations, threshold: float) -> np.ndarray:
    """Per frame of the timeline, the region of a decision whose ``p1 / p2`` exceeds ``threshold``
    (the paper's kept decision), -1 elsewhere."""
    out = np.full(obs.frames_total, NO_REGION, dtype=np.int64)
    if len(obs.frame):
        kept = confidence_ratio(obs.proba) > threshold
        out[obs.frame[kept]] = np.argmax(obs.proba[kept], axis=1)
    return out


def every_decision_codes(obs: FrameObservations) -> np.ndarray:
    """Per frame, the forest's top class where the frame has features, -1 elsewhere."""
    out = np.full(obs.frames_total, NO_REGION, dtype=np.int64)
    if len(obs.frame):
        out[obs.frame] = np.argmax(obs.proba, axis=1)
    return out


def hold_codes(obs: FrameObservations, threshold: float) -> np.ndarray:
    """Hysteresis: each frame takes the last confident decision at or before it (-1 before the
    first)."""
    kept = confident_codes(obs, threshold)
    where = np.where(kept != NO_REGION, np.arange(obs.frames_total), -1)
    last = np.maximum.accumulate(where) if len(where) else where
    return np.where(last >= 0, kept[np.clip(last, 0, None)], NO_REGION)


def _expanded_chain(prior: TemporalPrior) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The chain with minimum glance lengths: region ``r`` becomes ``m_r = min_frames[r]`` states
    in a row, entered at the first and left from the last, whose self-loop keeps the region's mean
    glance length ``1 / (1 - t_rr)``. Returns the region of each state, the log initial
    probabilities (a drive may start in any state of a glance) and the log transition matrix."""
    k = len(REGIONS)
    m = np.maximum(np.asarray(prior.min_frames, dtype=np.int64), 1)
    region = np.repeat(np.arange(k), m)
    first = np.concatenate([[0], np.cumsum(m)[:-1]])
    last = first + m - 1
    t = np.asarray(prior.transition, dtype=float)
    mean = 1 / np.maximum(1 - np.diag(t), 1e-9)
    stay = 1 - 1 / np.maximum(mean - (m - 1), 1 + 1e-6)
    leave = t / np.maximum(1 - np.diag(t), 1e-12)[:, None]
    np.fill_diagonal(leave, 0.0)
    a = np.zeros((len(region), len(region)))
    inner = np.flatnonzero(np.isin(np.arange(len(region)), last, invert=True))
    a[inner, inner + 1] = 1.0
    a[last, last] = stay
    a[last[:, None], first[None, :]] += (1 - stay)[:, None] * leave
    with np.errstate(divide="ignore"):
        return region, np.log(prior.initial[region] / m[region]), np.log(a)


def _check_hmm(obs: FrameObservations, prior: TemporalPrior, emission_weight: float) -> None:
    if not 0 < emission_weight <= 1:
        raise ValueError(f"emission_weight must be in (0, 1], not {emission_weight}")
    if abs(prior.fps - obs.fps) > 0.5:
        raise ValueError(
            f"the prior counts transitions at {prior.fps:g} frames/s but this video runs at {obs.fps:g}; "
            "estimate the prior from drives at the same frame rate"
        )


def _log_emissions(
    obs: FrameObservations, prior: TemporalPrior, emission_weight: float, floor: float
) -> np.ndarray:
    """Per frame and region, the log likelihood of what the frame shows (shape (frames_total, 6)):
    the forest's probabilities mixed with ``floor`` of the uniform, or "no features"."""
    k = len(REGIONS)
    log_emit = np.tile(np.log(prior.missing), (obs.frames_total, 1))
    p = (1 - floor) * obs.proba + floor / k
    log_emit[obs.frame] = np.log(p) + np.log1p(-prior.missing)
    return log_emit * emission_weight


def viterbi_codes(
    obs: FrameObservations, prior: TemporalPrior, emission_weight: float = 1.0, floor: float = 0.01
) -> np.ndarray:
    """The most likely region sequence of the HMM described in the module docstring.

    Each region's glances last at least ``prior.min_frames`` frames (the region is a row of states
    that must be passed through); a drive may start or end inside a glance.

    Parameters
    ----------
    obs : FrameObservations
    prior : TemporalPrior
        From the training drivers (:func:`estimate_prior`).
    emission_weight : float, default 1
        Exponent on every frame's emission likelihood, in (0, 1]: lower trusts the transitions more.
    floor : float, default 0.01
        Probabilities are mixed with this share of the uniform distribution, so one frame's
        forest cannot rule a region out.

    Returns
    -------
    ndarray of shape (frames_total,), int
        A region for every frame (the chain has no "none" state).
    """
    _check_hmm(obs, prior, emission_weight)
    n = obs.frames_total
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    log_emit = _log_emissions(obs, prior, emission_weight, floor)
    region, log_init, log_a = _expanded_chain(prior)
    states = np.arange(len(region))
    back = np.empty((n, len(region)), dtype=np.int16)
    score = log_init + log_emit[0, region]
    for t in range(1, n):  # the recursion is sequential; each step is one small array operation
        cand = score[:, None] + log_a
        back[t] = np.argmax(cand, axis=0)
        score = cand[back[t], states] + log_emit[t, region]
    path = np.empty(n, dtype=np.int64)
    path[-1] = int(np.argmax(score))
    for t in range(n - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return region[path]


def region_posteriors(
    obs: FrameObservations, prior: TemporalPrior, emission_weight: float = 1.0, floor: float = 0.01
) -> np.ndarray:
    """Each frame's region probabilities given the whole drive, under the HMM of
    :func:`viterbi_codes` (the forward-backward algorithm, rescaled at every frame).

    Parameters
    ----------
    obs, prior, emission_weight, floor
        As for :func:`viterbi_codes`.

    Returns
    -------
    ndarray of shape (frames_total, 6)
        Rows sum to 1; columns in ``REGIONS`` order.
    """
    _check_hmm(obs, prior, emission_weight)
    n, k = obs.frames_total, len(REGIONS)
    if n == 0:
        return np.zeros((0, k))
    region, log_init, log_a = _expanded_chain(prior)
    log_emit = _log_emissions(obs, prior, emission_weight, floor)[:, region]
    # Each frame's emissions divided by their largest: the scale cancels in the marginals and the
    # largest stays 1, so nothing underflows.
    emit = np.exp(log_emit - log_emit.max(axis=1, keepdims=True))
    a = np.exp(log_a)
    forward = np.empty((n, len(region)))
    f = np.exp(log_init - log_init.max()) * emit[0]
    forward[0] = f / f.sum()
    for t in range(1, n):  # sequential, as in Viterbi; each step is one small matrix product
        f = (forward[t - 1] @ a) * emit[t]
        forward[t] = f / f.sum()
    backward = np.ones(len(region))
    state = np.empty((n, len(region)))
    state[-1] = forward[-1]
    for t in range(n - 2, -1, -1):
        backward = a @ (emit[t + 1] * backward)
        backward /= backward.sum()
        g = forward[t] * backward
        state[t] = g / g.sum()
    out = np.zeros((n, k))
    np.add.at(out.T, region, state.T)  # a region's probability: the sum over its states
    return out


def posterior_codes(
    obs: FrameObservations, prior: TemporalPrior, emission_weight: float = 1.0, floor: float = 0.01
) -> np.ndarray:
    """Posterior decoding: each frame's region of highest :func:`region_posteriors` (shape
    ``(frames_total,)``, a region for every frame)."""
    return np.argmax(region_posteriors(obs, prior, emission_weight, floor), axis=1).astype(np.int64)


def timeline(
    obs: FrameObservations,
    prior: TemporalPrior,
    threshold: float = 10.0,
    emission_weight: float = 1.0,
) -> pd.DataFrame:
    """Every frame of the video with its region under each of :data:`METHODS`.

    Returns
    -------
    DataFrame
        ``frame``, ``timestamp_s``, ``has_features`` (bool), ``decision`` (top class; null without
        features), ``confidence`` (``p1 / p2``; NaN without features), then ``region_<method>``
        for each method (null where it gives none).
    """
    n = obs.frames_total
    names = np.array(REGIONS + (None,), dtype=object)  # index -1 reads None
    has = np.zeros(n, dtype=bool)
    has[obs.frame] = True
    confidence = np.full(n, np.nan)
    if len(obs.frame):
        confidence[obs.frame] = confidence_ratio(obs.proba)
    out = pd.DataFrame(
        {
            "frame": np.arange(n, dtype=np.int64),
            "timestamp_s": np.arange(n) / obs.fps,
            "has_features": has,
            "decision": names[every_decision_codes(obs)],
            "confidence": confidence,
        }
    )
    for method, codes in method_codes(obs, prior, threshold, emission_weight).items():
        out[f"region_{method}"] = names[codes]
    return out


def method_codes(
    obs: FrameObservations, prior: TemporalPrior, threshold: float = 10.0, emission_weight: float = 1.0
) -> dict[str, np.ndarray]:
    """Per method of :data:`METHODS`, the region code of every frame (-1 for none)."""
    return {
        "kept": confident_codes(obs, threshold),
        "all": every_decision_codes(obs),
        "hold": hold_codes(obs, threshold),
        "viterbi": viterbi_codes(obs, prior, emission_weight),
        "posterior": posterior_codes(obs, prior, emission_weight),
    }


def predicted_glances(timeline_table: pd.DataFrame, method: str, fps: float) -> pd.DataFrame:
    """The glances of one method's column of a :func:`timeline` table (columns
    :data:`GLANCE_COLUMNS`)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")
    codes = region_codes(timeline_table[f"region_{method}"].to_numpy(dtype=object, na_value=None))
    return segment(codes, fps, timeline_table.frame.to_numpy())


def drive_glances(
    obs: FrameObservations,
    prior: TemporalPrior,
    reference: np.ndarray,
    threshold: float = 10.0,
    emission_weight: float = 1.0,
) -> pd.DataFrame:
    """A drive's annotated glances and each method's predicted glances, in one table.

    Parameters
    ----------
    obs : FrameObservations
    prior : TemporalPrior
        From the other drivers (:func:`estimate_prior`).
    reference : ndarray of shape (frames_total,), int
        The annotation's region code per frame (:func:`label_codes` of ``pruning_flags.label``, or
        :func:`annotated_codes`).
    threshold, emission_weight : float
        See :func:`confident_codes` and :func:`viterbi_codes`.

    Returns
    -------
    DataFrame
        ``source`` (``"annotated"`` or one of :data:`METHODS`) and :data:`GLANCE_COLUMNS`.
    """
    if len(reference) != obs.frames_total:
        raise ValueError(f"{len(reference)} annotated frames for a video of {obs.frames_total}")
    tables = {"annotated": segment(reference, obs.fps)}
    for method, codes in method_codes(obs, prior, threshold, emission_weight).items():
        tables[method] = segment(codes, obs.fps)
    return pd.concat([t.assign(source=name) for name, t in tables.items()], ignore_index=True).reindex(
        columns=["source", *GLANCE_COLUMNS]
    )


def drive_glance_tables(glances: pd.DataFrame, max_gap_s: float = 0.5) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Scores and analysts' metrics of every method of a :func:`drive_glances` table.

    Returns
    -------
    (scores, metrics) : DataFrame, DataFrame
        ``scores``: ``method`` and the columns of :func:`glance_scores`, one row per method and
        region; ``metrics``: ``method`` and the columns of :func:`metrics_side_by_side`.
    """
    true = glances[glances.source == "annotated"].reset_index(drop=True)
    scores, metrics = [], []
    for method in METHODS:
        pred = glances[glances.source == method].reset_index(drop=True)
        scores.append(glance_scores(pred, true).assign(method=method))
        metrics.append(metrics_side_by_side(pred, true, max_gap_s).assign(method=method))
    scores, metrics = pd.concat(scores, ignore_index=True), pd.concat(metrics, ignore_index=True)
    return (
        scores.reindex(columns=["method", *SCORE_COLUMNS]),
        metrics.reindex(columns=["method", "metric", "annotated", "predicted", "difference"]),
    )


# ---- glance-level scores ---------------------------------------------------------------------------


def match_glances(predicted: pd.DataFrame, true: pd.DataFrame, min_overlap: float = 0.5) -> pd.DataFrame:
    """Pair predicted glances with annotated ones, one to one.

    A predicted glance P matches a true glance T when both have the same region and their common
    frames cover at least ``min_overlap`` of each: ``|P ∩ T| >= min_overlap * max(|P|, |T|)``, in
    frames. With ``min_overlap >= 0.5`` a glance can meet this with at most one glance of the other
    side (two disjoint glances cannot each hold more than half of it), up to exact halves, which
    go to the larger overlap, then the earlier glance.

    Returns
    -------
    DataFrame
        One row per matched pair: ``predicted`` and ``true`` (row positions in the inputs),
        ``region``, ``overlap_s``, ``onset_error_s`` (predicted start minus true start) and
        ``duration_error_s`` (predicted duration minus true duration).
    """
    cols = ["predicted", "true", "region", "overlap_s", "onset_error_s", "duration_error_s"]
    if predicted.empty or true.empty:
        return pd.DataFrame(columns=cols)
    ps, pe = predicted.start_frame.to_numpy()[:, None], predicted.end_frame.to_numpy()[:, None]
    ts, te = true.start_frame.to_numpy()[None, :], true.end_frame.to_numpy()[None, :]
    inter = np.clip(np.minimum(pe, te) - np.maximum(ps, ts), 0, None)
    same = predicted.region.to_numpy()[:, None] == true.region.to_numpy()[None, :]
    ok = same & (inter > 0) & (inter >= min_overlap * np.maximum(pe - ps, te - ts))
    i, j = np.nonzero(ok)
    order = np.lexsort((j, i, -inter[i, j]))  # larger overlaps first
    used_p, used_t, pairs = set(), set(), []
    for a, b in zip(i[order], j[order]):  # at most a few candidate pairs per glance
        if a not in used_p and b not in used_t:
            used_p.add(a)
            used_t.add(b)
            pairs.append((a, b))
    pairs.sort()
    a = np.array([p for p, _ in pairs], dtype=np.int64)
    b = np.array([t for _, t in pairs], dtype=np.int64)
    p, t = predicted.iloc[a], true.iloc[b]
    return pd.DataFrame(
        {
            "predicted": a,
            "true": b,
            "region": t.region.to_numpy(),
            "overlap_s": inter[a, b] * (t.duration_s.to_numpy() / (te[0, b] - ts[0, b])),
            "onset_error_s": p.start_s.to_numpy() - t.start_s.to_numpy(),
            "duration_error_s": p.duration_s.to_numpy() - t.duration_s.to_numpy(),
        },
        columns=cols,
    )


SCORE_COLUMNS = (
    "region", "true_glances", "predicted_glances", "recalled", "precise", "recall", "precision",
    "onset_error_median_s", "onset_error_abs_median_s", "duration_error_median_s",
    "duration_error_abs_median_s",
)  # fmt: skip


def glance_scores(
    predicted: pd.DataFrame, true: pd.DataFrame, min_duration_s: float = 0.5, min_overlap: float = 0.5
) -> pd.DataFrame:
    """Glance detection precision and recall, onset and duration errors, per region and overall.

    Parameters
    ----------
    predicted, true : DataFrame
        Glance tables (:data:`GLANCE_COLUMNS`) of one drive.
    min_duration_s : float, default 0.5
        Recall counts the true glances at least this long, precision the predicted glances at least
        this long; either may match a glance of any length on the other side.
    min_overlap : float, default 0.5
        See :func:`match_glances`.

    Returns
    -------
    DataFrame
        One row per region and a last row ``"all"``; columns :data:`SCORE_COLUMNS`: counts of
        true and predicted glances of at least ``min_duration_s``, how many of each are matched
        (``recalled``, ``precise``), ``recall`` and ``precision`` (NaN with nothing to count), and
        over the matched long true glances the median signed and absolute onset error
        (predicted start - true start) and duration error (predicted - true), seconds.
    """
    pairs = match_glances(predicted, true, min_overlap)
    long_true = true.duration_s.to_numpy() >= min_duration_s - 1e-9
    long_pred = predicted.duration_s.to_numpy() >= min_duration_s - 1e-9
    matched_true = np.zeros(len(true), dtype=bool)
    matched_pred = np.zeros(len(predicted), dtype=bool)
    matched_true[pairs.true.to_numpy(dtype=np.int64)] = True
    matched_pred[pairs.predicted.to_numpy(dtype=np.int64)] = True
    pairs = pairs[long_true[pairs.true.to_numpy(dtype=np.int64)]]
    rows = []
    for region in REGIONS + ("all",):
        t_in = long_true & ((true.region == region).to_numpy() if region != "all" else True)
        p_in = long_pred & ((predicted.region == region).to_numpy() if region != "all" else True)
        pr = pairs if region == "all" else pairs[pairs.region == region]
        onset, dur = pr.onset_error_s.to_numpy(float), pr.duration_error_s.to_numpy(float)
        rows.append(
            {
                "region": region,
                "true_glances": int(t_in.sum()),
                "predicted_glances": int(p_in.sum()),
                "recalled": int((t_in & matched_true).sum()),
                "precise": int((p_in & matched_pred).sum()),
                "recall": (t_in & matched_true).sum() / t_in.sum() if t_in.any() else np.nan,
                "precision": (p_in & matched_pred).sum() / p_in.sum() if p_in.any() else np.nan,
                "onset_error_median_s": _median(onset),
                "onset_error_abs_median_s": _median(np.abs(onset)),
                "duration_error_median_s": _median(dur),
                "duration_error_abs_median_s": _median(np.abs(dur)),
            }
        )
    return pd.DataFrame(rows, columns=list(SCORE_COLUMNS))


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else float("nan")


def glance_confusion(true: pd.DataFrame, predicted_codes: np.ndarray) -> pd.DataFrame:
    """Per-region confusion at glance level: each true glance counts once, toward the region that
    the prediction gives most of its frames (ties to the earlier region in ``REGIONS``), or
    ``"none"`` when the prediction gives none of its frames a region.

    Parameters
    ----------
    true : DataFrame
        Annotated glances (:data:`GLANCE_COLUMNS`).
    predicted_codes : ndarray of shape (frames_total,), int
        The predicted region code of every frame (-1 for none), e.g. from :func:`method_codes`.

    Returns
    -------
    DataFrame
        Rows the true region, columns the predicted regions and ``"none"``; glance counts.
    """
    k = len(REGIONS)
    counts = np.zeros((k, k + 1), dtype=np.int64)
    if not true.empty:
        start, end = true.start_frame.to_numpy(), true.end_frame.to_numpy()
        if end.max() > len(predicted_codes):
            raise ValueError(
                f"a true glance ends at frame {end.max()}, past the {len(predicted_codes)} predicted frames"
            )
        glance_id = np.repeat(np.arange(len(true)), end - start)
        frames = np.concatenate([np.arange(s, e) for s, e in zip(start, end)])
        votes = np.zeros((len(true), k + 1), dtype=np.int64)
        # Column k counts frames without a predicted region.
        np.add.at(votes, (glance_id, np.where(predicted_codes[frames] >= 0, predicted_codes[frames], k)), 1)
        winner = np.where(votes[:, :k].any(axis=1), np.argmax(votes[:, :k], axis=1), k)
        np.add.at(counts, (region_codes(true.region.to_numpy(object)), winner), 1)
    return pd.DataFrame(counts, index=list(REGIONS), columns=list(REGIONS) + ["none"])


# ---- analysts' per-drive metrics ---------------------------------------------------------------------


def drive_metrics(glances: pd.DataFrame, max_gap_s: float = 0.5) -> dict[str, float]:
    """The glance metrics distraction studies report, for one drive.

    Parameters
    ----------
    glances : DataFrame
        One drive's glances (:data:`GLANCE_COLUMNS`), predicted or annotated.
    max_gap_s : float, default 0.5
        Two consecutive glances count as a transition when at most this much time without a region
        separates them (an uncodable spell, or frames the method leaves empty).

    Returns
    -------
    dict of str to float
        ``coded_s`` (time in glances), ``eyes_off_road_s`` (time in glances to :data:`OFF_ROAD`),
        ``eyes_off_road_share`` (of ``coded_s``), ``off_road_glances``, ``long_off_road_glances``
        (off-road glances over :data:`LONG_GLANCE_S`), ``longest_off_road_s`` (0 with none);
        per region ``glances_<r>``, ``mean_duration_<r>_s`` and ``p85_duration_<r>_s`` (85th
        percentile, linear interpolation; NaN without glances); per ordered pair of regions
        ``transitions_<from>__<to>``.
    """
    region = glances.region.to_numpy(object)
    dur = glances.duration_s.to_numpy(float)
    off = np.isin(region, OFF_ROAD)
    coded = float(dur.sum())
    out = {
        "coded_s": coded,
        "eyes_off_road_s": float(dur[off].sum()),
        "eyes_off_road_share": float(dur[off].sum() / coded) if coded > 0 else np.nan,
        "off_road_glances": int(off.sum()),
        "long_off_road_glances": int((off & (dur > LONG_GLANCE_S + 1e-9)).sum()),
        "longest_off_road_s": float(dur[off].max()) if off.any() else 0.0,
    }
    for r in REGIONS:
        d = dur[region == r]
        out[f"glances_{r}"] = int(len(d))
        out[f"mean_duration_{r}_s"] = float(d.mean()) if len(d) else np.nan
        out[f"p85_duration_{r}_s"] = float(np.percentile(d, 85)) if len(d) else np.nan
    codes = region_codes(region)
    gap = glances.start_s.to_numpy(float)[1:] - glances.end_s.to_numpy(float)[:-1]
    step = gap <= max_gap_s + 1e-9
    k = len(REGIONS)
    trans = np.zeros((k, k), dtype=np.int64)
    np.add.at(trans, (codes[:-1][step], codes[1:][step]), 1)
    for i, a in enumerate(REGIONS):
        for j, b in enumerate(REGIONS):
            if i != j:
                out[f"transitions_{a}__{b}"] = int(trans[i, j])
    return out


def metrics_side_by_side(predicted: pd.DataFrame, true: pd.DataFrame, max_gap_s: float = 0.5) -> pd.DataFrame:
    """:func:`drive_metrics` of a drive's predicted and annotated glances.

    Returns
    -------
    DataFrame
        ``metric``, ``annotated``, ``predicted``, ``difference`` (predicted - annotated), one row
        per metric in the order of :func:`drive_metrics`.
    """
    a, p = drive_metrics(true, max_gap_s), drive_metrics(predicted, max_gap_s)
    out = pd.DataFrame({"metric": list(a), "annotated": [float(a[m]) for m in a]})
    out["predicted"] = [float(p[m]) for m in a]
    out["difference"] = out.predicted - out.annotated
    return out


# ---- figure ---------------------------------------------------------------------------------------

#: One colour per region (colour-blind-safe Okabe-Ito palette), road in grey.
REGION_COLOURS = {
    "road": "#999999", "center_stack": "#E69F00", "instrument_cluster": "#56B4E9",
    "rearview_mirror": "#009E73", "left": "#0072B2", "right": "#D55E00",
}  # fmt: skip


def glance_timeline_figure(drives: dict[str, dict[str, pd.DataFrame]], seconds: float | None = None):
    """Annotated and predicted glances over time, one panel per drive, one row per glance table.

    Parameters
    ----------
    drives : dict of str to dict of str to DataFrame
        Drive name to ``{row label: glance table}`` (:data:`GLANCE_COLUMNS`), drawn top to bottom,
        e.g. ``{"d001": {"annotated": true, "viterbi": pred, "kept": paper}}``.
    seconds : float, optional
        Show only the first ``seconds`` of each drive.

    Returns
    -------
    matplotlib.figure.Figure
        Save it with ``fig.savefig(path)``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    rows = max((len(v) for v in drives.values()), default=1)
    fig, axes = plt.subplots(
        len(drives), 1, figsize=(11, 0.45 * rows * len(drives) + 1.2), squeeze=False, sharex=True
    )
    for ax, (name, tables) in zip(axes[:, 0], drives.items()):
        for y, g in enumerate(tables.values()):
            spans = [(s, d) for s, d in zip(g.start_s, g.duration_s)]
            colours = [REGION_COLOURS[r] for r in g.region]
            ax.broken_barh(spans, (y - 0.4, 0.8), facecolors=colours, edgecolor="none")
        ax.set_yticks(range(len(tables)), list(tables), fontsize=8)
        ax.set_ylim(len(tables) - 0.5, -0.5)
        ax.set_title(name, fontsize=9, loc="left")
        if seconds is not None:
            ax.set_xlim(0, seconds)
    axes[-1, 0].set_xlabel("time, s")
    fig.legend(
        handles=[Patch(color=c, label=r.replace("_", " ")) for r, c in REGION_COLOURS.items()],
        loc="lower center",
        ncol=6,
        fontsize=8,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


# ---- over a population ---------------------------------------------------------------------------


def population_summary(
    scores: pd.DataFrame, metrics: pd.DataFrame, within_points: float = 5.0
) -> pd.DataFrame:
    """Per method, the glance figures of many drives (issue 15's targets among them).

    Parameters
    ----------
    scores, metrics : DataFrame
        :func:`drive_glance_tables`' two tables of every drive, each with a ``driver`` column.
    within_points : float, default 5
        A drive's predicted eyes-off-road share is "within" when it is this many percentage points
        or fewer from the annotation's.

    Returns
    -------
    DataFrame
        One row per method of :data:`METHODS`: ``drivers``; ``recall_<region>`` and ``recall_all``,
        pooled over drives (recalled true glances of at least 0.5 s over all such glances), and
        ``precision_all`` likewise; ``onset_error_abs_s`` and ``duration_error_abs_s``, the median
        over drives of each drive's median absolute error; ``share_error_points_median``, the
        median over drives of |predicted - annotated| eyes-off-road share, points; and
        ``share_within`` (the fraction of drives within ``within_points``).
    """
    rows = []
    for method in METHODS:
        s = scores[scores.method == method]
        m = metrics[(metrics.method == method) & (metrics.metric == "eyes_off_road_share")]
        row = {"method": method, "drivers": int(s.driver.nunique())}
        for region in (*REGIONS, "all"):
            r = s[s.region == region]
            row[f"recall_{region}"] = (
                r.recalled.sum() / r.true_glances.sum() if r.true_glances.sum() else np.nan
            )
        every = s[s.region == "all"]
        row["precision_all"] = (
            every.precise.sum() / every.predicted_glances.sum() if every.predicted_glances.sum() else np.nan
        )
        row["onset_error_abs_s"] = float(every.onset_error_abs_median_s.median())
        row["duration_error_abs_s"] = float(every.duration_error_abs_median_s.median())
        error = (m.predicted - m.annotated).abs().to_numpy(float) * 100
        error = error[np.isfinite(error)]
        row["share_error_points_median"] = float(np.median(error)) if len(error) else np.nan
        row["share_within"] = float((error <= within_points + 1e-9).mean()) if len(error) else np.nan
        rows.append(row)
    return pd.DataFrame(rows)
