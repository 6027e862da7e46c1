"""The temporal models that give every frame a region (:data:`METHODS`), the hidden Markov model
among them: its prior from the training drivers' annotations, the forest's decisions as
observations, Viterbi and posterior decoding, and a drive's glances by each model."""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.glances.segmentation import GLANCE_COLUMNS, NO_REGION, label_codes, region_codes, segment
from gaze_pipeline.learning import confidence_ratio, frame_rate
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme

#: Ways to give frames a region: the paper's kept decisions, every decision, hysteresis, the HMM
#: decoded as a whole sequence (Viterbi) and frame by frame (posterior decoding).
METHODS = ("kept", "all", "hold", "viterbi", "posterior")

#: The method the report and the UI show first: posterior decoding. The same model as Viterbi, no
#: parameter of its own; against Viterbi (quick preset, every eligible driver): on 38 rendered
#: 60-s drives, glance recall road 81% vs 76%, mirror 84% vs 82%, precision 82% both, eyes-off-road
#: share within 5 points for 92% of drives vs 76%; on 36 drives of 22 real faces, recall 43% vs
#: 39%, better for 47% of drivers and worse for 11% (``benchmarks/glance_metrics.py``).
DEFAULT_METHOD = "posterior"

#: The ``pruning_flags`` columns :func:`estimate_prior` reads (and a drive's timeline needs).
FLAG_COLUMNS = ["frame", "timestamp_s", "usable", "label"]


@dataclass(frozen=True)
class TemporalPrior:
    """What the training drivers' annotations say about glances over time, per video frame.

    Attributes
    ----------
    initial : ndarray of shape (k,)
        Share of annotated frames per region (the chain's start), in the order of the coding
        scheme's k regions.
    transition : ndarray of shape (k, k)
        ``transition[i, j]``: probability that a frame of region ``i`` is followed by one of ``j``;
        rows sum to 1. The diagonal holds the glances' mean length: ``1 / (1 - t_ii)`` frames.
    missing : ndarray of shape (k,)
        Share of each region's annotated frames without features (no face or no pupils).
    min_frames : ndarray of shape (k,), int
        The shortest glance the chain allows per region, frames (at least 1).
    fps : float
        The frame rate the counts were made at.
    """

    initial: np.ndarray
    transition: np.ndarray
    missing: np.ndarray
    min_frames: np.ndarray
    fps: float

    def as_dict(self) -> dict:
        """Plain lists and numbers (JSON), for keeping the prior with a saved model."""
        return {
            "initial": self.initial.tolist(), "transition": self.transition.tolist(),
            "missing": self.missing.tolist(), "min_frames": self.min_frames.tolist(), "fps": float(self.fps),
        }  # fmt: skip

    @classmethod
    def from_dict(cls, d: dict) -> "TemporalPrior":
        """The prior :meth:`as_dict` gave (float64 round-trips exactly through JSON)."""
        return cls(
            initial=np.asarray(d["initial"], float), transition=np.asarray(d["transition"], float),
            missing=np.asarray(d["missing"], float), min_frames=np.asarray(d["min_frames"], np.int64),
            fps=float(d["fps"]),
        )  # fmt: skip


def estimate_prior(
    pruning_flags: pd.DataFrame,
    pseudo_count: float = 1.0,
    min_glance_quantile: float = 0.05,
    scheme: CodingScheme = DEFAULT_SCHEME,
) -> TemporalPrior:
    """Count region-to-region transitions between consecutive annotated frames of each driver.

    Parameters
    ----------
    pruning_flags : DataFrame
        The training drivers' ``pruning_flags`` tables (:mod:`gaze_pipeline.warehouse.schema`) with a
        ``driver`` column: ``frame``, ``timestamp_s``, ``usable`` and ``label`` are used. Labels map
        to regions by ``scheme``'s mapping; frames without a region break the chain.
    pseudo_count : float, default 1
        Added to every transition count, so a transition no training driver made is unlikely, not
        impossible.
    min_glance_quantile : float, default 0.05
        Each region's shortest glance (:attr:`TemporalPrior.min_frames`) is this quantile of the
        lengths of its annotated glances, glances cut by a drive's start or end left out; 0 allows
        one-frame glances (a plain HMM).
    scheme : CodingScheme, default the paper's
        The coding scheme: its regions are the chain's states, in order.
    """
    df = pruning_flags.sort_values(["driver", "frame"], kind="stable")
    if df.empty:
        raise ValueError("no training frames to estimate glance transitions from")
    codes = label_codes(
        df.label.to_numpy(dtype=object, na_value=None), scheme.region_of_label, scheme.regions
    )
    driver = df.driver.astype(str).to_numpy()
    frame = df.frame.to_numpy()
    k = len(scheme.regions)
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
    proba : ndarray of shape (m, k)
        Class probabilities on those frames, columns in ``regions`` order.
    regions : tuple of str, default the paper's 6
        The coding scheme's regions, in order: the codes every method gives index them.
    """

    frames_total: int
    fps: float
    frame: np.ndarray
    proba: np.ndarray
    regions: tuple[str, ...] = REGIONS

    @classmethod
    def from_forest(
        cls,
        frames_total: int,
        fps: float,
        frame: np.ndarray,
        classes: np.ndarray,
        proba: np.ndarray,
        regions: tuple[str, ...] = REGIONS,
    ) -> "FrameObservations":
        """From a forest's ``classes_`` and ``predict_proba`` on the frames with features; classes the
        forest never saw get probability 0.

        Raises
        ------
        ValueError
            On a frame outside the video, frames out of order, or a class outside ``regions``.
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
        regions = tuple(regions)
        unknown = set(map(str, classes)) - set(regions)
        if unknown:
            raise ValueError(f"classes outside the coding scheme's regions: {sorted(unknown)}")
        ordered = np.zeros((len(frame), len(regions)))
        for j, c in enumerate(classes):
            ordered[:, regions.index(str(c))] = proba[:, j]
        return cls(int(frames_total), float(fps), frame, ordered, regions)


