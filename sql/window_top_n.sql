-- Windows starting in [$day_start, $day_end) (epoch s, multiples of $slide_s) with their top-N movers.
--
-- A robot is eligible for the window [s, s + $window_s] when it has a 1 Hz sample at s and at
-- s + $window_s in the same segment (a segment is gap-free on the grid, so all W + 1 samples exist).
-- Its distance is the path length sum |p(t) - p(t-1)| over the window, from a running sum per
-- segment, rounded to the micrometre so that ties break by robot_id the same way in any query.
-- Returns one row per start that has at least one robot with a sample there: the eligible count
-- and the top $top_n (robot_id, distance_m, segment_id) in rank order (distance desc, robot_id).
with p as (
    select robot_id, segment_id, epoch_us(ts) // 1000000 as t, x, y
    from read_parquet($files)
    where epoch_us(ts) >= $day_start::bigint * 1000000
      and epoch_us(ts) < ($day_end::bigint + $window_s) * 1000000
),
steps as (
    select robot_id, segment_id, t,
           coalesce(sqrt((x - lag(x) over w) ^ 2 + (y - lag(y) over w) ^ 2), 0.0) as step_m
    from p
    window w as (partition by robot_id, segment_id order by t)
),
cum as (
    select robot_id, segment_id, t,
           sum(step_m) over (partition by robot_id, segment_id order by t
                             rows between unbounded preceding and current row) as cum_m
    from steps
),
starts as (
    select * from cum
    where t >= $day_start and t < $day_end and t % $slide_s = 0
),
eligible as (
    select s.t as start_s, s.robot_id, s.segment_id, round(e.cum_m - s.cum_m, 6) as distance_m
    from starts s
    join cum e on e.robot_id = s.robot_id and e.segment_id = s.segment_id and e.t = s.t + $window_s
),
ranked as (
    select *,
           row_number() over (partition by start_s order by distance_m desc, robot_id) as rank,
           count(*) over (partition by start_s) as n_eligible
    from eligible
),
top as (
    select start_s, any_value(n_eligible) as n_eligible,
           list(robot_id order by rank) as robot_ids,
           list(distance_m order by rank) as distance_m,
           list(segment_id order by rank) as segment_ids
    from ranked
    where rank <= $top_n
    group by start_s
)
select d.start_s, coalesce(top.n_eligible, 0) as n_eligible, top.robot_ids, top.distance_m, top.segment_ids
from (select distinct t as start_s from starts) d
left join top using (start_s)
order by d.start_s
