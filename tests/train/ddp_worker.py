"""A few DDP steps on synthetic windows; run by ``torchrun`` from test_ddp.py (or alone: one process).

Usage: ``ddp_worker.py OUT_DIR``; each rank writes ``OUT_DIR/rank<r>.safetensors`` with its final weights.
"""

import sys
from pathlib import Path

import torch
from safetensors.torch import save_file

from pincode.core.stats import NormStats
from pincode.model.config import ModelConfig
from pincode.model.losses import LossWeights
from pincode.model.pincode_model import PINCoDE
from pincode.train.config import LoopSettings
from pincode.train.data import TensorSource
from pincode.train.distributed import init_distributed
from pincode.train.loop import train_loop
from pincode.train.objectives import ForecastObjective
from tests.model.synthetic import fleet


def main(out: Path) -> None:
    torch.set_num_threads(1)
    info = init_distributed()
    torch.manual_seed(0)
    stats = NormStats(x_mean=25.0, y_mean=15.0, pos_std=15.0, v_std=0.5, omega_std=0.15)
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=16, ae_layers=3, field_hidden_layers=2), stats)
    objective = ForecastObjective(model, LossWeights())
    initial = {k: v.clone() for k, v in objective.state_dict().items()}
    poses, controls = fleet(16, 3, 6, seed=2)
    result = train_loop(
        objective,
        TensorSource(poses, controls, batch_size=8, seed=1),
        LoopSettings(lr=1e-2, epochs=2, eval_every=100, seed=0),
        checkpoint_path=out / "checkpoint.pt",
        dist_info=info,
    )
    save_file(
        {k: v.contiguous() for k, v in objective.state_dict().items()},
        str(out / f"rank{info.rank}.safetensors"),
        metadata={
            "steps": str(result.steps),
            "world": str(info.world),
            "moved": str(max(float((v - initial[k]).abs().max()) for k, v in objective.state_dict().items())),
        },
    )


if __name__ == "__main__":
    main(Path(sys.argv[1]))
