-- The kept rows of a classified day, in the poses partition's column order and sort order.
select robot_id, ts, x, y, theta, v, omega, source_file
from classified
where action = 'kept'
order by robot_id, ts
