import numpy as np
import pytest

from gaze_pipeline.annotations import GlanceError, read_glances
from gaze_pipeline.cli import main
from gaze_pipeline.vision.video import VideoError, read_frames

from .conftest import write_video


def test_frames_stream_with_index_and_timestamp(tmp_path, astronaut_frames):
    video = write_video(tmp_path / "v.avi", astronaut_frames, fps=25, fourcc="MJPG")
    frames = list(read_frames(video))
    assert [f.index for f in frames] == list(range(len(astronaut_frames)))
    assert frames[5].timestamp_s == pytest.approx(5 / 25)
    assert frames[0].image.ndim == 2 and frames[0].image.shape == (600, 800)


def test_corrupt_video_names_the_file(tmp_path):
    bad = tmp_path / "corrupt.mp4"
    bad.write_bytes(np.random.default_rng(0).bytes(50_000))
    with pytest.raises(VideoError, match="corrupt.mp4"):
        list(read_frames(bad))


def test_missing_video(tmp_path):
    with pytest.raises(VideoError, match="no such video"):
        list(read_frames(tmp_path / "nope.mp4"))


def test_truncated_video_names_the_frame(tmp_path, astronaut_frames):
    video = write_video(tmp_path / "cut.avi", astronaut_frames * 3, fourcc="MJPG")
    data = video.read_bytes()
    video.write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError, match=r"cut\.avi: decoding stopped at frame \d+ of 36"):
        list(read_frames(video))


def test_cli_extract_reports_bad_video(tmp_path, capsys):
    bad = tmp_path / "corrupt.mp4"
    bad.write_bytes(b"\x00" * 1000)
    assert main(["extract", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "corrupt.mp4" in err and "error" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "body,match",
    [
        ("start_s,end_s,label\n0,1,road\n1,2,sky\n", r":3: unknown label 'sky'"),
        ("start_s,end_s,label\n0,1,road\n0.5,2,left\n", r":3: interval starts at 0.5"),
        ("start_s,end_s,label\n2,1,road\n", r":2: interval \[2.0, 1.0\)"),
        ("start,end,label\n", r":1: header"),
    ],
)
def test_bad_glances_name_file_and_line(tmp_path, body, match):
    path = tmp_path / "glances.csv"
    path.write_text(body)
    with pytest.raises(GlanceError, match=match):
        read_glances(path)


def test_glance_labels_by_timestamp(tmp_path):
    path = tmp_path / "glances.csv"
    path.write_text("start_s,end_s,label\n0,1,road\n1.5,2,passenger\n")
    labels = read_glances(path).label_at(np.array([0.0, 0.99, 1.2, 1.5, 2.0]))
    assert list(labels) == ["road", "road", None, "passenger", None]
