"""The solver benchmark times both backends on the same weights and batch: equal losses, sane rates."""

import time

from click.testing import CliRunner

from pincode.bench.solvers import solver_step_times
from pincode.cli.bench import command
from pincode.model.config import ModelConfig
from tests.flows.tiny import write_profile

TINY = ModelConfig(
    n_robots=2,
    latent_per_robot=4,
    ae_hidden=8,
    ae_layers=2,
    ae_skip=True,
    field_hidden=8,
    field_hidden_layers=1,
    step_s=0.5,
    unicycle_prior=True,
    zero_init_field=False,
)


def test_both_backends_give_the_same_loss_and_rates_within_the_wall_time():
    start = time.perf_counter()
    result = solver_step_times(batch=2, horizon_s=5, repeats=3, config=TINY)
    wall = time.perf_counter() - start
    assert set(result) == {"torchcde", "fixed_rk4"}
    assert abs(result["fixed_rk4"]["loss"] - result["torchcde"]["loss"]) <= 1e-6 * max(1.0, result["torchcde"]["loss"])
    assert result["torchcde"]["speedup"] == 1.0
    for row in result.values():
        assert 0 < row["median_s"] < wall / 3  # at least 3 timed steps of each fit in the call
        assert row["windows_per_s"] == 2 / row["median_s"]


def test_the_cli_times_the_profiles_model_with_both_backends(tmp_path):
    profile = write_profile(tmp_path / "tiny.toml")
    args = ["solvers", "--profile", str(profile), "--batch", "2", "--horizon", "5", "--repeats", "1"]
    result = CliRunner().invoke(command, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert [line.split()[0] for line in lines] == ["torchcde", "fixed_rk4"]
    assert lines[0].endswith("speedup 1.00x") and "windows/s" in lines[1]
