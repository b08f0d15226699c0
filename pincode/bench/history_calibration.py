"""How much of the unicycle's error a robot's own recent past removes: the online calibration alone.

``python -m pincode.bench.history_calibration --dataset DS [--split val] [--stride 24]
[--history 60,300,600] [--prior 20,100,400]`` prints ADE@5 s and ADE@60 s of the unicycle on the
raw controls, on the fleet calibration of the train days, and on each robot's calibration fitted on
its last ``Hh`` seconds (:func:`pincode.model.online_calibration.fit_recent`, a ridge toward the
fleet fit whose strength is ``--prior``), for every ``Hh`` and prior strength. The dataset must be
built with ``[dataset] history_s`` at least the longest ``Hh``. This is the measurement behind
``PRIOR_STEPS`` and the demo's ``history_s`` (docs/training.md).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def _ade(pred: torch.Tensor, truth: torch.Tensor, horizon_s: int) -> float:
    err = torch.linalg.vector_norm(pred[..., 1 : horizon_s + 1, :2] - truth[..., 1 : horizon_s + 1, :2], dim=-1)
    return float(err.mean())


def sweep(
    dataset_path: str,
    split: str = "val",
    stride: int = 24,
    histories: tuple[int, ...] = (60, 300, 600),
    priors: tuple[float, ...] = (20.0, 100.0, 400.0),
) -> list[dict]:
    """Rows ``{"case", "history_s", "prior_steps", "ade5_m", "ade60_m"}`` (see the module docstring)."""
    from pincode.core.unicycle import integrate_unicycle
    from pincode.data.calibration import load_or_fit_calibration
    from pincode.data.loader import open_dataset
    from pincode.model.online_calibration import fit_recent

    ds = open_dataset(dataset_path)
    longest = max(histories)
    batch = ds.take(split, np.arange(0, ds.n_windows(split), stride), 60, history_s=longest)
    fleet = torch.tensor(load_or_fit_calibration(ds).fleet.as_tuple(), dtype=torch.float64)

    def scored(case: str, scale_v, scale_w, bias, **extra) -> dict:
        v = batch.controls[..., 0].double() * scale_v
        w = batch.controls[..., 1].double() * scale_w + bias
        pred = integrate_unicycle(batch.initial_pose.double(), torch.stack((v, w), -1), 1.0)
        return {
            "case": case,
            **extra,
            "ade5_m": _ade(pred, batch.poses.double(), 5),
            "ade60_m": _ade(pred, batch.poses.double(), 60),
        }

    rows = [scored("unicycle", 1.0, 1.0, 0.0), scored("fleet calibration", *fleet.tolist())]
    now = torch.cat((batch.initial_pose, batch.controls[:, :, 0]), -1).unsqueeze(2)
    history = batch.history
    assert history is not None  # taken with history_s=longest
    for hh in histories:
        seq = torch.cat((history[:, :, longest - hh :], now), dim=2).double()
        for prior in priors:
            fit, _ = fit_recent(seq, fleet, 1.0, prior)
            rows.append(
                scored(
                    "online calibration", fit[..., 0:1], fit[..., 1:2], fit[..., 2:3], history_s=hh, prior_steps=prior
                )
            )
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m pincode.bench.history_calibration", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--split", default="val")
    parser.add_argument("--stride", type=int, default=24)
    parser.add_argument("--history", default="60,300,600", help="history lengths [s], comma-separated")
    parser.add_argument("--prior", default="20,100,400", help="prior strengths PRIOR_STEPS, comma-separated")
    args = parser.parse_args(argv)
    rows = sweep(
        args.dataset,
        args.split,
        args.stride,
        tuple(int(x) for x in args.history.split(",")),
        tuple(float(x) for x in args.prior.split(",")),
    )
    print(f"{'case':<22}{'history s':>10}{'prior':>8}{'ADE@5 s':>10}{'ADE@60 s':>10}")
    for r in rows:
        print(
            f"{r['case']:<22}{r.get('history_s', '-')!s:>10}{r.get('prior_steps', '-')!s:>8}"
            f"{r['ade5_m']:>10.4f}{r['ade60_m']:>10.4f}"
        )


if __name__ == "__main__":
    main()
