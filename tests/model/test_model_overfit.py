"""Minimum functionality: the model can learn (overfits a handful of windows: 80 steps take the position MSE from ~35
m^2 to ~0.13)."""

import torch

from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.losses import LossWeights
from pincode.model.pincode_model import PINCoDE
from pincode.train.config import LoopSettings
from pincode.train.data import TensorSource
from pincode.train.loop import train_loop
from pincode.train.objectives import ForecastObjective
from tests.model.synthetic import fleet


def test_overfitting_four_windows_drives_the_loss_near_zero():
    torch.manual_seed(0)
    poses, controls = fleet(4, 2, 10, seed=3)
    stats = NormStats(x_mean=25.0, y_mean=15.0, pos_std=15.0, v_std=0.5, omega_std=0.15)
    model = PINCoDE(
        ModelConfig(
            latent_per_robot=4,
            ae_hidden=32,
            field_hidden=32,
            ae_layers=3,
            field_hidden_layers=2,
            zero_init_field=True,
            time_scale_s=10.0,
        ),
        stats,
    )
    objective = ForecastObjective(model, LossWeights(1.0, 0.0, 0.0))
    with torch.no_grad():
        start = objective(poses, controls, 1.0)["pred"].item()
    result = train_loop(
        objective,
        TensorSource(poses, controls, batch_size=4),
        LoopSettings(lr=2e-2, lr_min=2e-3, epochs=80, clip_norm=10.0, eval_every=1000),
    )
    end = result.last_losses["pred"]
    assert end < 0.01 * start, (start, end)
    assert end < 0.3  # m^2, from ~35 m^2 untrained
