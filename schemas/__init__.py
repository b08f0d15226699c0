"""Data contracts: one pandera model per table, with units in the field descriptions.

- ``schemas.raw_log.RawLog`` (+ ``raw_log_schema``): a parsed chunk of a source pose log; its
  checks are named after the quarantine rules (pandas backend).
- ``schemas.poses.Poses``: a published day of ``LAKE/poses`` (pyarrow backend).
- ``schemas.quarantine.Quarantine``: rejected rows and files (pyarrow backend).
- ``schemas.poses_1hz.Poses1Hz``: a day of the resampled 1 Hz series (dataset area).
- ``schemas.arrow_checks``: the table-wide checks those pyarrow models share.
"""
