-- Start an ingest run.
insert into runs (run_id, started_at, source, range_start, range_end, status)
values ($run_id, $started_at, $source, $range_start, $range_end, 'running')
