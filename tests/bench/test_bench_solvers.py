"""The solver benchmark times both backends on the same weights and batch: equal losses, sane rates."""

import time

from pincode.bench.solvers import solver_step_times
from pincode.model.config import ModelConfig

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
