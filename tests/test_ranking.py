"""What to annotate next: the entropy rule and ``gaze-pipeline rank`` over a warehouse."""

import numpy as np
import pandas as pd

from gaze_pipeline.annotations import REGIONS
from gaze_pipeline.cli import main
from gaze_pipeline.ranking import RANK_COLUMNS, frame_entropy, rank_for_annotation
from gaze_pipeline.warehouse.atomic import write_parquet_atomic
from gaze_pipeline.warehouse.partitions import partition_file


def _decisions(proba: np.ndarray, kept: np.ndarray) -> pd.DataFrame:
    table = pd.DataFrame({"frame": np.arange(len(proba)), "kept": kept})
    return table.assign(**{f"proba_{r}": proba[:, i] for i, r in enumerate(REGIONS)})


def test_entropy_is_zero_for_one_voice_and_one_for_even_votes():
    k = len(REGIONS)
    proba = np.vstack([np.eye(k)[0], np.full(k, 1 / k), [0.5, 0.5, 0, 0, 0, 0]])
    np.testing.assert_allclose(frame_entropy(proba), [0.0, 1.0, np.log(2) / np.log(k)])


def test_the_most_uncertain_drive_comes_first_and_an_empty_one_last():
    k = len(REGIONS)
    sure = _decisions(np.tile(np.eye(k)[0], (10, 1)), np.ones(10, bool))
    unsure = _decisions(np.full((10, k), 1 / k), np.zeros(10, bool))
    half = _decisions(np.tile([0.5, 0.5, 0, 0, 0, 0], (10, 1)), np.r_[np.ones(5, bool), np.zeros(5, bool)])
    table = rank_for_annotation({"d1": sure, "d2": half, "d3": unsure, "d4": sure.iloc[:0]})
    assert list(table.columns) == RANK_COLUMNS
    assert list(table.driver) == ["d3", "d2", "d1", "d4"] and list(table["rank"]) == [1, 2, 3, 4]
    assert table.pruned_share.tolist()[:3] == [1.0, 0.5, 0.0] and np.isnan(table.mean_entropy.iloc[3])


def test_cli_rank_orders_the_unannotated_drives(tmp_path, capsys):
    k = len(REGIONS)
    roster = pd.DataFrame({"driver": ["a1", "u1", "u2"], "annotated": [True, False, False]})
    write_parquet_atomic(roster, tmp_path / "driver_roster.parquet")
    rows = {"a1": np.full((4, k), 1 / k), "u1": np.tile(np.eye(k)[1], (4, 1)), "u2": np.full((4, k), 1 / k)}
    for d, proba in rows.items():
        write_parquet_atomic(
            _decisions(proba, np.ones(4, bool)), partition_file(tmp_path, "gaze_decisions", d)
        )
    assert main(["rank", "--warehouse", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    lines = [line.split() for line in out.splitlines()[2:]]
    assert [line[1] for line in lines] == ["u2", "u1"]  # the annotated a1 is not ranked
    assert main(["rank", "--warehouse", str(tmp_path), "--all"]) == 0
    assert "a1" in capsys.readouterr().out


def test_cli_rank_without_a_warehouse_says_what_to_do(tmp_path, capsys):
    assert main(["rank", "--warehouse", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "driver_roster.parquet: no driver roster; materialize" in err


def test_rank_of_nothing_is_empty():
    assert rank_for_annotation({}).empty
