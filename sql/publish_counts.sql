-- Per source file version (content hash) of the day: rows in, kept, dropped duplicates,
-- quarantined (row rules + conflicting copies), and the conflicting copies alone.
with landed as (
    select sha256, count(*) as rows_in, count(*) filter (where rule is not null) as broken
    from read_parquet($files)
    group by sha256
),
repeated as (
    select sha256,
           count(*) filter (where action = 'dropped') as dropped,
           count(*) filter (where action = 'quarantined') as conflicting
    from dup_rows
    group by sha256
)
select l.sha256,
       l.rows_in,
       l.rows_in - l.broken - coalesce(r.dropped, 0) - coalesce(r.conflicting, 0) as rows_kept,
       coalesce(r.dropped, 0) as rows_duplicate,
       l.broken + coalesce(r.conflicting, 0) as rows_quarantined,
       coalesce(r.conflicting, 0) as rows_conflicting
from landed l left join repeated r on r.sha256 = l.sha256
order by l.sha256
