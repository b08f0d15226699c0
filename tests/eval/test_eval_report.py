"""The report renders: files exist, PNGs open, each table has one row per model."""

from __future__ import annotations

import matplotlib.image as mpimg
import pytest
from eval_fleet import Oracle, synthetic_batches

from pincode.baselines.constant_velocity import ConstantVelocityForecaster
from pincode.baselines.unicycle import UnicycleForecaster
from pincode.eval.evaluate import evaluate_batches
from pincode.report.evaluation_report import write_report


def _rows(md: str) -> list[str]:
    return [line for line in md.splitlines() if line.startswith("| ") and not line.startswith("| ---")][1:]


@pytest.fixture
def batches():
    return synthetic_batches()


def test_report_renders_tables_and_figures(batches, tmp_path):
    models = {
        "pincode_per_robot": Oracle(batches),
        "pincode_no_physics": UnicycleForecaster(),
        "unicycle": UnicycleForecaster(),
        "constant_velocity": ConstantVelocityForecaster(),
    }
    res = evaluate_batches(
        models, batches, (5, 10, 30), dataset_id="synthetic", aliases={"pincode": "pincode_per_robot"}
    )
    written = write_report(res, tmp_path / "report", histogram_horizon_s=30)
    for name in (
        "report.md",
        "table_baselines.md",
        "table_ablation.md",
        "table_curriculum.md",
        "table_moving.md",
        "table_distribution.md",
        "trajectories.png",
        "ade_vs_horizon.png",
        "error_histogram.png",
        "evaluation.json",
    ):
        assert (tmp_path / "report" / name).is_file(), name
    for png in ("trajectories.png", "ade_vs_horizon.png", "error_histogram.png"):
        image = mpimg.imread(written[png])
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    baselines = _rows((tmp_path / "report" / "table_baselines.md").read_text())
    assert len(baselines) == 4 and baselines[0].startswith("| **pincode_per_robot**")
    assert len(_rows((tmp_path / "report" / "table_moving.md").read_text())) == 4
    assert len(_rows((tmp_path / "report" / "table_ablation.md").read_text())) == 2  # no_physics, pincode
    curriculum = _rows((tmp_path / "report" / "table_curriculum.md").read_text())
    assert [r.split(" | ")[0] for r in curriculum] == ["| 5 s", "| 10 s", "| 30 s"]
    report = (tmp_path / "report" / "report.md").read_text()
    assert "![" in report and "synthetic" in report
    assert not list((tmp_path / "report").glob(".tmp-*"))
