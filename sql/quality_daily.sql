-- Per-day data quality: rows, robots, time gaps, duplicates dropped, quarantined rows by rule.
-- defaults: gap_s=5
-- A gap is a step between consecutive records of one robot on one day longer than $gap_s seconds.
-- The row with date NULL holds the undated quarantine (whole files, unusable timestamps).
with steps as (
    select date, robot_id,
           epoch(ts) - epoch(lag(ts) over (partition by robot_id, date order by ts)) as step_s
    from poses
),
days as (
    select date, count(*) as rows, count(distinct robot_id) as robots,
           count(*) filter (where step_s > $gap_s::double) as gaps,
           max(step_s) as max_step_s
    from steps group by date
),
rejected as (
    select date,
           count(*) filter (where action = 'dropped') as duplicates,
           count(*) filter (where action = 'quarantined') as quarantined
    from quarantine group by date
),
rules as (
    select date, string_agg(rule || ' ' || n, ', ' order by n desc, rule) as quarantined_by_rule
    from (select date, rule, count(*) as n from quarantine where action = 'quarantined' group by date, rule)
    group by date
)
select coalesce(d.date, r.date) as date,
       coalesce(d.rows, 0) as rows,
       coalesce(d.robots, 0) as robots,
       coalesce(d.gaps, 0) as gaps,
       d.max_step_s,
       coalesce(r.duplicates, 0) as duplicates,
       coalesce(r.quarantined, 0) as quarantined,
       q.quarantined_by_rule
from days d
full join rejected r on d.date is not distinct from r.date
left join rules q on q.date is not distinct from coalesce(d.date, r.date)
order by date nulls last
