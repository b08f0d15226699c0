-- Last resampled sample of each robot in a published poses_1hz day: where its segment stood.
select robot_id, max(epoch_us(ts)) as ts_us, arg_max(segment_id, ts) as segment_id
from read_parquet($files)
group by robot_id
