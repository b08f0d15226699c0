-- Every raw pose record of the days $d0 .. $d1 (partition pruning) with a time in [$lo_us, $at_us]
-- (epoch µs, both inclusive): what a live system holds at $at_us, nothing after it.
select robot_id, epoch_us(ts) as ts_us, x, y, theta, v, omega
from poses
where date between $d0 and $d1
  and ts between make_timestamptz($lo_us::BIGINT) and make_timestamptz($at_us::BIGINT)
order by robot_id, ts
