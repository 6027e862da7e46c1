"""Agreement between two codings of one drive: per-frame Cohen's kappa, percent agreement, the
confusion matrix, and the share of glance transitions that agree in time.

Both codings are sampled at the video's frames, ``t = frame / fps`` (as the pipeline labels frames).
A frame neither coding covers is left out; a frame only one covers counts as :data:`UNCODED` in
the other, so a glance one coder left out is a disagreement, not a gap. The codes are compared as
written (no scheme needed); mapping both through a label -> region dict compares regions.

A *transition* is the boundary between two consecutive glances of different codes at most
``max_gap_s`` apart (the project's rule for a transition, ``GlanceConfig.max_gap_s``). Two codings'
transitions agree when they go from and to the same codes within :data:`TRANSITION_TOLERANCE_S`.
"""

from dataclasses import dataclass

import numpy as np
import pandas as pd

from gaze_pipeline.annotations import Glances

#: The code of a frame that one coding covers and the other does not.
UNCODED = "(uncoded)"

#: Two transitions agree within this many seconds. A glance's start is where the gaze begins to
#: move (the head lags the eyes: the renderer's head time constant is 0.18 s, its eyes' 0.035 s),
#: so a coder who marks the eyes' arrival and one who marks the head's differ by about a head's time
#: constant: 0.2 s, 6 frames at 30 frames/s. ``benchmarks/agreement_shift.py`` prints the share at
#: other shifts.
TRANSITION_TOLERANCE_S = 0.2


def frame_codes(glances: Glances, n_frames: int, fps: float) -> np.ndarray:
    """The code of every frame ``0 .. n_frames-1`` at ``frame / fps`` (``None`` outside every
    interval), as an object array of shape (n_frames,)."""
    return glances.label_at(np.arange(n_frames) / fps)


def paired_frames(a: np.ndarray, b: np.ndarray, frames: str = "either") -> tuple[np.ndarray, np.ndarray]:
    """The frames at least one coding covers (``frames="either"``) or that ``b`` covers (``"b"``: a
    model, which codes every frame, scored on the frames the human coded), with :data:`UNCODED`
    where only the other does."""
    if frames not in ("either", "b"):
        raise ValueError(f"frames must be 'either' or 'b', got {frames!r}")
    a, b = np.asarray(a, dtype=object), np.asarray(b, dtype=object)
    keep = (b != None) if frames == "b" else (a != None) | (b != None)  # noqa: E711 (element-wise)
    a, b = a[keep].copy(), b[keep].copy()
    a[a == None] = UNCODED  # noqa: E711
    b[b == None] = UNCODED  # noqa: E711
    return a.astype(str), b.astype(str)


def cohen_kappa(a: np.ndarray, b: np.ndarray) -> float:
    """Cohen's kappa of two equal-length code arrays: ``(p_o - p_e) / (1 - p_e)`` with ``p_e`` from
    each coder's own code shares. 1 when both give one and the same code throughout; NaN for no
    frames."""
    a, b = np.asarray(a), np.asarray(b)
    if len(a) != len(b):
        raise ValueError(f"{len(a)} and {len(b)} frames: the two codings must cover the same frames")
    if not len(a):
        return float("nan")
    codes, inverse = np.unique(np.concatenate([a, b]), return_inverse=True)
    ia, ib = inverse[: len(a)], inverse[len(a) :]
    observed = float(np.mean(ia == ib))
    expected = float(np.dot(np.bincount(ia, minlength=len(codes)), np.bincount(ib, minlength=len(codes))))
    expected /= len(a) ** 2
    return 1.0 if expected == 1.0 else (observed - expected) / (1.0 - expected)


def transitions(glances: Glances, max_gap_s: float = 0.5) -> pd.DataFrame:
    """The transitions of a coding: ``time_s`` (midway between one glance's end and the next's
    start), ``from`` and ``to`` codes, for consecutive glances of different codes at most
    ``max_gap_s`` apart."""
    start, end, label = glances.start_s, glances.end_s, np.array(glances.label, dtype=object)
    if len(label) < 2:
        return pd.DataFrame({"time_s": [], "from": [], "to": []})
    step = (label[1:] != label[:-1]) & (start[1:] - end[:-1] <= max_gap_s + 1e-9)
    return pd.DataFrame(
        {
            "time_s": ((end[:-1] + start[1:]) / 2)[step],
            "from": label[:-1][step].astype(str),
            "to": label[1:][step].astype(str),
        }
    )


