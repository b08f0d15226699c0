-- The $n robots that travelled farthest in [$start, $end) [m], with their record counts.
-- Steps faster than $max_speed_mps or across gaps longer than $max_gap_s seconds are left out.
-- defaults: n=10, start=2000-01-01, end=2100-01-01, max_speed_mps=3, max_gap_s=10
with steps as (
    select robot_id,
           sqrt((x - lag(x) over w) ^ 2 + (y - lag(y) over w) ^ 2) as step_m,
           epoch(ts) - epoch(lag(ts) over w) as step_s
    from poses
    where ts >= $start::timestamptz and ts < $end::timestamptz
    window w as (partition by robot_id order by ts)
)
select robot_id,
       round(coalesce(sum(step_m) filter (where step_m <= $max_speed_mps::double * step_s and step_s <= $max_gap_s::double), 0), 3) as distance_m,
       count(*) as rows
from steps
group by robot_id
order by distance_m desc, robot_id
limit $n::bigint
