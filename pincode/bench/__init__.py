"""Benchmarks a user can run on their own hardware (docs/benchmarks.md), ``pincode bench ...``.

Public API:

- ``run_inference_bench``, ``InferenceCase`` (``pincode bench inference``): the paper-size model beside plain
  torchcde, fp32 and (where the CPU has it) bf16, and the champion layout's throughput;
- ``run_pipeline_bench`` (``pincode bench pipeline``): simulate -> ingest -> resample -> windows, serial and parallel;
- ``run_training_bench`` (``pincode bench training``): windows per second of the trainer;
- ``run_forecast_bench`` (``pincode bench forecast``): ``Forecaster.forecast`` end to end;
- ``bench_ingest``, ``time_build``: one ingest / one dataset build timed in a child process (``run_child``);
- ``write_landing_files``: the benches' synthetic pose logs; ``machine_info``, ``bf16_support``: the machine;
- ``append_record``, ``read_history`` (:mod:`pincode.bench.history`): the JSON history of runs, from which
  ``regenerate`` (:mod:`pincode.bench.history_doc`, ``pincode bench report``) writes docs/benchmarks.md.
"""

from __future__ import annotations

from pincode.lazy import lazy_exports

_EXPORTS = {
    "run_inference_bench": "pincode.bench.inference",
    "InferenceCase": "pincode.bench.inference",
    "run_pipeline_bench": "pincode.bench.pipeline",
    "run_training_bench": "pincode.bench.training",
    "run_forecast_bench": "pincode.bench.forecast",
    "bench_ingest": "pincode.bench.ingest",
    "time_build": "pincode.bench.dataset",
    "run_child": "pincode.bench.child",
    "write_landing_files": "pincode.bench.synthetic",
    "machine_info": "pincode.bench.machine",
    "bf16_support": "pincode.bench.machine",
    "append_record": "pincode.bench.history",
    "read_history": "pincode.bench.history",
    "regenerate": "pincode.bench.history_doc",
}
"""Public name -> the module that defines it (imported on first use)."""

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
