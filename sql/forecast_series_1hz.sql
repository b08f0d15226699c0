-- The resampled 1 Hz series from $at_us to $end_us (epoch µs, on whole seconds, inclusive) on the
-- days $d0 .. $d1: the start poses, the logged controls that followed and the poses they led to.
select robot_id, (epoch_us(ts) - $at_us::BIGINT) // 1000000 as step, x, y, theta, v, omega, segment_id
from poses_1hz
where date between $d0 and $d1
  and ts between make_timestamptz($at_us::BIGINT) and make_timestamptz($end_us::BIGINT)
order by robot_id, step
