-- Every landed row of one day, classified: kept (one per key), dropped (exact duplicate of the
-- kept row) or quarantined (its row rule, or a key whose rows disagree). Deterministic: the kept
-- row of a key is the first by (run_id, source_file, file_row): the earliest ingested copy stays,
-- so a late file never re-attributes a row that is already published.
select
    *,
    case
        when rule is not null then 'quarantined'
        when conflict then 'quarantined'
        when rank_in_key > 1 then 'dropped'
        else 'kept'
    end as action,
    case
        when rule is not null then rule
        when conflict then 'conflicting_duplicate'
        when rank_in_key > 1 then 'duplicate_exact'
    end as final_rule
from (
    select
        *,
        row_number() over k as rank_in_key,
        (min(x) over k is distinct from max(x) over k)
        or (min(y) over k is distinct from max(y) over k)
        or (min(theta) over k is distinct from max(theta) over k)
        or (min(v) over k is distinct from max(v) over k)
        or (min(omega) over k is distinct from max(omega) over k)
        or (count(v) over k not in (0, count(*) over k))
        or (count(omega) over k not in (0, count(*) over k)) as conflict
    from read_parquet($files)
    window k as (partition by robot_id, ts, (rule is null) order by run_id, source_file, file_row
                 rows between unbounded preceding and unbounded following)
)