def observations_from_decisions(
    decisions: pd.DataFrame, frames_total: int, fps: float, regions: tuple[str, ...] = REGIONS
) -> FrameObservations:
    """:class:`FrameObservations` from a driver's ``gaze_decisions`` table (the output of
    :func:`gaze_pipeline.learning.decisions_for_driver`): its ``frame`` and ``proba_<region>``
    columns, one per region of the coding scheme (``regions``, default the paper's)."""
    missing = [f"proba_{r}" for r in regions if f"proba_{r}" not in decisions]
    if missing:
        raise ValueError(
            f"the decisions lack {', '.join(missing)}: written by an older gaze-pipeline; "
            "rematerialize gaze_decisions"
        )
    proba = decisions[[f"proba_{r}" for r in regions]].to_numpy(float)
    return FrameObservations.from_forest(
        frames_total, fps, decisions.frame.to_numpy(), np.array(regions), proba, regions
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
    k = len(prior.initial)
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
    if len(prior.initial) != len(obs.regions):
        raise ValueError(
            f"the prior has {len(prior.initial)} regions but the decisions {len(obs.regions)} "
            f"({', '.join(obs.regions)}): estimate the prior under the same coding scheme"
        )
    if abs(prior.fps - obs.fps) > 0.5:
        raise ValueError(
            f"the prior counts transitions at {prior.fps:g} frames/s but this video runs at {obs.fps:g}; "
            "estimate the prior from drives at the same frame rate"
        )


def _log_emissions(
    obs: FrameObservations, prior: TemporalPrior, emission_weight: float, floor: float
) -> np.ndarray:
    """Per frame and region, the log likelihood of what the frame shows (shape (frames_total, k)):
    the forest's probabilities mixed with ``floor`` of the uniform, or "no features"."""
    k = len(obs.regions)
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
    ndarray of shape (frames_total, k)
        Rows sum to 1; columns in ``obs.regions`` order.
    """
    _check_hmm(obs, prior, emission_weight)
    n, k = obs.frames_total, len(obs.regions)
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
    names = np.array(tuple(obs.regions) + (None,), dtype=object)  # index -1 reads None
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
    """Per method of :data:`METHODS`, the region code of every frame (-1 for none).

    A drive without a single frame with features gets no region from any method: the HMM would
    otherwise fill it from the prior alone, a guess that says nothing about this driver.
    """
    if not len(obs.frame):
        return {m: np.full(obs.frames_total, NO_REGION, dtype=np.int64) for m in METHODS}
    return {
        "kept": confident_codes(obs, threshold),
        "all": every_decision_codes(obs),
        "hold": hold_codes(obs, threshold),
        "viterbi": viterbi_codes(obs, prior, emission_weight),
        "posterior": posterior_codes(obs, prior, emission_weight),
    }


def predicted_glances(
    timeline_table: pd.DataFrame, method: str, fps: float, regions: tuple[str, ...] = REGIONS
) -> pd.DataFrame:
    """The glances of one method's column of a :func:`timeline` table (columns
    :data:`GLANCE_COLUMNS`; ``regions``: the coding scheme's, default the paper's)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")
    codes = region_codes(timeline_table[f"region_{method}"].to_numpy(dtype=object, na_value=None), regions)
    return segment(codes, fps, timeline_table.frame.to_numpy(), regions)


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
        :func:`annotated_codes`), into ``obs.regions``.
    threshold, emission_weight : float
        See :func:`confident_codes` and :func:`viterbi_codes`.

    Returns
    -------
    DataFrame
        ``source`` (``"annotated"`` or one of :data:`METHODS`) and :data:`GLANCE_COLUMNS`.
    """
    if len(reference) != obs.frames_total:
        raise ValueError(f"{len(reference)} annotated frames for a video of {obs.frames_total}")
    tables = {"annotated": segment(reference, obs.fps, regions=obs.regions)}
    for method, codes in method_codes(obs, prior, threshold, emission_weight).items():
        tables[method] = segment(codes, obs.fps, regions=obs.regions)
    return pd.concat([t.assign(source=name) for name, t in tables.items()], ignore_index=True).reindex(
        columns=["source", *GLANCE_COLUMNS]
    )
