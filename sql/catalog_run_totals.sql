-- Row accounting of the file versions first recorded by one run.
select count(*) as files,
       coalesce(sum(rows_in), 0), coalesce(sum(rows_kept), 0),
       coalesce(sum(rows_duplicate), 0), coalesce(sum(rows_quarantined), 0)
from files where run_id = $run_id and status in ('landed', 'ingested', 'quarantined')
