-- Independent check of a dataset's windows (pincode.data.verify), over the poses_1hz view:
-- for every start in [$day_start, $day_end) on a multiple of $slide_s, each robot's samples in
-- [s, s + $window_s] are counted and their path summed directly (a range join, no running sums).
-- A robot is eligible with all $window_s + 1 samples in one segment; robots ranked by distance
-- (rounded to the micrometre) desc, then robot_id.
with p as (
    select robot_id, segment_id, epoch_us(ts) // 1000000 as t, x, y
    from poses_1hz
    where ts >= make_timestamptz($day_start::bigint * 1000000)
      and ts < make_timestamptz(($day_end::bigint + $window_s + 1) * 1000000)
),
st as (
    select *, coalesce(sqrt((x - lag(x) over (partition by robot_id order by t)) ^ 2
                          + (y - lag(y) over (partition by robot_id order by t)) ^ 2), 0) as step
    from p
),
s as (select distinct t as start from p where t >= $day_start and t < $day_end and t % $slide_s = 0),
w as (
    select s.start, st.robot_id, count(*) as n, min(st.segment_id) as s0, max(st.segment_id) as s1,
           sum(case when st.t > s.start then st.step else 0 end) as dist
    from s join st on st.t between s.start and s.start + $window_s
    group by all
)
select start, count(*) as n_eligible, list(robot_id order by round(dist, 6) desc, robot_id) as ranked
from w
where n = $window_s + 1 and s0 = s1
group by start
order by start
