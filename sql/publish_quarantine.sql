-- The day's rows that were not kept, in the quarantine schema's column order: row-rule failures
-- from landing, and the dropped (exact or merged) / conflicting copies of repeated keys.
select * from (
    select $day::date as date, 'quarantined' as action, rule, detail, source_file, sha256, run_id, file_row,
           robot_id, ts, x, y, theta, v, omega, raw
    from read_parquet($files)
    where rule is not null
    union all
    select $day::date as date,
           case when action = 'quarantined' then 'quarantined' else 'dropped' end as action,
           case action when 'quarantined' then 'conflicting_duplicate' when 'merged' then 'duplicate_merged'
                else 'duplicate_exact' end as rule,
           case action when 'quarantined' then 'rows with this (robot_id, ts) disagree on x, y, theta, v or omega'
                when 'merged' then 'copy of the kept row except for nulls; its values were merged into the kept row'
                else 'exact duplicate of the kept row' end as detail,
           source_file, sha256,
           case when action = 'quarantined' then $run_id else run_id end as run_id,
           file_row, robot_id, ts, x, y, theta, v, omega, raw
    from dup_rows
    where action <> 'kept'
)
order by source_file, file_row
