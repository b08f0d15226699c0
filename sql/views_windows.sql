-- columns: start_ts TIMESTAMPTZ, robot_id VARCHAR, segment_id BIGINT, distance_m DOUBLE, rank BIGINT, n_eligible BIGINT
-- Window candidates of the default config (240 s windows starting every 10 s in UTC) over poses_1hz:
-- one row per (window start, robot with a complete segment over the window), with the path length
-- in the window (rounded to the micrometre), the robot's rank (distance desc, robot_id) and how many
-- robots are eligible. `where rank <= 10 and n_eligible >= 10` gives the top-10 choice of a dataset
-- built with the defaults (before the day split). It scans the whole lake: filter on start_ts.
create or replace view windows as
with p as (
    select robot_id, segment_id, epoch_us(ts) // 1000000 as t, ts, x, y
    from read_parquet({lake} || '/poses_1hz/date=*/part-*.parquet', hive_partitioning = true, hive_types = {'date': DATE})
),
steps as (
    select *, coalesce(sqrt((x - lag(x) over w) ^ 2 + (y - lag(y) over w) ^ 2), 0.0) as step_m
    from p window w as (partition by robot_id, segment_id order by t)
),
cum as (
    select robot_id, segment_id, t, ts,
           sum(step_m) over (partition by robot_id, segment_id order by t
                             rows between unbounded preceding and current row) as cum_m
    from steps
),
eligible as (
    select s.ts as start_ts, s.robot_id, s.segment_id, round(e.cum_m - s.cum_m, 6) as distance_m
    from cum s
    join cum e on e.robot_id = s.robot_id and e.segment_id = s.segment_id and e.t = s.t + 240
    where s.t % 10 = 0
)
select start_ts, robot_id, segment_id, distance_m,
       row_number() over (partition by start_ts order by distance_m desc, robot_id) as rank,
       count(*) over (partition by start_ts) as n_eligible
from eligible
