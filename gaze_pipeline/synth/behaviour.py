"""How a rendered driver looks around: vehicles, gaze strategies and the glance sequence.

A driver's owlness alpha in [0, 1] splits each gaze shift between the head (alpha) and the eyes
(1 - alpha); the eyes rotate at most ``eye_limit`` degrees in the head, so far targets force the
head to move. Glances follow a semi-Markov sequence: road glances alternate with off-road glances
of realistic durations, off-road regions are drawn to keep every region well represented, and
occasional uncodable / other periods exercise the 11 -> 6 label mapping. Under another coding
scheme (:func:`glance_plan`) the glances are drawn in its regions and labels, toward its directions.
Angles are degrees: yaw positive to the driver's right, pitch positive up.
"""

from dataclasses import asdict, dataclass

import numpy as np

from gaze_pipeline.annotations import Glances
from gaze_pipeline.scheme import DEFAULT_SCHEME, CodingScheme, is_default

#: Per vehicle: the camera's placement (yaw and pitch of the driver's road-facing head as the camera
#: sees it; the camera sits low on the dashboard, right of the steering wheel in the Equinox, left
#: of centre in the XC60) and the gaze direction (yaw, pitch) of each study label, degrees.
VEHICLES = {
    "equinox": {
        "camera": {"yaw_deg": 8.0, "pitch_deg": 10.0, "distance_mm": 650.0, "focal_px": 900.0},
        "directions": {
            "road": (0, 0), "center_stack": (22, -26), "instrument_cluster": (2, -18),
            "rearview_mirror": (26, 12), "left": (-32, -2), "left_blindspot": (-38, -4),
            "right": (36, -4), "right_blindspot": (42, -2), "passenger": (32, -10),
        },
    },
    "xc60": {
        "camera": {"yaw_deg": -5.0, "pitch_deg": 6.0, "distance_mm": 620.0, "focal_px": 880.0},
        "directions": {
            "road": (0, 0), "center_stack": (18, -28), "instrument_cluster": (-1, -16),
            "rearview_mirror": (24, 14), "left": (-34, 0), "left_blindspot": (-40, -3),
            "right": (38, -3), "right_blindspot": (44, -1), "passenger": (30, -12),
        },
    },
}  # fmt: skip

OFF_ROAD = ("center_stack", "instrument_cluster", "rearview_mirror", "left", "right")
SUB_LABELS = {
    "left": (("left", 0.7), ("left_blindspot", 0.3)),
    "right": (("right", 0.5), ("right_blindspot", 0.2), ("passenger", 0.3)),
}


@dataclass(frozen=True)
class GlancePlan:
    """What a rendered driver's glances are drawn from, under one coding scheme.

    Attributes
    ----------
    road : str
        The label of a road glance (the glances between the others).
    away : tuple of str
        The regions of the glances between road glances, each drawn to keep them evenly seen.
    sub_labels : dict of str to tuple of (str, float)
        Per region with several labels: each label and its probability.
    excluded : tuple of str
        The labels without a region, of the occasional glance that is neither trained on nor scored.
    directions : dict of str to dict of str to (float, float)
        Per vehicle, each label's gaze direction (yaw, pitch), degrees.
    """

    road: str
    away: tuple[str, ...]
    sub_labels: dict[str, tuple[tuple[str, float], ...]]
    excluded: tuple[str, ...]
    directions: dict[str, dict[str, tuple[float, float]]]


#: The paper's scheme as the renderer has always drawn it: per-vehicle directions of each label.
PAPER_PLAN = GlancePlan(
    "road", OFF_ROAD, SUB_LABELS, ("uncodable", "other"), {v: VEHICLES[v]["directions"] for v in VEHICLES}
)


def glance_plan(scheme: CodingScheme = DEFAULT_SCHEME) -> GlancePlan:
    """The glances a rendered drive is drawn from under ``scheme``.

    The paper's scheme gives :data:`PAPER_PLAN`, so its drives render as they always have (its
    file's directions are close to the per-vehicle ones it always drew; a copy with other directions
    is drawn as another scheme). Another scheme's road glances take the first label of its first
    on-road region; every other region is looked at in turn, a region's labels equally often, each
    label toward its region's
    ``direction`` (the same in both vehicles: the camera's placement still differs).
    """
    if is_default(scheme) and scheme.directions == DEFAULT_SCHEME.directions:
        return PAPER_PLAN
    labels_of = {
        r: [label for label in scheme.labels if scheme.region_of_label.get(label) == r]
        for r in scheme.regions
    }
    road_region = scheme.on_road[0]
    away = tuple(r for r in scheme.regions if r != road_region)
    subs = {r: tuple((label, 1 / len(ls)) for label in ls) for r, ls in labels_of.items() if len(ls) > 1}
    excluded = tuple(label for label in scheme.labels if label not in scheme.region_of_label)
    directions = {label: scheme.directions[r] for label, r in scheme.region_of_label.items()}
    return GlancePlan(
        labels_of[road_region][0], away, subs, excluded, {v: dict(directions) for v in VEHICLES}
    )


