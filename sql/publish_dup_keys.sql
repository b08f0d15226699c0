-- Keys (robot_id, ts) that more than one valid landed row of the day holds: exact duplicates or
-- conflicts. A hash aggregate over the day; usually a small result.
select robot_id, ts
from read_parquet($files)
where rule is null
group by robot_id, ts
having count(*) > 1
