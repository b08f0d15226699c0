-- The day's poses partition: valid rows of unrepeated keys plus the kept copy of each agreeing or
-- merged repeated key (a merged key's kept row carries the key's non-null value of each column),
-- in the partition's column order. Not ordered: pincode.lake.publish sorts by (robot_id, ts) in
-- memory, or wraps this in `order by robot_id, ts` for a day too large for that.
select robot_id, ts, x, y, theta, v, omega, source_file
from read_parquet($files) f
anti join dup_keys d on f.robot_id = d.robot_id and f.ts = d.ts
where f.rule is null
union all
select robot_id, ts, key_x as x, key_y as y, key_theta as theta, key_v as v, key_omega as omega, source_file
from dup_rows
where action = 'kept'
