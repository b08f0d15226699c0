-- Refresh each live file's totals from its per-day accounting.
update files set
    rows_kept = s.kept, rows_duplicate = s.dup, rows_quarantined = s.quar
from (
    select sha256,
           coalesce(sum(rows_kept), 0) as kept,
           coalesce(sum(rows_duplicate), 0) as dup,
           coalesce(sum(rows_quarantined), 0) as quar
    from file_days group by sha256
) s
where files.sha256 = s.sha256 and files.status in ('landed', 'ingested', 'quarantined')
