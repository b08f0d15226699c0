-- The valid rows of the repeated keys, classified: the first by (run_id, source_file, file_row) is
-- kept (the earliest ingested copy, so a late file never re-attributes a published row). Per key:
-- every copy is quarantined (conflicting_duplicate) when two copies hold different non-null values
-- of any of x, y, theta, v, omega; else, when some copies have a null where others have the value
-- (an odometry sample missing from one delivery), the other copies are 'merged': the kept row takes
-- the key's value for each column (key_x ... key_omega: the non-null value, null if all are null);
-- else all copies agree and the other copies are 'dropped'.
select
    *,
    case when conflict then 'quarantined' when rank_in_key = 1 then 'kept' when partial then 'merged'
         else 'dropped' end as action
from (
    select
        f.*,
        row_number() over k as rank_in_key,
        (min(f.x) over k is distinct from max(f.x) over k)
        or (min(f.y) over k is distinct from max(f.y) over k)
        or (min(f.theta) over k is distinct from max(f.theta) over k)
        or (min(f.v) over k is distinct from max(f.v) over k)
        or (min(f.omega) over k is distinct from max(f.omega) over k) as conflict,
        (count(f.x) over k not in (0, count(*) over k))
        or (count(f.y) over k not in (0, count(*) over k))
        or (count(f.theta) over k not in (0, count(*) over k))
        or (count(f.v) over k not in (0, count(*) over k))
        or (count(f.omega) over k not in (0, count(*) over k)) as partial,
        max(f.x) over k as key_x,
        max(f.y) over k as key_y,
        max(f.theta) over k as key_theta,
        max(f.v) over k as key_v,
        max(f.omega) over k as key_omega
    from read_parquet($files) f
    semi join dup_keys d on f.robot_id = d.robot_id and f.ts = d.ts
    where f.rule is null
    window k as (partition by f.robot_id, f.ts order by f.run_id, f.source_file, f.file_row
                 rows between unbounded preceding and unbounded following)
)
