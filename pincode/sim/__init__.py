"""The warehouse fleet simulator (DESIGN §7): seeded pose logs in the DESIGN §2 format.

Public API:

- :func:`simulate` (``config, out_dir, progress=None -> SimSummary``): write a run's files.
- :class:`SimConfig`, :class:`SimSummary`.
- :func:`true_day`: one day's plan and the true (noise-free) trajectories, for tests and analysis.
- :func:`build_layout`, :class:`Layout`: the warehouse floor for a config.

See ``docs/simulator.md`` for the model.
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "SimConfig": "pincode.sim.config",
    "Layout": "pincode.sim.layout",
    "build_layout": "pincode.sim.layout",
    "SimSummary": "pincode.sim.run",
    "simulate": "pincode.sim.run",
    "true_day": "pincode.sim.run",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
