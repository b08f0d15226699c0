-- Per source file (content hash) of a classified day: rows in, kept, dropped duplicates, quarantined,
-- and the quarantined rows by rule.
select
    sha256,
    count(*) as rows_in,
    count(*) filter (where action = 'kept') as rows_kept,
    count(*) filter (where action = 'dropped') as rows_duplicate,
    count(*) filter (where action = 'quarantined') as rows_quarantined,
    count(*) filter (where final_rule = 'conflicting_duplicate') as rows_conflicting
from classified
group by sha256
order by sha256
