-- Finish an ingest run with its outcome and totals.
update runs set finished_at = $finished_at, status = $status, message = $message, files_seen = $files_seen,
    files_new = $files_new, days_published = $days_published, rows_in = $rows_in, rows_kept = $rows_kept,
    rows_quarantined = $rows_quarantined
where run_id = $run_id
