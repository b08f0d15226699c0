-- Per source file version (content hash) of the day: rows in, kept, dropped duplicates (exact and
-- merged copies), quarantined (row rules + conflicting copies), the conflicting copies alone and
-- the merged copies alone. rows_in = rows_kept + rows_duplicate + rows_quarantined.
with landed as (
    select sha256, count(*) as rows_in, count(*) filter (where rule is not null) as broken
    from read_parquet($files)
    group by sha256
),
repeated as (
    select sha256,
           count(*) filter (where action in ('dropped', 'merged')) as dropped,
           count(*) filter (where action = 'merged') as merged,
           count(*) filter (where action = 'quarantined') as conflicting
    from dup_rows
    group by sha256
)
select l.sha256,
       l.rows_in,
       l.rows_in - l.broken - coalesce(r.dropped, 0) - coalesce(r.conflicting, 0) as rows_kept,
       coalesce(r.dropped, 0) as rows_duplicate,
       l.broken + coalesce(r.conflicting, 0) as rows_quarantined,
       coalesce(r.conflicting, 0) as rows_conflicting,
       coalesce(r.merged, 0) as rows_merged
from landed l left join repeated r on r.sha256 = l.sha256
order by l.sha256
