-- Distance travelled per robot per UTC day [m]: the sum of steps between consecutive records.
-- defaults: max_speed_mps=3, max_gap_s=10
-- Left out: steps implying more than $max_speed_mps (localisation jumps), steps across a gap longer
-- than $max_gap_s seconds, and steps across days.
with steps as (
    select date, robot_id,
           sqrt((x - lag(x) over w) ^ 2 + (y - lag(y) over w) ^ 2) as step_m,
           epoch(ts) - epoch(lag(ts) over w) as step_s
    from poses
    window w as (partition by robot_id, date order by ts)
)
select date, robot_id,
       round(coalesce(sum(step_m) filter (where step_m <= $max_speed_mps::double * step_s and step_s <= $max_gap_s::double), 0), 3) as distance_m,
       count(*) as rows,
       count(*) filter (where step_m > $max_speed_mps::double * step_s) as jumps
from steps
group by date, robot_id
order by date, robot_id
