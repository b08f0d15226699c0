-- Per robot over the days $start..$end: records, days seen, gaps and seconds with a record.
-- defaults: gap_s=5
-- A gap is a step between consecutive records of one robot on one day longer than $gap_s seconds
-- (as in quality_daily); gap_s sums those steps. seconds counts the distinct whole seconds with a record.
with steps as (
    select robot_id, date, ts,
           epoch(ts) - epoch(lag(ts) over (partition by robot_id, date order by ts)) as step_s
    from poses
    where date between $start::date and $end::date
)
select robot_id,
       count(*) as records,
       count(distinct date) as days,
       count(*) filter (where step_s > $gap_s::double) as gaps,
       coalesce(sum(step_s) filter (where step_s > $gap_s::double), 0)::double as gap_s,
       count(distinct floor(epoch(ts))) as seconds
from steps
group by robot_id
order by robot_id
