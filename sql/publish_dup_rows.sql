-- The valid rows of the repeated keys, classified: the first by (run_id, source_file, file_row) is
-- kept (the earliest ingested copy, so a late file never re-attributes a published row), the
-- other copies are dropped when all copies agree, and every copy is quarantined
-- (conflicting_duplicate) when they disagree on any of x, y, theta, v, omega.
select
    *,
    case when conflict then 'quarantined' when rank_in_key > 1 then 'dropped' else 'kept' end as action
from (
    select
        f.*,
        row_number() over k as rank_in_key,
        (min(f.x) over k is distinct from max(f.x) over k)
        or (min(f.y) over k is distinct from max(f.y) over k)
        or (min(f.theta) over k is distinct from max(f.theta) over k)
        or (min(f.v) over k is distinct from max(f.v) over k)
        or (min(f.omega) over k is distinct from max(f.omega) over k)
        or (count(f.v) over k not in (0, count(*) over k))
        or (count(f.omega) over k not in (0, count(*) over k)) as conflict
    from read_parquet($files) f
    semi join dup_keys d on f.robot_id = d.robot_id and f.ts = d.ts
    where f.rule is null
    window k as (partition by f.robot_id, f.ts order by f.run_id, f.source_file, f.file_row
                 rows between unbounded preceding and unbounded following)
)
