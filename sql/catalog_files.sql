-- Every recorded source file version (for planning an ingest).
select path, sha256, status from files order by path, ingested_at
