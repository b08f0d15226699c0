-- columns: robot_id VARCHAR, ts TIMESTAMPTZ, x DOUBLE, y DOUBLE, theta DOUBLE, v DOUBLE, omega DOUBLE, source_file VARCHAR, date DATE
-- The lake's validated raw poses (docs/lake.md): one row per (robot_id, ts), every published day.
create or replace view poses as
select robot_id, ts, x, y, theta, v, omega, source_file, date
from read_parquet({lake} || '/poses/date=*/part-*.parquet', hive_partitioning = true, hive_types = {'date': DATE})
