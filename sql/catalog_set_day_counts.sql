-- Per-file accounting of one published day.
update file_days set rows_in = $rows_in, rows_kept = $rows_kept, rows_duplicate = $rows_duplicate,
    rows_quarantined = $rows_quarantined
where sha256 = $sha256 and date = $date
