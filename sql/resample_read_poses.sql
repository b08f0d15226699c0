-- Raw poses of the robots in $robots (a sorted list; $r0 .. $r1 its first and last, for row-group
-- pruning) in [$t0_us, $t1_us). `robot` is the 0-based position in $robots (no strings cross into
-- Python); the rows are NOT ordered: the caller sorts by (robot, ts_us) in numpy, which is much
-- cheaper than DuckDB's sort here. A NULL or non-finite control is returned as NULL (the segment
-- then derives its controls).
select
    (list_position($robots, robot_id) - 1)::integer as robot,
    epoch_us(ts) as ts_us,
    x, y, theta,
    case when isfinite(v) then v end as v,
    case when isfinite(omega) then omega end as omega
from read_parquet($files)
where epoch_us(ts) >= $t0_us and epoch_us(ts) < $t1_us
  and robot_id >= $r0 and robot_id <= $r1
