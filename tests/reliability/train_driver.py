"""Training runs for the kill -9 tests: one process imports torch once, then forks each run.

``python train_driver.py OUT`` runs, each in a forked child, and records in ``OUT``:

- ``full``: an uninterrupted run (weights ``full.safetensors``);
- ``mid``: a run that SIGKILLs itself right after optimizer step 5 (mid-epoch 1), then ``mid-resume``;
- ``ckpt``: a run SIGKILLed inside its second checkpoint write (``PINCODE_FAULT``), then ``ckpt-resume``.

Each run appends the optimizer steps it logged to ``<run>.steps`` (fsynced per step, so a kill
loses none) and the driver prints one JSON line ``{run: exit status}``. The model, data and loop
settings follow ``tests/train/test_train_loop.py`` (9 steps, a checkpoint every 2), smaller model.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path


def _run(out: Path, name: str, checkpoint: str, resume: bool, kill_at_step: int | None, fault: str | None) -> None:
    import torch
    from safetensors.torch import save_file

    from pincode.core.stats import NormStats
    from pincode.model.config import ModelConfig
    from pincode.model.losses import LossWeights
    from pincode.model.pincode_model import PINCoDE
    from pincode.train.config import LoopSettings
    from pincode.train.data import TensorSource
    from pincode.train.logger import MemoryLogger
    from pincode.train.loop import train_loop
    from pincode.train.objectives import ForecastObjective
    from tests.model.synthetic import fleet

    torch.set_num_threads(1)
    if fault:
        os.environ["PINCODE_FAULT"] = fault
    torch.manual_seed(123 if resume else 0)  # a resumed run must get everything from the checkpoint
    stats = NormStats(x_mean=25.0, y_mean=15.0, pos_std=15.0, v_std=0.5, omega_std=0.15)
    model = PINCoDE(ModelConfig(ae_hidden=8, field_hidden=8, ae_layers=2, field_hidden_layers=1), stats)
    objective = ForecastObjective(model, LossWeights())
    poses, controls = fleet(12, 3, 8, seed=1)
    source = TensorSource(poses, controls, batch_size=4, seed=7)
    steps_file = open(out / f"{name}.steps", "a", encoding="utf-8")

    class StepLog(MemoryLogger):
        def log_metrics(self, metrics, step):
            super().log_metrics(metrics, step)
            if "loss" in metrics:
                steps_file.write(f"{step}\n")
                steps_file.flush()
                os.fsync(steps_file.fileno())
                if step == kill_at_step:
                    os.kill(os.getpid(), signal.SIGKILL)

    settings = LoopSettings(lr=3e-3, lr_min=1e-4, epochs=3, eval_every=2, seed=5)
    train_loop(
        objective, source, settings, checkpoint_path=out / checkpoint, logger=StepLog(), log_every=1, resume=resume
    )
    save_file({k: v.contiguous() for k, v in objective.state_dict().items()}, str(out / f"{name}.safetensors"))


def _fork(*args) -> int:
    pid = os.fork()
    if pid == 0:
        code = 0
        try:
            _run(*args)
        except BaseException:  # noqa: BLE001 - reported as exit 1 with the traceback on stderr
            import traceback

            traceback.print_exc()
            code = 1
        os._exit(code)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def main() -> None:
    out = Path(sys.argv[1])
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root, for tests.model
    import safetensors.torch  # noqa: F401
    import torch  # imported once in the parent; children fork from here

    import pincode.model.pincode_model  # noqa: F401
    import pincode.train.loop  # noqa: F401
    import tests.model.synthetic  # noqa: F401

    torch.set_num_threads(1)

    status = {
        "full": _fork(out, "full", "full.pt", False, None, None),
        "mid": _fork(out, "mid", "mid.pt", False, 5, None),
        "mid-resume": _fork(out, "mid-resume", "mid.pt", True, None, None),
        "ckpt": _fork(out, "ckpt", "ckpt.pt", False, None, "train.checkpoint.write@2:kill"),
        "ckpt-resume": _fork(out, "ckpt-resume", "ckpt.pt", True, None, None),
    }
    print(json.dumps(status), flush=True)


if __name__ == "__main__":
    main()
