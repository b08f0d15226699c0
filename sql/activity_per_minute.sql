-- Fleet activity: per UTC minute in [$start, $end), the robots reporting and the fraction moving.
-- defaults: start=2000-01-01, end=2100-01-01, min_speed_mps=0.1
-- A robot moves in a minute when its mean |speed| there exceeds $min_speed_mps; speed is the
-- odometry v where present, else the distance to its previous record over the time step.
with steps as (
    select robot_id, ts,
           coalesce(abs(v),
                    sqrt((x - lag(x) over w) ^ 2 + (y - lag(y) over w) ^ 2)
                    / nullif(epoch(ts) - epoch(lag(ts) over w), 0)) as speed
    from poses
    where ts >= $start::timestamptz and ts < $end::timestamptz
    window w as (partition by robot_id order by ts)
),
robot_minutes as (
    select time_bucket(interval '1 minute', ts) as minute, robot_id, avg(speed) as mean_speed
    from steps group by all
)
select minute,
       count(*) as robots,
       count(*) filter (where mean_speed > $min_speed_mps::double) as moving,
       round(count(*) filter (where mean_speed > $min_speed_mps::double) / count(*), 4) as fraction_moving
from robot_minutes
group by minute
order by minute
