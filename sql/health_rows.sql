-- The rows of the days $start..$end by fate: kept (poses), dropped duplicates, quarantined by rule.
-- Rows without a day (whole rejected files, unusable timestamps) belong to no day range (see quality_daily).
select 'kept' as action, null::varchar as rule, count(*) as n, count(distinct date) as days
from poses
where date between $start::date and $end::date
union all
select action, case when action = 'quarantined' then rule end as rule, count(*) as n, count(distinct date) as days
from quarantine
where date between $start::date and $end::date
group by all
order by action, rule nulls first
