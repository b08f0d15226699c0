"""Read a built dataset: memory-mapped windows as :class:`~pincode.data.batch.WindowBatch` es.

Nothing is loaded up front: ``series.npy`` and the offsets are memory-mapped, and a batch gathers
``series[offsets[:, :, None] + arange(H + 1)]`` for its windows only. Any horizon ``H <= W`` gives
the prefix ``t = 0 .. H`` (60/120/180/240 s for the curriculum). Shuffling is a permutation drawn
from ``numpy.random.default_rng(seed)``, so an epoch is reproducible and ``start_batch`` resumes it
mid-way.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from pincode.core.errors import DataError
from pincode.core.stats import NormStats
from pincode.data.batch import WindowBatch
from pincode.data.causal import CAUSAL_SERIES
from pincode.data.dataset_format import FORMAT, MANIFEST
from pincode.data.known_plans import PLANS_FILE, KnownPlans
from pincode.data.plan_controls import PlanKinematics

INPUTS = ("logged", "known")
"""What a batch's inputs are: ``logged`` (the paper's protocol: the spline start, its history and the
logged future odometry, known only in hindsight) or ``known`` (a live forecast's: the causal start
and history, :mod:`pincode.data.causal`, and the references of the plans known at the start,
:mod:`pincode.data.known_plans`)."""


def _gather(series: np.ndarray, offsets: np.ndarray, horizon_s: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``offsets (B, N)`` -> poses ``(B, N, H+1, 3)`` and controls ``(B, N, H+1, 2)`` float32 tensors."""
    rows = offsets[:, :, None] + np.arange(horizon_s + 1, dtype=np.int64)
    block = torch.from_numpy(np.ascontiguousarray(series[rows], dtype=np.float32))
    return block[..., :3].contiguous(), block[..., 3:].contiguous()


def _gather_history(series: np.ndarray, offsets: np.ndarray, history_s: int) -> torch.Tensor:
    """``offsets (B, N)`` -> ``(B, N, history_s, 5)`` float32: the rows ``t = -history_s .. -1`` (NaN: no sample)."""
    rows = offsets[:, :, None] + np.arange(-history_s, 0, dtype=np.int64)
    return torch.from_numpy(np.ascontiguousarray(series[rows], dtype=np.float32))


