-- columns: date DATE, action VARCHAR, rule VARCHAR, detail VARCHAR, source_file VARCHAR, sha256 VARCHAR, run_id VARCHAR, file_row BIGINT, robot_id VARCHAR, ts TIMESTAMPTZ, x DOUBLE, y DOUBLE, theta DOUBLE, v DOUBLE, omega DOUBLE, raw VARCHAR
-- Every source row that is not in poses (action 'dropped': exact duplicate; 'quarantined': broke rule),
-- and one row per file rejected whole (file_row null). Day files and undated files alike.
create or replace view quarantine as
select date, action, rule, detail, source_file, sha256, run_id, file_row, robot_id, ts, x, y, theta, v, omega, raw
from read_parquet({lake} || '/quarantine/*/part-*.parquet', hive_partitioning = false)
