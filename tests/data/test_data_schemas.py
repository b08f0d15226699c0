"""Data contract of the window index: the good frame passes, each broken rule is rejected."""

import pandas as pd
import pandera.errors
import pytest

from pincode.schemas.window_index import validate_window_index


def good():
    return pd.DataFrame(
        {
            "window_id": pd.Series([0, 1, 2], dtype="int64"),
            "split": pd.Series(["train", "train", "val"], dtype=str),
            "start_ts": pd.to_datetime([1_736_121_600, 1_736_121_610, 1_736_208_000], unit="s", utc=True).as_unit("us"),
            "robot_ids": [["a", "b"], ["b", "a"], ["a", "c"]],
            "distance_m": [[5.0, 1.0], [4.0, 4.0], [0.5, 0.0]],
            "segment_ids": [[1, 2], [2, 1], [3, 4]],
        }
    )


def broken(column, values):
    df = good()
    df[column] = values
    return df


@pytest.mark.parametrize(
    "df",
    [
        broken("window_id", pd.Series([0, 2, 1], dtype="int64")),  # not dense / ordered
        broken("split", pd.Series(["train", "val", "train"], dtype=str)),  # splits interleaved
        broken("split", pd.Series(["train", "train", "holdout"], dtype=str)),  # unknown split
        broken(
            "start_ts", pd.to_datetime([1_736_121_600, 1_736_121_615, 1_736_208_000], unit="s", utc=True).as_unit("us")
        ),
        broken("robot_ids", [["a", "a"], ["b", "a"], ["a", "c"]]),  # robot twice
        broken("robot_ids", [["a", "b", "c"], ["b", "a", "c"], ["a", "c", "b"]]),  # N = 3, not 2
        broken("distance_m", [[1.0, 5.0], [4.0, 4.0], [0.5, 0.0]]),  # not ranked
        broken("distance_m", [[float("nan"), 1.0], [4.0, 4.0], [0.5, 0.0]]),  # NaN
        broken("segment_ids", [[1], [2, 1], [3, 4]]),  # ragged
    ],
    ids=["ids", "split-order", "split-name", "slide", "dup-robot", "n", "rank", "nan", "ragged"],
)
def test_window_index_rejects_each_broken_rule(df):
    validate_window_index(good(), top_n=2, slide_s=10)
    with pytest.raises(pandera.errors.SchemaErrors):
        validate_window_index(df, top_n=2, slide_s=10)


def test_extra_column_is_rejected():
    df = good()
    df["extra"] = 1
    with pytest.raises(pandera.errors.SchemaErrors):
        validate_window_index(df, top_n=2, slide_s=10)