def matched_transitions(a: pd.DataFrame, b: pd.DataFrame, tolerance_s: float) -> int:
    """How many transitions of ``a`` pair with one of ``b`` of the same codes within ``tolerance_s``,
    each used once (closest pairs first)."""
    pairs = []
    for key, ga in a.groupby(["from", "to"]):
        gb = b[(b["from"] == key[0]) & (b["to"] == key[1])]
        if gb.empty:
            continue
        d = np.abs(ga.time_s.to_numpy()[:, None] - gb.time_s.to_numpy()[None, :])
        i, j = np.nonzero(d <= tolerance_s + 1e-9)
        pairs += [(d[x, y], key, x, y) for x, y in zip(i, j)]
    used_a, used_b, n = set(), set(), 0
    for _, key, x, y in sorted(pairs, key=lambda p: p[0]):
        if (key, x) not in used_a and (key, y) not in used_b:
            used_a.add((key, x))
            used_b.add((key, y))
            n += 1
    return n


@dataclass(frozen=True)
class Agreement:
    """Two codings of one drive compared.

    Attributes
    ----------
    kappa : float
        Per-frame Cohen's kappa over the frames either coding covers.
    percent : float
        Share of those frames with the same code, in percent.
    frames : int
        Frames compared.
    confusion : DataFrame
        Frames per (code of A, code of B): rows A, columns B.
    transitions_a, transitions_b : int
    transitions_matched : int
    tolerance_s : float
    """

    kappa: float
    percent: float
    frames: int
    confusion: pd.DataFrame
    transitions_a: int
    transitions_b: int
    transitions_matched: int
    tolerance_s: float

    @property
    def transition_agreement(self) -> float:
        """Share of transitions that agree, ``2 matched / (n_a + n_b)`` (NaN for none)."""
        total = self.transitions_a + self.transitions_b
        return 2 * self.transitions_matched / total if total else float("nan")


def _mapped(glances: Glances, mapping: dict[str, str] | None) -> Glances:
    """``glances`` with each code mapped (codes the mapping lacks are dropped), adjacent equal codes
    kept as separate intervals."""
    if mapping is None:
        return glances
    keep = [i for i, c in enumerate(glances.label) if c in mapping]
    return Glances(glances.start_s[keep], glances.end_s[keep], tuple(mapping[glances.label[i]] for i in keep))


def _merged(glances: Glances) -> Glances:
    """Adjacent intervals of one code joined (a region spanning two labels is one glance)."""
    start, end, label = [], [], []
    for s, e, c in zip(glances.start_s, glances.end_s, glances.label):
        if label and c == label[-1] and s <= end[-1] + 1e-9:
            end[-1] = e
        else:
            start.append(s)
            end.append(e)
            label.append(c)
    return Glances(np.array(start, np.float64), np.array(end, np.float64), tuple(label))


