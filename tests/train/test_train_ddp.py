"""Data-parallel training: 2 CPU processes under torchrun agree with each other and with one process."""

import os
import subprocess
import sys
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import load_file

ROOT = Path(__file__).resolve().parents[2]
WORKER = Path(__file__).with_name("ddp_worker.py")


def run(args, out):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, *args, str(WORKER), str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=240
    )
    assert done.returncode == 0, done.stderr[-3000:]


def test_two_process_ddp_agrees_with_itself_and_with_one_process(tmp_path):
    (tmp_path / "ddp").mkdir()
    (tmp_path / "one").mkdir()
    run(["-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"], tmp_path / "ddp")
    run([], tmp_path / "one")
    r0, r1 = load_file(str(tmp_path / "ddp/rank0.safetensors")), load_file(str(tmp_path / "ddp/rank1.safetensors"))
    single = load_file(str(tmp_path / "one/rank0.safetensors"))
    with safe_open(str(tmp_path / "ddp/rank0.safetensors"), "pt") as handle:
        meta = handle.metadata()
    assert (meta["steps"], meta["world"]) == ("4", "2")
    assert float(meta["moved"]) > 1e-3  # training changed the weights
    for name in r0:
        assert torch.equal(r0[name], r1[name]), name  # the ranks hold the same weights
        # and the averaged shard gradients equal the full-batch gradient (up to rounding)
        assert torch.allclose(r0[name], single[name], atol=2e-5, rtol=1e-4), name
    assert (tmp_path / "ddp/checkpoint.pt").is_file()  # rank 0 wrote the checkpoint
