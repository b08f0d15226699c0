-- Destination rows in series.npy of one day's 1 Hz samples: each sample that falls in a stored
-- run (robot, segment, [run_start, run_end] epoch s) goes to row_offset + (t - run_start).
select r.row_offset + (epoch_us(p.ts) // 1000000 - r.run_start) as dest,
       p.x, p.y, p.theta, p.v, p.omega
from read_parquet($files) p
join runs r
  on p.robot_id = r.robot_id and p.segment_id = r.segment_id
 and epoch_us(p.ts) // 1000000 between r.run_start and r.run_end
