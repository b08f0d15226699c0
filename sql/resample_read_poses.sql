-- Raw poses of robots $r0 .. $r1 (inclusive, by name) in [$t0_us, $t1_us), ordered for splining.
-- A NULL or non-finite control is returned as NULL (the segment then derives its controls).
select
    robot_id,
    epoch_us(ts) as ts_us,
    x, y, theta,
    case when isfinite(v) then v end as v,
    case when isfinite(omega) then omega end as omega
from read_parquet($files)
where epoch_us(ts) >= $t0_us and epoch_us(ts) < $t1_us
  and robot_id >= $r0 and robot_id <= $r1
order by robot_id, ts_us
