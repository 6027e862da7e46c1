"""Inter-coder agreement: per-frame kappa as scikit-learn computes it, transitions within the
tolerance, and ``gaze-pipeline agree`` on two files or two tiers of one .eaf."""

from pathlib import Path

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score

from gaze_pipeline.agreement import (
    UNCODED,
    coders_and_model,
    cohen_kappa,
    compare_codings,
    frame_codes,
    paired_frames,
    shifted_coding,
    transitions,
)
from gaze_pipeline.annotation_files.boris import write_boris_project
from gaze_pipeline.annotation_files.elan import write_eaf
from gaze_pipeline.annotations import DEFAULT_REGION_OF_LABEL, Glances
from gaze_pipeline.cli import main
from gaze_pipeline.synth import glance_sequence

from .test_annotation_files import eaf_text

FPS = 30.0


def _coding(seed: int, seconds: float = 60.0) -> Glances:
    return glance_sequence(np.random.default_rng(seed), seconds)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("shift_s", [0.0, 0.1, 0.4, 1.5])
def test_kappa_is_scikit_learns_on_the_same_frames(seed, shift_s):
    a = _coding(seed)
    b = shifted_coding(_coding(seed), shift_s)
    b = Glances(b.start_s[2:], b.end_s[2:], b.label[2:])  # B leaves the first glances out: uncoded frames
    n = int(np.ceil(a.end_s[-1] * FPS))
    fa, fb = paired_frames(frame_codes(a, n, FPS), frame_codes(b, n, FPS))
    assert UNCODED in set(fb)
    assert cohen_kappa(fa, fb) == pytest.approx(cohen_kappa_score(fa, fb), abs=1e-12)
    result = compare_codings(a, b, FPS)
    assert result.kappa == pytest.approx(cohen_kappa_score(fa, fb), abs=1e-12)
    assert result.percent == pytest.approx(100 * np.mean(fa == fb))
    assert int(result.confusion.to_numpy().sum()) == result.frames == len(fa)


def test_identical_codings_agree_fully_and_kappa_falls_with_the_shift():
    a = _coding(3)
    same = compare_codings(a, a, FPS)
    assert same.kappa == 1.0 and same.percent == 100.0
    assert same.transitions_matched == same.transitions_a == len(transitions(a)) > 50
    kappas = [compare_codings(a, shifted_coding(a, s), FPS).kappa for s in (0.0, 0.1, 0.2, 0.4)]
    assert kappas[0] == 1.0 and all(x > y for x, y in zip(kappas, kappas[1:])), kappas
    # Transitions moved by less than the tolerance all agree; moved by more, none does.
    assert compare_codings(a, shifted_coding(a, 0.15), FPS).transition_agreement > 0.95
    assert compare_codings(a, shifted_coding(a, 0.3), FPS).transition_agreement == 0.0
    # Regions: left and left_blindspot are one region, so a coder who confuses them agrees there.
    relabelled = Glances(a.start_s, a.end_s, tuple("left" if c == "left_blindspot" else c for c in a.label))
    assert "left_blindspot" in a.label
    assert compare_codings(a, relabelled, FPS).kappa < 1.0
    assert compare_codings(a, relabelled, FPS, mapping=DEFAULT_REGION_OF_LABEL).kappa == 1.0


def test_coders_and_model_compares_the_model_on_regions_beside_the_coders():
    first = _coding(5, 30.0)
    second = shifted_coding(first, 0.1)
    # The model codes regions: coder 1's glances in regions (none in an excluded label), 0.3 s late.
    kept = [i for i, c in enumerate(first.label) if c in DEFAULT_REGION_OF_LABEL]
    in_regions = tuple(DEFAULT_REGION_OF_LABEL[first.label[i]] for i in kept)
    model = shifted_coding(Glances(first.start_s[kept], first.end_s[kept], in_regions), 0.3)
    duration = float(first.end_s[-1])
    table = coders_and_model(first, second, model, FPS, duration, DEFAULT_REGION_OF_LABEL)
    assert list(zip(table.a, table.b, table.compared)) == [
        ("coder 1", "coder 2", "codes"), ("coder 1", "coder 2", "regions"),
        ("model", "coder 1", "regions"), ("model", "coder 2", "regions"),
    ]  # fmt: skip
    kappa = table.kappa.to_numpy()
    n = int(np.ceil(duration * FPS))
    codes = [frame_codes(g, n, FPS) for g in (first, second)]
    assert kappa[0] == pytest.approx(cohen_kappa_score(*paired_frames(*codes)), abs=1e-12)
    regions = [np.array([DEFAULT_REGION_OF_LABEL.get(c) for c in f], dtype=object) for f in codes]
    model_frames = frame_codes(model, n, FPS)
    # The model on the frames coder 1 gave a region: not charged for those it coded excluded.
    scored = paired_frames(model_frames, regions[0], frames="b")
    assert len(scored[0]) == table.frames[2] < table.frames[1]
    assert kappa[2] == pytest.approx(cohen_kappa_score(*scored), abs=1e-12)
    # The model is 0.3 s late on coder 1, 0.2 s on coder 2, whose own lag is 0.1 s.
    assert kappa[2] < kappa[3] < kappa[1], kappa


