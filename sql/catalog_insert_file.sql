-- Record a source file version.
insert into files (path, sha256, size_bytes, status, reason, warnings, rows_in, rows_kept, rows_duplicate,
                   rows_quarantined, first_ts, last_ts, run_id, ingested_at)
values ($path, $sha256, $size_bytes, $status, $reason, $warnings, $rows_in, 0, 0, $rows_quarantined,
        $first_ts, $last_ts, $run_id, $ingested_at)
