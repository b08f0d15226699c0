-- columns: robot_id VARCHAR, ts TIMESTAMPTZ, x DOUBLE, y DOUBLE, theta DOUBLE, v DOUBLE, omega DOUBLE, segment_id BIGINT, derived_controls BOOLEAN, date DATE
-- The resampled 1 Hz series (docs/dataset.md): one row per (robot_id, whole UTC second), never across a gap.
create or replace view poses_1hz as
select robot_id, ts, x, y, theta, v, omega, segment_id, derived_controls, date
from read_parquet({lake} || '/poses_1hz/date=*/part-*.parquet', hive_partitioning = true, hive_types = {'date': DATE})