def compare_codings(
    a: Glances,
    b: Glances,
    fps: float,
    duration_s: float | None = None,
    mapping: dict[str, str] | None = None,
    tolerance_s: float = TRANSITION_TOLERANCE_S,
    max_gap_s: float = 0.5,
    frames: str = "either",
) -> Agreement:
    """Compare two codings of one drive.

    Parameters
    ----------
    a, b : Glances
    fps : float
        Frames per second the codings are sampled at (the video's).
    duration_s : float, optional
        The video's length; default the later end of the two codings.
    mapping : dict, optional
        Code -> region, to compare regions; codes it lacks count as uncoded.
    tolerance_s : float
        Transitions this close agree.
    max_gap_s : float
        Glances at most this far apart make a transition.
    frames : {"either", "b"}
        The frames compared: those either coding covers, or those ``b`` covers (see
        :func:`paired_frames`).
    """
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    a, b = _merged(_mapped(a, mapping)), _merged(_mapped(b, mapping))
    if duration_s is None:
        duration_s = max([0.0, *a.end_s, *b.end_s])
    n = int(np.ceil(duration_s * fps - 1e-9))
    fa, fb = paired_frames(frame_codes(a, n, fps), frame_codes(b, n, fps), frames)
    confusion = pd.crosstab(pd.Series(fa, name="A"), pd.Series(fb, name="B"))
    ta, tb = transitions(a, max_gap_s), transitions(b, max_gap_s)
    return Agreement(
        kappa=cohen_kappa(fa, fb),
        percent=100.0 * float(np.mean(fa == fb)) if len(fa) else float("nan"),
        frames=len(fa),
        confusion=confusion,
        transitions_a=len(ta),
        transitions_b=len(tb),
        transitions_matched=matched_transitions(ta, tb, tolerance_s),
        tolerance_s=tolerance_s,
    )


def shifted_coding(glances: Glances, shift_s: float) -> Glances:
    """A second coder who marks every transition ``shift_s`` later (earlier when negative): each
    glance's start but the first and end but the last move by ``shift_s``; a glance that would
    vanish is dropped. The coding's first start and last end stay."""
    start, end = glances.start_s.copy(), glances.end_s.copy()
    if len(start):
        start[1:] += shift_s
        end[:-1] += shift_s
        start, end = np.maximum(start, glances.start_s[0]), np.minimum(end, glances.end_s[-1])
    keep = end > start + 1e-9
    return Glances(start[keep], end[keep], tuple(c for c, k in zip(glances.label, keep) if k))


#: The columns of :func:`coders_and_model`.
AGREEMENT_COLUMNS = ["a", "b", "compared", "kappa", "percent", "frames", "transition_agreement"]


def coders_and_model(
    first: Glances,
    second: Glances,
    model: Glances,
    fps: float,
    duration_s: float,
    region_of_label: dict[str, str],
    tolerance_s: float = TRANSITION_TOLERANCE_S,
    max_gap_s: float = 0.5,
) -> pd.DataFrame:
    """The two coders of a drive coded twice against each other, and the model against each: the
    model as a third coder, beside the humans' own agreement.

    Parameters
    ----------
    first, second : Glances
        The two coders' codings, in the scheme's labels (``first`` is the one trained on elsewhere and
        scored against).
    model : Glances
        The model's glances of the drive, in regions, from a forest that never saw the drive.
    fps, duration_s : float
        The video's frame rate and length.
    region_of_label : dict of str to str
        The scheme's label -> region; excluded labels count as uncoded.
    tolerance_s, max_gap_s : float
        See :func:`compare_codings`.

    Returns
    -------
    DataFrame
        One row per comparison, :data:`AGREEMENT_COLUMNS`: ``a`` and ``b`` (``coder 1``, ``coder 2``,
        ``model``), ``compared`` (``codes``: the coders' labels; ``regions``), the per-frame
        ``kappa``, ``percent`` agreement, the ``frames`` compared and the ``transition_agreement``.
        The coders are compared on codes and on regions over the frames either covers; the model
        (which codes regions, on every frame) on regions over the frames the coder gave a region, as
        a forest's accuracy counts only annotated frames.
    """
    regions = [_mapped(first, region_of_label), _mapped(second, region_of_label)]
    pairs = [
        ("coder 1", "coder 2", "codes", first, second),
        ("coder 1", "coder 2", "regions", *regions),
        ("model", "coder 1", "regions", model, regions[0]),
        ("model", "coder 2", "regions", model, regions[1]),
    ]
    rows = []
    for a, b, compared, ga, gb in pairs:
        frames = "b" if a == "model" else "either"
        r = compare_codings(ga, gb, fps, duration_s, None, tolerance_s, max_gap_s, frames)
        rows.append([a, b, compared, r.kappa, r.percent, r.frames, r.transition_agreement])
    return pd.DataFrame(rows, columns=AGREEMENT_COLUMNS)