def test_cli_agree_two_tiers_of_one_eaf(tmp_path, capsys):
    path = tmp_path / "coders.eaf"
    coder_1 = [(0, 1000, "road"), (1000, 1500, "left"), (1500, 3000, "road")]
    coder_2 = [(0, 1100, "road"), (1100, 1500, "left"), (1500, 3000, "road")]
    path.write_text(eaf_text({"Coder 1": coder_1, "Coder 2": coder_2}))
    assert main(["agree", str(path), "--tier-a", "Coder 1", "--tier-b", "Coder 2", "--fps", "10"]) == 0
    out = capsys.readouterr().out
    # 30 frames at 10 frames/s: frame 10 is left for coder 1 and road for coder 2, the other 29 agree.
    fa = np.array(["road"] * 10 + ["left"] * 5 + ["road"] * 15)
    fb = fa.copy()
    fb[10] = "road"
    assert f"kappa {cohen_kappa_score(fa, fb):.4f}\n" in out
    assert "percent agreement 96.7%" in out
    assert "transitions agreeing within 0.2 s: 100.0% (2 matched; 2 in A, 2 in B)" in out


def test_cli_agree_across_formats(tmp_path, capsys):
    a = _coding(4, 20.0)
    write_eaf(tmp_path / "a.eaf", {"coder": a})
    write_boris_project(tmp_path / "b.boris", {"coder": shifted_coding(a, 0.1)})
    assert (
        main(["agree", str(tmp_path / "a.eaf"), str(tmp_path / "b.boris"), "--fps", "30", "--regions"]) == 0
    )
    out = capsys.readouterr().out
    expected = compare_codings(a, shifted_coding(a, 0.1), FPS, mapping=DEFAULT_REGION_OF_LABEL)
    assert f"kappa {expected.kappa:.4f}\n" in out and "(regions of scheme 'owl-and-lizard';" in out


def test_cli_agree_regions_are_the_projects_scheme(tmp_path, capsys, monkeypatch):
    # The paper puts the passenger in its right region; the 7-zone scheme gives it a zone of its own.
    path = tmp_path / "coders.eaf"
    coder_1 = [(0, 1000, "Forward"), (1000, 2000, "Right Mirror"), (2000, 3000, "Forward")]
    coder_2 = [(0, 1000, "Forward"), (1000, 2000, "Passenger"), (2000, 3000, "Forward")]
    path.write_text(eaf_text({"Coder 1": coder_1, "Coder 2": coder_2}))
    argv = ["agree", str(path), "--tier-a", "Coder 1", "--tier-b", "Coder 2", "--fps", "10", "--regions"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "(regions of scheme 'owl-and-lizard';" in out and "kappa 1.0000\n" in out
    monkeypatch.setenv("GAZE_SCHEME", str(Path(__file__).parents[1] / "gaze_pipeline/schemes/vtti7.toml"))
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "(regions of scheme 'vtti-7';" in out and "percent agreement 66.7%" in out, out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--fps", "30"], "one file given: compare two of its tiers with --tier-a NAME --tier-b NAME"),
        (["--tier-a", "Coder 1", "--tier-b", "Coder 2"], "give the video (--video PATH) or its frame rate"),
        (["--tier-a", "Coder 1", "--tier-b", "Coder 3", "--fps", "30"], "no tier 'Coder 3'; its tiers are"),
    ],
)
def test_cli_agree_refuses_with_one_line(argv, message, tmp_path, capsys):
    path = tmp_path / "coders.eaf"
    path.write_text(eaf_text({"Coder 1": [(0, 1000, "road")], "Coder 2": [(0, 1000, "road")]}))
    assert main(["agree", str(path), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err, err


def test_a_reader_that_goes_away_ends_agree_quietly(tmp_path):
    # gaze-pipeline agree ... | head: no traceback, no "check that the path exists" about stdout.
    import subprocess
    import sys

    path = tmp_path / "coders.eaf"
    path.write_text(eaf_text({"Coder 1": [(0, 1000, "road")], "Coder 2": [(0, 900, "road")]}))
    argv = [sys.executable, "-m", "gaze_pipeline.cli", "agree", str(path), "--tier-a", "Coder 1"]
    proc = subprocess.Popen(
        [*argv, "--tier-b", "Coder 2", "--fps", "30"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # before it writes: every write finds no reader
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141 and err == "", err
