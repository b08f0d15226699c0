-- Record a published day (replacing the previous record of that day).
insert or replace into partitions (date, rows, robots, rows_quarantined, rows_duplicate, bytes, content_sha256,
                                   files, run_id, published_at)
values ($date, $rows, $robots, $rows_quarantined, $rows_duplicate, $bytes, $content_sha256, $files, $run_id,
        $published_at)