class Dataset:
    """A dataset folder opened read-only (see docs/architecture.md for the layout).

    Attributes:
        path: the folder.
        manifest: the parsed ``manifest.json``.
        id: the dataset id.
        stats: train-split :class:`NormStats`.
        window_s, top_n: window length [s] and robots per window.
        history_s: seconds of history stored before each window (0: none; ``[dataset] history_s``).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        manifest_path = self.path / MANIFEST
        if not manifest_path.is_file():
            raise DataError(f"{self.path} is not a dataset folder (no {MANIFEST}); run `pincode dataset build`")
        self.manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        if self.manifest.get("format") != FORMAT:
            raise DataError(f"{manifest_path}: format {self.manifest.get('format')!r}, expected {FORMAT!r}")
        self.id: str = self.manifest["id"]
        self.stats = NormStats.from_dict(self.manifest["stats"])
        self.window_s: int = int(self.manifest["window_s"])
        self.top_n: int = int(self.manifest["top_n"])
        self.history_s: int = int(self.manifest.get("history_s", 0))
        self._series: np.ndarray | None = None
        self._causal: np.ndarray | None = None
        self._plans: KnownPlans | None = None
        self._reading: PlanKinematics | None = None
        self._index: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._offsets: dict[str, np.ndarray] = {}

    @property
    def splits(self) -> list[str]:
        """Splits present, in window-id order."""
        return list(self.manifest["splits"])

    @property
    def series(self) -> np.ndarray:
        """``(rows, 5)`` float32 memory map of the shared series."""
        if self._series is None:
            self._series = np.load(self.path / "series.npy", mmap_mode="r")
        return self._series

    @property
    def causal_series(self) -> np.ndarray:
        """``(rows, 5)`` float32 memory map of the causal series (:mod:`pincode.data.causal`), rows as series.npy."""
        if self._causal is None:
            path = self.path / CAUSAL_SERIES
            if not path.is_file():
                raise DataError(
                    f"dataset {self.id} was built before causal inputs existed (no {CAUSAL_SERIES}); "
                    "rebuild it with `pincode dataset build` for known-at-t0 inputs"
                )
            self._causal = np.load(path, mmap_mode="r")
        return self._causal

    @property
    def known_plans(self) -> KnownPlans:
        """The plan waypoints stored with the dataset (:mod:`pincode.data.known_plans`); refuses a dataset without."""
        if self._plans is None:
            path = self.path / PLANS_FILE
            if not path.is_file():
                raise DataError(
                    f"dataset {self.id} has no plans ({PLANS_FILE}): its lake had no plans table when it was "
                    "built; ingest the source's plans (`pincode ingest --plans DIR`) and rebuild the dataset"
                )
            self._plans = KnownPlans.read(path)
        return self._plans

    @property
    def plan_reading(self) -> PlanKinematics:
        """How this dataset's plans are read (fitted on its train days and stored on first use)."""
        if self._reading is None:
            from pincode.data.plan_reading import load_or_fit_plan_reading

            self._reading = load_or_fit_plan_reading(self)
        return self._reading

    @property
    def has_plans(self) -> bool:
        """True when the dataset stores plan waypoints (known-at-t0 references can be read)."""
        return (self.path / PLANS_FILE).is_file()

    def slots(self, split: str) -> tuple[np.ndarray, np.ndarray]:
        """``(start_s (n,) int64 epoch seconds, robot_ids (n, N) str)`` of the windows of ``split``."""
        self._check_split(split)
        if split not in self._index:
            index = pd.read_parquet(self.path / "index.parquet", columns=["window_id", "start_ts", "robot_ids"])
            first, n = self.first_window_id(split), self.n_windows(split)
            index = index.iloc[first : first + n]
            start = (pd.to_datetime(index["start_ts"], utc=True) - pd.Timestamp(0, tz="UTC")).dt.total_seconds()
            ids = np.array([list(r) for r in index["robot_ids"]], dtype=str).reshape(n, self.top_n)
            self._index[split] = (start.to_numpy().astype(np.int64), ids)
        return self._index[split]

    def offsets(self, split: str) -> np.ndarray:
        """``(n_windows, N)`` int64 memory map: series row of each slot's ``t = 0``."""
        self._check_split(split)
        if split not in self._offsets:
            self._offsets[split] = np.load(self.path / f"windows_{split}.npy", mmap_mode="r")
        return self._offsets[split]

    def n_windows(self, split: str) -> int:
        """Number of windows of ``split`` (0 for a split this dataset does not have)."""
        return int(self.manifest["splits"].get(split, {}).get("windows", 0))

    def first_window_id(self, split: str) -> int:
        """Window id (row of ``index.parquet``) of the split's first window."""
        self._check_split(split)
        return int(self.manifest["splits"][split]["first_window_id"])

    def _check_split(self, split: str) -> None:
        if split not in self.manifest["splits"]:
            raise DataError(f"dataset {self.id} has no split {split!r}; it has {', '.join(self.splits)}")

    def _check_horizon(self, horizon_s: int) -> int:
        if not isinstance(horizon_s, (int, np.integer)) or not 1 <= horizon_s <= self.window_s:
            raise ValueError(f"horizon_s must be an integer in [1, {self.window_s}] (the window), got {horizon_s!r}")
        return int(horizon_s)

    def _check_history(self, history_s: int) -> int:
        if not isinstance(history_s, (int, np.integer)) or not 0 <= history_s <= self.history_s:
            raise DataError(
                f"dataset {self.id} stores {self.history_s} s of history before each window, "
                f"{history_s!r} s were asked for; rebuild it with `[dataset] history_s = {history_s}`"
            )
        return int(history_s)

    def window(
        self, split: str, i: int, horizon_s: int | None = None, history_s: int = 0, inputs: str = "logged"
    ) -> WindowBatch:
        """Window ``i`` of ``split`` as a batch of one."""
        return self.take(split, np.array([i]), horizon_s or self.window_s, history_s, inputs)

    def take(
        self,
        split: str,
        idx: np.ndarray,
        horizon_s: int,
        history_s: int = 0,
        inputs: str = "logged",
        kinematics: PlanKinematics | None = None,
    ) -> WindowBatch:
        """Windows ``idx`` (positions within ``split``) as one :class:`WindowBatch`.

        ``history_s > 0`` adds the ``history_s`` seconds before each window (``WindowBatch.history``).
        ``inputs`` (:data:`INPUTS`): ``logged`` gives the spline start, history and logged controls;
        ``known`` gives, for the same windows and the same truth ``poses[:, :, 1:]``, the causal start
        ``poses[:, :, 0]`` and history, the odometry of the newest record at ``controls[:, :, 0]`` and
        the plans' references known at the start at ``controls[:, :, 1:]``, and ``plan_coverage``. Either
        carries the ``plan_context`` of each robot (:mod:`pincode.data.plan_context`) when the dataset has plans.
        ``kinematics``: how the plans are read (default: the dataset's fit on its train days,
        :mod:`pincode.data.plan_reading`).
        """
        if inputs not in INPUTS:
            raise ValueError(f"inputs must be one of {', '.join(INPUTS)}, got {inputs!r}")
        horizon_s = self._check_horizon(horizon_s)
        history_s = self._check_history(history_s)
        idx = np.asarray(idx, dtype=np.int64)
        offsets = np.asarray(self.offsets(split)[idx])
        poses, controls = _gather(self.series, offsets, horizon_s)
        window_id = torch.from_numpy(idx + self.first_window_id(split))
        context = None
        if self.has_plans:
            start_s, robot_ids = self.slots(split)
            context = torch.from_numpy(self.known_plans.context(robot_ids[idx], start_s[idx]))
        if inputs == "logged":
            history = _gather_history(self.series, offsets, history_s) if history_s else None
            return WindowBatch(
                poses=poses, controls=controls, window_id=window_id, history=history, plan_context=context
            )
        causal = self.causal_series
        start = np.asarray(causal[offsets], dtype=np.float64)  # (B, N, 5) at t0
        if not np.isfinite(start).all():
            raise DataError(
                f"dataset {self.id}: a window of split {split!r} has no record within max_gap_s before its start "
                "(no causal start); this should not happen for a selected window"
            )
        plans = self.known_plans
        start_s, robot_ids = self.slots(split)
        kinematics = kinematics or self.plan_reading
        known, coverage = plans.references(
            robot_ids[idx], start_s[idx], horizon_s, start[..., :3], kinematics, start_speed=start[..., 3]
        )
        known[:, :, 0] = start[..., 3:]
        poses[:, :, 0] = torch.from_numpy(start[..., :3].astype(np.float32))
        history = _gather_history(causal, offsets, history_s) if history_s else None
        return WindowBatch(
            poses=poses,
            controls=torch.from_numpy(known),
            window_id=window_id,
            history=history,
            plan_coverage=torch.from_numpy(coverage),
            plan_context=context,
        )

    def order(self, split: str, shuffle: bool = False, seed: int = 0) -> np.ndarray:
        """The epoch's window order: ``arange(n)`` or a permutation fixed by ``seed``."""
        n = self.n_windows(split)
        return np.random.default_rng(seed).permutation(n) if shuffle else np.arange(n)

    def n_batches(self, split: str, batch_size: int, drop_last: bool = False) -> int:
        """Batches per epoch of ``split``."""
        n = self.n_windows(split)
        return n // batch_size if drop_last else -(-n // batch_size)

    def batches(
        self,
        split: str,
        horizon_s: int,
        batch_size: int,
        shuffle: bool = False,
        seed: int = 0,
        start_batch: int = 0,
        drop_last: bool = False,
        history_s: int = 0,
        inputs: str = "logged",
    ) -> Iterator[WindowBatch]:
        """One epoch of ``split`` as :class:`WindowBatch` es of prefix ``horizon_s``.

        Batch ``k`` of a given ``(shuffle, seed, batch_size)`` is always the same windows;
        ``start_batch = k`` resumes the epoch at batch ``k``. The last batch is partial unless
        ``drop_last``. ``history_s > 0``: each batch carries that much history; ``inputs``: :meth:`take`.
        """
        horizon_s = self._check_horizon(horizon_s)
        self._check_history(history_s)
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        order = self.order(split, shuffle, seed)
        for k in range(start_batch, self.n_batches(split, batch_size, drop_last)):
            yield self.take(split, order[k * batch_size : (k + 1) * batch_size], horizon_s, history_s, inputs)

    def torch_dataset(self, split: str, horizon_s: int) -> "WindowDataset":
        """A ``torch.utils.data.Dataset`` of single windows of ``split`` (use with :func:`collate_windows`)."""
        self._check_split(split)
        return WindowDataset(self.path, split, self._check_horizon(horizon_s))


