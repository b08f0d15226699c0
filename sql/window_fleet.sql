-- Distinct robots and days with data in the given poses_1hz files (for the N-vs-fleet check).
select count(distinct robot_id) as robots, count(*) as rows
from read_parquet($files)
