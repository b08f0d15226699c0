"""The warehouse fleet simulator (DESIGN §7): seeded pose logs in the DESIGN §2 format.

Public API:

- :func:`simulate` (``config, out_dir, progress=None -> SimSummary``): write a run's files.
- :class:`SimConfig`, :class:`SimSummary`.
- :func:`true_day`: one day's plan and the true (noise-free) trajectories, for tests and analysis.
- :func:`build_layout`: the warehouse floor for a config.

See ``docs/simulator.md`` for the model.
"""

from pincode.sim.config import SimConfig
from pincode.sim.layout import Layout, build_layout
from pincode.sim.run import SimSummary, simulate, true_day

__all__ = ["Layout", "SimConfig", "SimSummary", "build_layout", "simulate", "true_day"]