class WindowDataset(torch.utils.data.Dataset):
    """Single windows of one split, for a ``torch.utils.data.DataLoader``.

    Item ``i`` is a dict: ``poses (N, H+1, 3)``, ``controls (N, H+1, 2)`` float32 and
    ``window_id`` (int64 scalar tensor). Pass ``collate_fn=collate_windows`` to get
    :class:`WindowBatch` es. The memory maps are opened lazily in each worker process (a pickled
    dataset carries only its path), so worker start-up never copies the series.
    """

    def __init__(self, path: str | Path, split: str, horizon_s: int) -> None:
        self.path, self.split, self.horizon_s = Path(path), split, horizon_s
        self._ds: Dataset | None = None
        self._n = Dataset(self.path).n_windows(split)

    def _dataset(self) -> Dataset:
        if self._ds is None:
            self._ds = Dataset(self.path)
        return self._ds

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_ds"] = None
        return state

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        if not -self._n <= i < self._n:
            raise IndexError(f"window {i} out of range for {self._n} windows of split {self.split!r}")
        batch = self._dataset().take(self.split, np.array([i % self._n]), self.horizon_s)
        return {"poses": batch.poses[0], "controls": batch.controls[0], "window_id": batch.window_id[0]}


def collate_windows(items: list[dict[str, torch.Tensor]]) -> WindowBatch:
    """Stack :class:`WindowDataset` items into one :class:`WindowBatch`."""
    return WindowBatch(
        poses=torch.stack([it["poses"] for it in items]),
        controls=torch.stack([it["controls"] for it in items]),
        window_id=torch.stack([it["window_id"] for it in items]),
    )


def open_dataset(path: str | Path) -> Dataset:
    """Open the dataset folder ``path`` (memory-mapped, read-only)."""
    return Dataset(path)
