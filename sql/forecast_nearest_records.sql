-- Each robot's raw pose record nearest to $at_us (epoch µs) among those within [$lo_us, $hi_us],
-- on the days $d0 .. $d1 (partition pruning); ties go to the earlier record.
select robot_id, epoch_us(ts) as ts_us, x, y, theta, v, omega,
       (epoch_us(ts) - $at_us::BIGINT) / 1e6 as offset_s
from poses
where date between $d0 and $d1
  and ts between make_timestamptz($lo_us::BIGINT) and make_timestamptz($hi_us::BIGINT)
qualify row_number() over (partition by robot_id order by abs(epoch_us(ts) - $at_us::BIGINT), ts) = 1
order by robot_id