@dataclass(frozen=True)
class Strategy:
    """A driver's gaze strategy.

    Attributes
    ----------
    owlness : float
        Share of a gaze shift made by the head (1 = owl, 0 = lizard).
    owlness_noise : float
        Standard deviation of the per-glance owlness.
    eye_limit_yaw, eye_limit_pitch : float
        Largest eye-in-head rotation, degrees.
    direction_noise : float
        Standard deviation of a glance's target around its region's direction, degrees.
    head_time_constant_s, gaze_time_constant_s : float
        First-order lag of the head and of the gaze toward their targets.
    eye_aperture : float
        How wide the driver's eyes open, relative to the source photo.
    head_sway_deg : float
        Standard deviation of the head's postural sway in yaw (pitch: 0.8 of it), degrees.
    """

    owlness: float
    owlness_noise: float = 0.06
    eye_limit_yaw: float = 40.0
    eye_limit_pitch: float = 26.0
    direction_noise: float = 2.5
    head_time_constant_s: float = 0.18
    gaze_time_constant_s: float = 0.035
    eye_aperture: float = 1.0
    head_sway_deg: float = 4.0

    def as_dict(self) -> dict:
        return asdict(self)


def glance_sequence(
    rng: np.random.Generator,
    seconds: float,
    clear: np.ndarray | None = None,
    fps: float = 30.0,
    plan: GlancePlan = PAPER_PLAN,
) -> Glances:
    """A semi-Markov glance sequence of ``seconds`` with the study's 11 labels (or ``plan``'s).

    Road glances last ~0.6 s (lognormal, 0.4-3 s), off-road glances mostly 0.5-2 s with some up to
    4 s; the next off-road region is nearly always the one seen least so far, so a 60-s drive has
    ~8 s of each (enough for 120 usable frames) and road still the largest share, ~29 %; 4 % of
    glances are uncodable or other.

    Parameters
    ----------
    rng : Generator
    seconds : float
    clear : ndarray of bool, shape (n,), optional
        Frames in light that shows the face (see ``Lighting.clear``); "seen" then counts only
        those, so a bridge or a glare spell does not take one region's share of a short drive.
    fps : float, default 30
        Frame rate of ``clear``.
    plan : GlancePlan, default the paper's
        The coding scheme's regions and labels (:func:`glance_plan`).
    """
    starts, ends, labels = [], [], []
    t = 0.0
    away = plan.away
    time_in = dict.fromkeys(away, 0.0)
    on_road = True
    while t < seconds:
        if on_road:
            label = plan.road
            duration = float(np.clip(rng.lognormal(np.log(0.6), 0.4), 0.4, 3.0))
        elif plan.excluded and rng.random() < 0.04:
            # floor(u * n): for the paper's two labels, u < 0.5 is uncodable, as it always was.
            label = plan.excluded[int(rng.random() * len(plan.excluded))]
            duration = float(rng.uniform(0.4, 1.0))
        else:
            seen = np.array([time_in[r] for r in away])
            least = np.flatnonzero(seen == seen.min())
            pick = rng.choice(least) if rng.random() < 0.95 else rng.integers(len(away))
            region = away[int(pick)]
            duration = float(np.clip(rng.lognormal(np.log(1.5), 0.45), 0.5, 4.0))
            lit = None if clear is None else clear[int(t * fps) : int(min(t + duration, seconds) * fps)]
            time_in[region] += duration * (float(lit.mean()) if lit is not None and lit.size else 1.0)
            label = region
            if region in plan.sub_labels:
                names, weights = zip(*plan.sub_labels[region])
                label = names[rng.choice(len(names), p=np.array(weights))]
        end = min(t + duration, seconds)
        starts.append(round(t, 3))
        ends.append(round(end, 3))
        labels.append(label)
        t = end
        on_road = not on_road
    return Glances(np.array(starts), np.array(ends), tuple(labels))


