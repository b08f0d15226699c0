"""The history encoder: reads only the past, is wired into the field, and can identify a robot's odometry scale."""

import dataclasses
import math

import pytest
import torch

from pincode.core.errors import ConfigError, DataError
from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.history import HistoryEncoder, history_steps
from pincode.model.pincode_model import PINCoDE

STATS = NormStats(x_mean=0.0, y_mean=0.0, pos_std=5.0, v_std=0.5, omega_std=0.3)
H = 20


def _config(**kw) -> ModelConfig:
    base = dict(
        layout="per_robot",
        latent_per_robot=4,
        ae_hidden=16,
        ae_layers=2,
        ae_skip=True,
        field_hidden=16,
        field_hidden_layers=1,
        unicycle_prior=True,
        field_inputs="latent_controls",
        history_s=H,
        history_hidden=16,
        history_features=4,
        zero_init_field=False,
    )
    base.update(kw)
    return ModelConfig(**base)


def _drive(gain: torch.Tensor, steps: int, heading: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Robots ``(B, R)`` driving straight at 0.6 m/s true speed, logging ``v = true / gain``:
    ``(B, R, steps + 1, 5)`` samples at 1 Hz ending at t = 0."""
    t = torch.arange(steps + 1, dtype=torch.float32) - steps
    d = 0.6 * t
    x = d * torch.cos(heading)[..., None]
    y = d * torch.sin(heading)[..., None]
    th = heading[..., None].expand_as(x)
    v = (0.6 / gain)[..., None].expand_as(x)
    return torch.stack((x, y, th, v, torch.zeros_like(x)), dim=-1), t


def test_steps_see_the_odometry_error_and_mask_missing_samples():
    gain = torch.tensor([[0.8, 1.25]])
    seq, _ = _drive(gain, H, torch.tensor([[0.3, -2.0]]))
    history = seq[:, :, :-1].clone()
    history[0, 1, :5] = float("nan")  # robot 1's log starts late
    feats, valid = history_steps(history, seq[:, :, -1, :3], seq[:, :, -1, 3:], 1.0, STATS.v_std, STATS.omega_std)
    assert feats.shape == (1, 2, H, 7)
    assert valid[0, 0].all() and valid[0, 1].sum() == H - 5 and not valid[0, 1, :5].any()
    # forward motion in the step's own frame equals the true speed whatever the heading; the residual is the error
    assert feats[0, 0, :, 0] * STATS.v_std == pytest.approx(torch.full((H,), 0.6), abs=1e-5)
    assert feats[0, :, -1, 5] * STATS.v_std == pytest.approx(torch.tensor([0.6 - 0.75, 0.6 - 0.48]), abs=1e-5)
    assert torch.isfinite(feats).all() and (feats[0, 1, :5] == 0).all()


def test_forecast_without_history_is_a_new_robot_and_uses_only_the_past():
    torch.manual_seed(0)
    model = PINCoDE(_config(), STATS).eval()
    b, r, t = 2, 3, 31
    pose0 = torch.randn(b, r, 3)
    controls = 0.5 * torch.rand(b, r, t, 2)
    history = torch.randn(b, r, H + 5, 5)
    history[0, 0, :7] = float("nan")
    with torch.no_grad():  # no history given: the same as a history with nothing logged
        blank = torch.full((b, r, H, 5), float("nan"))
        assert torch.equal(model.forecast(pose0, controls, 1.0), model.forecast(pose0, controls, 1.0, history=blank))
    with pytest.raises(DataError, match=f">= {H}"):
        model.forecast(pose0, controls, 1.0, history=history[:, :, : H - 1])
    with torch.no_grad():
        base = model.forecast(pose0, controls, 1.0, history=history)
        # only the last H samples are read: older ones change nothing
        older = history.clone()
        older[:, :, :5] = 123.0
        assert torch.equal(model.forecast(pose0, controls, 1.0, history=older), base)
        # the context depends on t <= 0 only: shifting the future controls leaves it unchanged
        shifted = controls.clone()
        shifted[:, :, 1:] += 0.3
        ctx, _ = model._history_summary(history, pose0, controls, 1.0)
        assert torch.equal(model._history_summary(history, pose0, shifted, 1.0)[0], ctx)
        # and the field does read it
        other = history.clone()
        other[..., 3] += 0.5
        assert not torch.allclose(model.forecast(pose0, controls, 1.0, history=other), base)
        # a robot with no logged history at all still gets a finite forecast
        empty = torch.full_like(history, float("nan"))
        assert torch.isfinite(model.forecast(pose0, controls, 1.0, history=empty)).all()


def test_the_odometry_correction_starts_as_none_and_scales_the_controls():
    torch.manual_seed(0)
    plain = PINCoDE(_config(), STATS).eval()
    corrected = PINCoDE(_config(history_correction=True), STATS).eval()
    missing, unexpected = corrected.load_state_dict(plain.state_dict(), strict=False)
    assert not unexpected and all(k.startswith("history_encoder.correction.") for k in missing)
    pose0, controls = torch.randn(2, 3, 3), 0.5 * torch.rand(2, 3, 11, 2)
    history = torch.randn(2, 3, H, 5)
    with torch.no_grad():
        assert torch.equal(
            corrected.forecast(pose0, controls, 1.0, history=history),
            plain.forecast(pose0, controls, 1.0, history=history),
        )
        last = corrected.history_encoder.correction[-2]  # the zeroed linear layer before the tanh
        last.bias.copy_(torch.tensor([0.2, -0.1, 0.3]))
        summary, fit = corrected._history_summary(history, pose0, controls, 1.0)
        assert fit is None
        out = corrected.history_encoder.correct(summary, fit, controls)
    s_v, s_w, b = (float(torch.tanh(torch.tensor(x))) for x in (0.2, -0.1, 0.3))
    assert torch.allclose(out[..., 0], controls[..., 0] * math.exp(0.5 * s_v))
    assert torch.allclose(out[..., 1], controls[..., 1] * math.exp(0.5 * s_w) + 0.5 * STATS.omega_std * b)


def test_history_is_per_robot_only_and_off_by_default():
    assert ModelConfig().history_s == 0 and not ModelConfig().uses_history
    assert PINCoDE(dataclasses.replace(_config(), history_s=0), STATS).history_encoder is None
    with pytest.raises(ConfigError, match="only the per_robot layout"):
        ModelConfig(layout="joint", history_s=30)


def test_encoder_identifies_each_robots_speed_scale():
    torch.manual_seed(0)
    encoder = HistoryEncoder(H, 32, 8, STATS.v_std, STATS.omega_std)
    head = torch.nn.Linear(8, 1)
    opt = torch.optim.Adam([*encoder.parameters(), *head.parameters()], lr=3e-3)

    def sample(n):
        gain = 0.7 + 0.6 * torch.rand(n, 4)
        seq, _ = _drive(gain, H, 2 * math.pi * torch.rand(n, 4))
        seq = seq + 0.01 * torch.randn_like(seq)
        return seq, gain

    for _ in range(300):
        seq, gain = sample(64)
        pred = head(encoder(seq[:, :, :-1], seq[:, :, -1, :3], seq[:, :, -1, 3:], 1.0)).squeeze(-1)
        loss = ((pred - gain) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    seq, gain = sample(256)
    with torch.no_grad():
        pred = head(encoder(seq[:, :, :-1], seq[:, :, -1, :3], seq[:, :, -1, 3:], 1.0)).squeeze(-1)
    r2 = 1 - ((pred - gain) ** 2).mean() / gain.var()
    assert r2 > 0.9, f"the encoder explains only {float(r2):.2f} of the robots' speed-scale variance"


def test_online_calibration_recovers_a_robots_odometry_error_and_falls_back_to_the_prior():
    from pincode.core.unicycle import integrate_unicycle
    from pincode.model.online_calibration import fit_recent

    torch.manual_seed(1)
    steps = 8000  # long enough that the ridge prior (PRIOR_STEPS) barely pulls
    true = torch.stack(
        (0.5 + 0.3 * torch.sin(torch.arange(steps + 1) / 17.0), 0.4 * torch.sin(torch.arange(steps + 1) / 9.0)), -1
    )[None, None]  # (1, 1, T, 2)
    poses = integrate_unicycle(torch.zeros(1, 1, 3), true, 1.0)
    a, b, c = 0.9, 1.1, 0.02  # the robot moves a * v_logged and turns b * omega_logged + c
    logged = torch.stack((true[..., 0] / a, (true[..., 1] - c) / b), -1)
    seq = torch.cat((poses, logged), -1).double()
    fit, moving = fit_recent(seq, torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64), 1.0)
    assert int(moving) == steps
    assert fit[0, 0].tolist() == pytest.approx([a, b, c], abs=0.01)
    # no history at all: the prior itself
    empty = torch.full_like(seq, float("nan"))
    prior = torch.tensor([0.95, 1.05, 0.01], dtype=torch.float64)
    fit, moving = fit_recent(empty, prior, 1.0)
    assert int(moving) == 0 and fit[0, 0].tolist() == pytest.approx(prior.tolist())
    # a localisation jump in the log is gated out, not fitted
    jumped = seq.clone()
    jumped[0, 0, 4000:, 0] += 5.0
    assert fit_recent(jumped, torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64), 1.0)[0][0, 0, 0] == pytest.approx(
        a, abs=0.01
    )


@pytest.mark.parametrize("chunk_rows", [16384, 150], ids=["one_chunk", "chunks_of_5_robots"])
def test_pooling_before_the_last_layer_is_the_per_step_mean_with_its_gradients(monkeypatch, chunk_rows):
    """Pass: :func:`pooled_mean` (hidden activations pooled in chunks of robots, the last layer run once
    per robot) gives the per-step reference's mean, count and parameter gradients within 1e-5, robots
    with no logged step (mean 0) and partly logged ones included, in one chunk and in 3 (5, 5, 2 robots)."""
    from pincode.bench.training_before import per_step_mean
    from pincode.model import pooled_silu
    from pincode.model.history import STEP_FEATURES, pooled_mean
    from pincode.model.mlp import mlp

    monkeypatch.setattr(pooled_silu, "CHUNK_ROWS", chunk_rows)
    assert pooled_silu._chunks(12, 30) == ([(0, 12)] if chunk_rows > 360 else [(0, 5), (5, 10), (10, 12)])

    torch.manual_seed(3)
    step = mlp(STEP_FEATURES, 16, 16, 2)
    feats = torch.randn(3, 4, 30, STEP_FEATURES)
    weight = (torch.rand(3, 4, 30) > 0.3).float()
    weight[0, 1] = 0.0  # a robot with no logged step
    weight[2, 3, 1:] = 0.0  # one logged step
    results = []
    for pool in (pooled_mean, per_step_mean):
        step.zero_grad()
        mean, count = pool(step, feats, weight)
        (mean * torch.linspace(-1, 1, 16)).square().sum().backward()
        results.append((mean.detach(), count, [p.grad.clone() for p in step.parameters()]))
    (mean, count, grads), (ref_mean, ref_count, ref_grads) = results
    assert mean.shape == (3, 4, 16) and torch.equal(count, ref_count)
    assert torch.equal(mean[0, 1], torch.zeros(16))
    assert torch.allclose(mean, ref_mean, atol=1e-5)
    for g, ref in zip(grads, ref_grads):
        assert torch.allclose(g, ref, atol=1e-5, rtol=1e-5)


def test_the_models_loss_and_gradients_do_not_depend_on_how_the_history_is_pooled():
    """Pass: a history model's training loss and every parameter's gradient agree within 1e-5 between the
    pooled encoder and the per-step reference (the bench's *before*), on a partly logged history."""
    from pincode.bench.training_before import use_per_step_history
    from pincode.model.losses import weights_of
    from pincode.train.objectives import ForecastObjective

    config = _config(history_correction=True, history_calibration=True)
    torch.manual_seed(0)
    b, r, t = 3, 2, 11
    gain = torch.tensor([[1.1, 0.9], [1.0, 1.2], [0.8, 1.0]])
    past, _ = _drive(gain, H, torch.zeros(b, r))
    history = past[:, :, :-1].clone()
    history[0, 1, :7] = float("nan")  # not logged
    future, _ = _drive(gain, t - 1, torch.zeros(b, r))
    poses = future[..., :3] - future[:, :, :1, :3] + past[:, :, -1:, :3]  # the window starts where the past ends
    controls = torch.stack((torch.full((b, r, t), 0.6), torch.zeros(b, r, t)), dim=-1)
    results = []
    for per_step in (False, True):
        torch.manual_seed(1)
        model = PINCoDE(config, STATS)
        if per_step:
            use_per_step_history(model)
        loss = ForecastObjective(model, weights_of(config))(poses, controls, 1.0, history)["loss"]
        loss.backward()
        results.append((loss.detach(), {n: p.grad for n, p in model.named_parameters() if p.grad is not None}))
    (loss, grads), (ref_loss, ref_grads) = results
    assert torch.allclose(loss, ref_loss, rtol=1e-5) and grads.keys() == ref_grads.keys()
    assert any(n.startswith("history_encoder.step") for n in grads)
    for name, grad in grads.items():
        assert torch.allclose(grad, ref_grads[name], atol=1e-5, rtol=1e-5), name


@pytest.mark.parametrize("calibrate_controls", [True, False])
def test_calibrate_controls_decides_whether_the_online_fit_reaches_the_control_path(monkeypatch, calibrate_controls):
    """Pass: with ``calibrate_controls`` the controls the control path integrates are the given ones scaled by
    the robot's online fit (a robot whose odometry under-reads by 0.8 gets ``v / 0.8``-ish, not ``v``);
    without it (the known stage's reading of plan references) they reach the path exactly as given, while
    the fit still enters the history summary, so both models have the same weights and widths."""
    import pincode.model.pincode_model as pincode_model
    from pincode.model.online_calibration import fit_recent

    config = _config(history_calibration=True, history_correction=False, calibrate_controls=calibrate_controls)
    torch.manual_seed(0)
    model = PINCoDE(config, STATS).eval()
    reference = PINCoDE(_config(history_calibration=True, history_correction=False), STATS)
    assert model.state_dict().keys() == reference.state_dict().keys()
    gain = torch.tensor([[0.8, 1.25]])
    past, _ = _drive(gain, H, torch.zeros(1, 2))
    history, pose0 = past[:, :, :-1], past[:, :, -1, :3]
    controls = torch.tensor([0.6, 0.05]).expand(1, 2, 7, 2).clone()
    seen = []

    def spy(c, *args, **kwargs):
        seen.append(c.detach().clone())
        return control_path(c, *args, **kwargs)

    control_path = pincode_model.control_path
    monkeypatch.setattr(pincode_model, "control_path", spy)
    with torch.no_grad():
        model.forecast(pose0, controls, 1.0, history=history)
    (integrated,) = seen
    seq = torch.cat((history, torch.cat((pose0, controls[:, :, 0]), -1).unsqueeze(2)), 2)
    fit, _ = fit_recent(seq, model.history_encoder.prior, 1.0)
    assert not torch.allclose(fit[..., 0], torch.ones(1, 2), atol=1e-3)  # the fit sees each robot's error
    if calibrate_controls:
        assert torch.allclose(integrated[..., 0], controls[..., 0] * fit[..., 0:1], atol=1e-5)
        assert torch.allclose(integrated[..., 1], controls[..., 1] * fit[..., 1:2] + fit[..., 2:3], atol=1e-5)
    else:
        assert torch.equal(integrated, controls)
