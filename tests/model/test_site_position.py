"""The site position input: each robot's start in the site's frame, as every learned baseline reads it."""

import math

import torch

from pincode.core.stats import NormStats
from pincode.model.geometry import site_position
from pincode.model.history import reads_plan_context
from pincode.model.pincode_model import PINCoDE
from tests.model.synthetic_history import full_model_config

STATS = NormStats(x_mean=10.0, y_mean=5.0, pos_std=8.0, v_std=0.5, omega_std=0.2, phi=math.pi / 2)


def test_the_position_is_read_about_the_train_mean_in_the_sites_frame():
    pose = torch.tensor([[[10.0, 13.0, 0.0], [18.0, 5.0, 1.0]]])  # 8 m north, 8 m east of the mean
    got = site_position(pose, STATS)
    assert torch.allclose(got, torch.tensor([[[1.0, 0.0], [0.0, -1.0]]]), atol=1e-6)  # phi = pi/2: north is +x


def test_a_trained_model_reads_where_the_robot_is_and_a_new_one_does_not():
    torch.manual_seed(0)
    config = full_model_config(6, site_position=True, zero_init_field=True)
    model = PINCoDE(config, STATS).eval()
    assert model.context_features == config.history_features + 2 and not reads_plan_context(model)
    pose = torch.randn(2, 3, 3)
    controls, history = torch.rand(2, 3, 11, 2), torch.randn(2, 3, 6, 5) * 0.1
    shifted = pose.clone()
    shifted[..., 0] += 20.0
    moved_history = history.clone()
    moved_history[..., 0] += 20.0

    def local(m):  # the forecast relative to its start: the same wherever the robot is, unless it reads it
        with torch.no_grad():
            a = m.forecast(pose, controls, 1.0, history)
            b = m.forecast(shifted, controls, 1.0, moved_history)
        return a[..., :2] - pose[:, :, None, :2], b[..., :2] - shifted[:, :, None, :2]

    a, b = local(model)
    assert torch.allclose(a, b, atol=1e-4)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if not name.startswith("autoencoder."):
                p.copy_(torch.randn_like(p) * 0.3)
    a, b = local(model)
    assert (a - b).abs().max() > 1e-3