@dataclass(frozen=True)
class Motion:
    """Per-frame head and eye angles of a drive, degrees; arrays of shape (n,)."""

    head_yaw: np.ndarray
    head_pitch: np.ndarray
    head_roll: np.ndarray
    eye_yaw: np.ndarray
    eye_pitch: np.ndarray
    openness: np.ndarray
    label: np.ndarray


def simulate_motion(
    rng: np.random.Generator,
    glances: Glances,
    strategy: Strategy,
    vehicle: str,
    n: int,
    fps: float,
    squint: np.ndarray | None = None,
    plan: GlancePlan = PAPER_PLAN,
) -> Motion:
    """Head and eye trajectories that follow the glance sequence.

    The gaze reaches each glance's target quickly while the head follows more slowly (its share
    set by the owlness); the eyes make up the difference within their limits. Blinks close the
    lids for 0.1-0.3 s about every 4 s, and so does ``squint`` (shape (n,), bool: frames where the
    driver squints, e.g. into glare); the lids' following of the eyes up and down is the renderer's.
    ``plan`` holds each label's direction in the vehicle (default the paper's labels').
    """
    directions = plan.directions[vehicle]
    t = np.arange(n) / fps
    label = glances.label_at(t)
    # Per-glance targets: gaze direction and the head's share of it.
    gaze_target = np.zeros((n, 2))
    head_target = np.zeros((n, 2))
    for start, end, lab in zip(glances.start_s, glances.end_s, glances.label):
        idx = (t >= start) & (t < end)
        if lab in directions:
            target = np.array(directions[lab], float) + rng.normal(0, strategy.direction_noise, 2)
        else:  # uncodable / other (a label without a region): somewhere unremarkable
            target = rng.uniform([-20, -25], [20, 10])
        alpha = float(np.clip(rng.normal(strategy.owlness, strategy.owlness_noise), 0, 1))
        head = alpha * target
        limit = np.array([strategy.eye_limit_yaw, strategy.eye_limit_pitch]) * 0.9
        head = target - np.clip(target - head, -limit, limit)  # the eyes can only do so much
        gaze_target[idx] = target
        head_target[idx] = head
    # Postural sway: the head wanders a few degrees around where it points (an Ornstein-Uhlenbeck
    # process, ~1.5 s time constant), which hides small head shifts but not an owl's large ones.
    sway = wander(rng, n, fps, np.array([strategy.head_sway_deg, 0.8 * strategy.head_sway_deg, 1.5]), 1.5)
    gaze = _lag(gaze_target, strategy.gaze_time_constant_s, fps)
    head = _lag(head_target, strategy.head_time_constant_s, fps) + sway[:, :2]
    limits = np.array([strategy.eye_limit_yaw, strategy.eye_limit_pitch])
    eye = np.clip(gaze - head, -limits, limits)

    openness = np.ones(n)
    blink_t = 0.0
    while True:
        blink_t += rng.exponential(4.0)
        if blink_t >= t[-1]:
            break
        half = rng.uniform(0.05, 0.15)
        openness = np.minimum(openness, np.clip(np.abs(t - blink_t) / half, 0, 1))
    openness *= strategy.eye_aperture
    if squint is not None:
        openness[squint] *= 0.3
    return Motion(head[:, 0], head[:, 1], sway[:, 2], eye[:, 0], eye[:, 1], openness, label)


def wander(rng: np.random.Generator, n: int, fps: float, sigma: np.ndarray, tau_s: float) -> np.ndarray:
    """A stationary Ornstein-Uhlenbeck process of shape (n, len(sigma)) with standard deviation
    ``sigma`` and time constant ``tau_s``."""
    a = np.exp(-1 / (tau_s * fps))
    noise = rng.normal(0, 1, (n, len(sigma))) * sigma * np.sqrt(1 - a * a)
    out = np.empty_like(noise)
    out[0] = rng.normal(0, 1, len(sigma)) * sigma
    for i in range(1, n):
        out[i] = a * out[i - 1] + noise[i]
    return out


def _lag(target: np.ndarray, tau_s: float, fps: float) -> np.ndarray:
    k = 1 - np.exp(-1 / (tau_s * fps))
    out = np.empty_like(target)
    out[0] = target[0]
    for i in range(1, len(target)):
        out[i] = out[i - 1] + k * (target[i] - out[i - 1])
    return out
