-- Each robot's resampled 1 Hz past before the forecast start: rows from $lo_us to $hi_us (epoch µs,
-- whole seconds, inclusive; $hi_us is one second before the start $at_us) on the days $d0 .. $d1,
-- with step = seconds relative to the start (negative) and the segment, so that a caller keeps only
-- the segment the robot is in at the start (the history a dataset's window stores).
select robot_id, (epoch_us(ts) - $at_us::BIGINT) // 1000000 as step, x, y, theta, v, omega, segment_id
from poses_1hz
where date between $d0 and $d1
  and ts between make_timestamptz($lo_us::BIGINT) and make_timestamptz($hi_us::BIGINT)
order by robot_id, step
