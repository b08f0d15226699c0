"""The small logging interface the training loop writes to (an MLflow logger lives in pincode.registry.tracking)."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Logger(Protocol):
    """Receives a run's parameters once and metrics at steps."""

    def log_params(self, params: dict[str, Any]) -> None:
        """Record the run's configuration (flat or nested JSON-able values)."""
        ...

    def log_metrics(self, metrics: dict[str, float], step: int) -> None:
        """Record scalar metrics at optimisation step ``step``."""
        ...


class MemoryLogger:
    """Keeps everything in memory: ``params`` (dict) and ``metrics`` (list of ``(step, dict)``)."""

    def __init__(self) -> None:
        self.params: dict[str, Any] = {}
        self.metrics: list[tuple[int, dict[str, float]]] = []

    def log_params(self, params: dict[str, Any]) -> None:
        self.params.update(params)

    def log_metrics(self, metrics: dict[str, float], step: int) -> None:
        self.metrics.append((step, dict(metrics)))

    def series(self, key: str) -> list[tuple[int, float]]:
        """``[(step, value)]`` of one metric."""
        return [(step, m[key]) for step, m in self.metrics if key in m]


class NullLogger:
    """Discards everything."""

    def log_params(self, params: dict[str, Any]) -> None:
        pass

    def log_metrics(self, metrics: dict[str, float], step: int) -> None:
        pass


class PrefixLogger:
    """Prefixes metric names (``"cde_60/"``) before passing them on: one logger across stages."""

    def __init__(self, inner: Logger, prefix: str) -> None:
        self.inner, self.prefix = inner, prefix

    def log_params(self, params: dict[str, Any]) -> None:
        self.inner.log_params({f"{self.prefix}{k}": v for k, v in params.items()})

    def log_metrics(self, metrics: dict[str, float], step: int) -> None:
        self.inner.log_metrics({f"{self.prefix}{k}": v for k, v in metrics.items()}, step)
